"""`loco-vib demo` (the `make demo` main job): simulator + monitor + recorder, a fault injected live.

Starts the three nodes as separate processes, injects a bearing outer-race fault through the
simulator's parameter service after ``--fault-at`` seconds, prints the monitor's per-point band
states whenever they change, stops after ``--duration`` seconds, then writes spectrum /
envelope / spectrogram PNGs of the recorded bag with `loco-vib analyze`.
"""
import os
import shutil
import signal
import subprocess
import sys
import time

from ..cli import CommandError

HELP = 'run the live demo: simulator, monitor and recorder; inject a bearing fault; record bags/demo'

SHORT = {'gear_mesh': 'GM', 'gear_mesh_2x': 'GM2', 'gear_mesh_3x': 'GM3', 'gear_sidebands': 'SB',
         'bearing_outer_race': 'BPFO', 'bearing_inner_race': 'BPFI', 'bearing_roller': 'BSF',
         'bearing_cage': 'FTF', 'bearing_resonance': 'RES', 'wheel_flat': 'FLAT'}
MARK = {'ok': '.', 'warn': 'w', 'alarm': 'A'}
LEVEL = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


def register(p):
    p.add_argument('--duration', type=float, default=30.0, help='total run time, s (default 30)')
    p.add_argument('--fault-at', type=float, default=10.0, help='inject the fault after this many seconds')
    p.add_argument('--fault', default='fault.bearing_left.outer_race_depth_mm=0.1',
                   help='simulator parameter=value to set at --fault-at (default: 0.1 mm outer-race spall, left box)')
    p.add_argument('--out', default='bags/demo', help='bag directory to (re)create (default bags/demo)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID for the demo graph (default: $ROS_DOMAIN_ID, else 42)')


def _bin(name):
    path = os.path.join(os.path.dirname(sys.executable), name)
    return path if os.path.exists(path) else shutil.which(name) or name


def _table_line(elapsed, statuses, sim_status):
    parts = [f't={elapsed:5.1f}s']
    for point in sorted(statuses):
        st = statuses[point]
        flags = ''.join(MARK.get(st['values'].get(f'{b}.state', ''), '?') for b in SHORT)
        parts.append(f'{point}:{LEVEL.get(st["level"], "?"):5s} {flags}')
    if sim_status:
        parts.append(sim_status)
    return '  '.join(parts)


def run(args):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data

    from ..ros.param_client import ParamClient, ParamClientError

    from ..config.limits import DEMO_DURATION_S
    DEMO_DURATION_S.check('--duration', args.duration)
    name, _, value = args.fault.partition('=')
    try:
        fault_value = float(value)
    except ValueError:
        raise CommandError(f'--fault {args.fault!r}: expected parameter=value') from None
    domain = args.domain_id if args.domain_id is not None else int(os.environ.get('ROS_DOMAIN_ID', '42'))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update({'ROS_DOMAIN_ID': str(domain),
                       'ROS_AUTOMATIC_DISCOVERY_RANGE': env['ROS_AUTOMATIC_DISCOVERY_RANGE']})
    if os.path.exists(args.out):
        shutil.rmtree(args.out)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    logs = {}
    procs = {}
    print(f'loco_vib demo on ROS_DOMAIN_ID={domain} ({env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}); '
          f'fault {name}={fault_value:g} at t={args.fault_at:g} s; {args.duration:g} s in all')
    print('legend: per point  LEVEL  ' + ' '.join(SHORT.values()) + '   (. ok  w warn  A alarm)')
    commands = {
        'simulator': [_bin('simulator'), '--ros-args', '-p', 'publish_clock:=true'],
        # simulator-facing monitor settings: the resonance band (the kurtogram locks on a healthy
        # high-frequency band of the model) and a per-axle baseline learned over the healthy start
        'monitor': [_bin('monitor'), '--ros-args', '-p', 'demod_band:=resonance', '-p',
                    f'baseline_windows:={max(2, int(args.fault_at * 2) - 6)}'],
        'recorder': [_bin('recorder'), '--ros-args', '-p', f'output:={args.out}'],
    }
    rclpy.init()
    node = rclpy.create_node('loco_vib_demo')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    statuses, sim_status = {}, ['']
    last_printed = [None]

    def on_diag(msg):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            if st.name.startswith('loco_vib_monitor: '):
                statuses[st.name.split(': ', 1)[1]] = {'level': level, 'values': values, 'message': st.message}
            elif st.name.endswith(': realtime') and 'loco_vib_simulator' in st.name:
                try:
                    sim_status[0] = f'sim RTF {float(values.get("achieved_real_time_factor", "nan")):.2f}'
                except ValueError:
                    pass

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    del qos_profile_sensor_data
    try:
        for key, cmd in commands.items():
            logs[key] = open(os.path.join(os.path.dirname(os.path.abspath(args.out)), f'demo_{key}.log'), 'w')
            procs[key] = subprocess.Popen(cmd, env=env, stdout=logs[key], stderr=subprocess.STDOUT)
        client = ParamClient(node, '/loco_vib_simulator', executor=executor, timeout_s=5.0)
        t0 = time.monotonic()
        if not client.wait(timeout_s=60.0):
            raise CommandError('the simulator did not come up within 60 s (see bags/demo_simulator.log)')
        t0 = time.monotonic()
        injected = False
        while True:
            elapsed = time.monotonic() - t0
            if elapsed >= args.duration:
                break
            for key, p in procs.items():
                if p.poll() is not None:
                    raise CommandError(f'{key} exited with code {p.returncode} (see its log next to {args.out})')
            if not injected and elapsed >= args.fault_at:
                try:
                    res = client.set({name: fault_value})
                except ParamClientError as exc:
                    raise CommandError(str(exc)) from None
                ok, reason = res[0][1], res[0][2]
                print(f't={elapsed:5.1f}s  >>> set {name} = {fault_value:g}: '
                      f'{"accepted" if ok else "refused: " + reason}')
                injected = True
            executor.spin_once(timeout_sec=0.1)
            key = tuple(sorted((p, s['level'], tuple(s['values'].get(f'{b}.state', '') for b in SHORT))
                               for p, s in statuses.items()))
            if statuses and key != last_printed[0]:
                last_printed[0] = key
                print(_table_line(elapsed, statuses, sim_status[0]), flush=True)
    finally:
        for key in ('recorder', 'monitor', 'simulator'):
            p = procs.get(key)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
        for key, p in procs.items():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in logs.values():
            f.close()
        node.destroy_node()
        rclpy.try_shutdown()
    print('final monitor states:')
    for point in sorted(statuses):
        st = statuses[point]
        print(f'  {point:14s} {LEVEL.get(st["level"], "?"):5s} {st["message"]}')
    plots = args.out.rstrip('/') + '_plots'
    analyze = subprocess.run([_bin('loco-vib'), 'analyze', args.out, '--plot', plots, '--points', 'bearing_left'],
                             env=env, capture_output=True, text=True)
    if analyze.returncode != 0:
        print(f'analyze failed: {analyze.stderr.strip()}')
    print(f'\nrecorded bag: {args.out}/   plots: {plots}/bearing_left_spectrum.png (and _envelope, _spectrogram)')
    print(f'replay it:    {_bin("loco-vib")} replay {args.out}            (here)')
    print(f'              ros2 bag play {args.out}                  (on a full ROS 2 install)')
    print(f'analyze it:   {_bin("loco-vib")} analyze {args.out}')
    return 0
