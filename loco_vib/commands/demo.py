"""`loco-vib demo` (the `make demo` main job): simulator + monitor + recorder, a fault injected live.

Starts the three nodes as separate processes, injects a bearing outer-race fault through the
simulator's parameter service at ``--fault-at`` seconds of simulation time (once the monitor has
learnt its healthy baseline), prints the monitor's per-point band states whenever they change, stops
at ``--duration`` seconds of simulation time, then writes spectrum / envelope / spectrogram PNGs of
the recorded bag with `loco-vib analyze`.

Times are the simulator's (its /clock), not the wall clock: on a first run the simulator spends
seconds compiling its kernel before the first block, and a wall-clock schedule would inject the
fault into the monitor's baseline, which then learns the spall as healthy.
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
         'bearing_cage': 'FTF', 'bearing_resonance': 'RES', 'wheel_flat': 'FLAT',
         'wheel_polygon': 'POLY'}
MARK = {'ok': '.', 'warn': 'w', 'alarm': 'A'}
SIMULATOR_TIMEOUT_S = 60.0
# the run may take this many times --duration of wall time (a slow, loaded machine) before it gives up
WALL_TIME_FACTOR = 4.0


def log_dir(out):
    """The directory of the nodes' logs: the one that holds the bag directory ``out``."""
    return os.path.dirname(os.path.abspath(out))


def log_path(out, key):
    """Where node ``key`` ('simulator', 'monitor', 'recorder') writes its output: demo_<key>.log
    next to the bag directory ``out``."""
    return os.path.join(log_dir(out), f'demo_{key}.log')


def simulator_timeout_message(out):
    """The error when the simulator's parameter service is not up within SIMULATOR_TIMEOUT_S."""
    return (f'the simulator did not come up within {SIMULATOR_TIMEOUT_S:g} s '
            f'(see {log_path(out, "simulator")})')


def register(p):
    p.add_argument('--duration', type=float, default=30.0,
                   help='run for this much simulation time, s (default 30)')
    p.add_argument('--fault-at', type=float, default=10.0,
                   help='inject the fault at this simulation time, s, or once the monitor has learnt its '
                        'baseline if that is later (default 10)')
    p.add_argument('--fault', default='fault.bearing_left.outer_race_depth_mm=0.1',
                   help='simulator parameter=value to set at --fault-at (default: 0.1 mm outer-race spall, left box)')
    p.add_argument('--out', default='bags/demo', help='bag directory to (re)create (default bags/demo)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID for the demo graph (default: $ROS_DOMAIN_ID, else 42)')


def _bin(name):
    """The command ``name`` beside this Python (else on PATH), relative to the working directory when
    it lies below it (``.venv/bin/loco-vib`` in a clone), so the printed lines can be pasted there."""
    path = os.path.join(os.path.dirname(sys.executable), name)
    path = path if os.path.exists(path) else shutil.which(name) or name
    if os.path.isabs(path):
        rel = os.path.relpath(path)
        if not rel.startswith(os.pardir):
            return rel
    return path


def _level_name(level):
    # imported here: cdr loads rosbags' typestore, which `loco-vib --help` (it imports every command) need not
    from ..topics.cdr import DIAGNOSTIC_LEVELS
    return DIAGNOSTIC_LEVELS.get(level, '?')


def _table_line(elapsed, statuses, sim_status):
    parts = [f't={elapsed:5.1f}s']
    for point in sorted(statuses):
        st = statuses[point]
        flags = ''.join(MARK.get(st['values'].get(f'{b}.state', ''), '?') for b in SHORT)
        parts.append(f'{point}:{_level_name(st["level"]):5s} {flags}')
    if sim_status:
        parts.append(sim_status)
    return '  '.join(parts)


class _DiagnosticsBoard:
    """What the demo shows of /diagnostics and /clock: the latest monitor status per point
    ({point: {'level', 'values', 'message'}}), the simulator's achieved real-time factor and the
    simulation time since its first sample."""

    def __init__(self):
        self.statuses = {}
        self.sim_status = ''
        self._last_printed = None
        self._start_ns = self._clock_ns = None

    def on_diagnostics(self, msg):
        from ..ros.messages import diagnostic_level, diagnostic_values
        from ..sim.run import origin_ns_from_realtime
        for st in msg.status:
            values, level = diagnostic_values(st), diagnostic_level(st)
            if st.name.startswith('loco_vib_monitor: '):
                self.statuses[st.name.split(': ', 1)[1]] = {'level': level, 'values': values, 'message': st.message}
            elif st.name.endswith(': realtime') and 'loco_vib_simulator' in st.name:
                origin = origin_ns_from_realtime(values)
                if origin is not None:   # the node's two counters can race: the earliest is right
                    self._start_ns = origin if self._start_ns is None else min(origin, self._start_ns)
                try:
                    self.sim_status = f'sim RTF {float(values.get("achieved_real_time_factor", "nan")):.2f}'
                except ValueError:
                    pass

    def on_clock(self, msg):
        from ..ros.messages import ns_from_time
        self._clock_ns = ns_from_time(msg.clock)

    def sim_time_s(self):
        """Simulation time (s) since the simulator's first sample; 0 until it is known."""
        if self._start_ns is None or self._clock_ns is None:
            return 0.0
        return max(0.0, (self._clock_ns - self._start_ns) * 1e-9)

    def monitor_ready(self):
        """Every point the monitor reports has data and has finished learning its baseline."""
        from ..ros.messages import STALE
        return bool(self.statuses) and all(
            st['level'] != STALE and 'learning_baseline' not in st['values'] for st in self.statuses.values())

    def print_if_changed(self, elapsed):
        """Print a table line when a point's level or band states differ from the last line printed;
        the RTF is left out of the comparison, as it changes with every simulator status."""
        key = tuple(sorted((p, s['level'], tuple(s['values'].get(f'{b}.state', '') for b in SHORT))
                           for p, s in self.statuses.items()))
        if self.statuses and key != self._last_printed:
            self._last_printed = key
            print(_table_line(elapsed, self.statuses, self.sim_status), flush=True)


def _parse_fault(text):
    """--fault 'parameter=value' -> (parameter, float value)."""
    name, _, value = text.partition('=')
    try:
        return name, float(value)
    except ValueError:
        raise CommandError(f'--fault {text!r}: expected parameter=value') from None


def _join_domain(domain_id):
    """(domain, env of the child nodes); this process joins the same domain and discovery range
    so that its subscription and parameter client see the nodes it starts."""
    domain = domain_id if domain_id is not None else int(os.environ.get('ROS_DOMAIN_ID', '42'))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update({'ROS_DOMAIN_ID': str(domain),
                       'ROS_AUTOMATIC_DISCOVERY_RANGE': env['ROS_AUTOMATIC_DISCOVERY_RANGE']})
    return domain, env


def _node_commands(args):
    return {
        'simulator': [_bin('simulator'), '--ros-args', '-p', 'publish_clock:=true'],
        # simulator-facing monitor settings: the resonance band (the kurtogram locks on a healthy
        # high-frequency band of the model) and a per-axle baseline learned over the healthy start
        'monitor': [_bin('monitor'), '--ros-args', '-p', 'demod_band:=resonance', '-p',
                    f'baseline_windows:={max(2, int(args.fault_at * 2) - 6)}'],
        'recorder': [_bin('recorder'), '--ros-args', '-p', f'output:={args.out}'],
    }


def _start_nodes(commands, env, out, procs, logs):
    """Start each command with its output in ``log_path(out, key)``; fills procs and logs as it goes
    so that the caller can stop what did start when a later one fails."""
    for key, cmd in commands.items():
        logs[key] = open(log_path(out, key), 'w')
        procs[key] = subprocess.Popen(cmd, env=env, stdout=logs[key], stderr=subprocess.STDOUT)


def _stop_nodes(procs, logs):
    for key in ('recorder', 'monitor', 'simulator'):
        p = procs.get(key)
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs.values():
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    for f in logs.values():
        f.close()


def _inject_fault(client, name, value, elapsed):
    from ..ros.param_client import ParamClientError
    try:
        res = client.set({name: value})
    except ParamClientError as exc:
        raise CommandError(str(exc)) from None
    ok, reason = res[0][1], res[0][2]
    print(f't={elapsed:5.1f}s  >>> set {name} = {value:g}: '
          f'{"accepted" if ok else "refused: " + reason}')


def wall_time_limit_message(duration_s, reached_s, wall_s):
    """The error when the simulator is too slow to reach --duration within the wall-time limit."""
    return (f'--duration {duration_s:g} s of simulation time not reached in {wall_s:.0f} s of wall time '
            f'(reached {reached_s:.1f} s; the limit is {WALL_TIME_FACTOR:g}x --duration + '
            f'{SIMULATOR_TIMEOUT_S:g} s): is the machine overloaded?')


def _check_nodes(procs, out):
    for key, p in procs.items():
        if p.poll() is not None:
            raise CommandError(f'{key} exited with code {p.returncode} (see {log_path(out, key)})')


def _watch(args, client, executor, procs, board, fault):
    """Spin until --duration s of simulation time: inject ``fault`` (name, value) once at --fault-at s
    of simulation time with the monitor's baseline learnt, print the board on every change;
    CommandError as soon as a node exits or the wall-time limit passes."""
    name, value = fault
    wall_start = time.monotonic()
    wall_limit_s = WALL_TIME_FACTOR * args.duration + SIMULATOR_TIMEOUT_S
    injected = waiting_said = False
    while (now := board.sim_time_s()) < args.duration:
        if time.monotonic() - wall_start > wall_limit_s:
            raise CommandError(wall_time_limit_message(args.duration, now, time.monotonic() - wall_start))
        _check_nodes(procs, args.out)
        if not injected and now >= args.fault_at:
            if board.monitor_ready():
                _inject_fault(client, name, value, now)
                injected = True
            elif not waiting_said:
                print(f't={now:5.1f}s  (the monitor is still learning its baseline: the fault waits for it)')
                waiting_said = True
        executor.spin_once(timeout_sec=0.1)
        board.print_if_changed(now)


def _print_summary(args, statuses, env):
    print('final monitor states:')
    for point in sorted(statuses):
        st = statuses[point]
        print(f'  {point:14s} {_level_name(st["level"]):5s} {st["message"]}')
    plots = args.out.rstrip('/') + '_plots'
    analyze = subprocess.run([_bin('loco-vib'), 'analyze', args.out, '--plot', plots, '--points', 'bearing_left'],
                             env=env, capture_output=True, text=True)
    if analyze.returncode != 0:
        print(f'analyze failed: {analyze.stderr.strip()}')
    print(f'\nrecorded bag: {args.out}/   plots: {plots}/bearing_left_spectrum.png (and _envelope, _spectrogram)')
    print(f'replay it:    {_bin("loco-vib")} replay {args.out}            (here)')
    print(f'              ros2 bag play {args.out}                  (on a full ROS 2 install)')
    print(f'analyze it:   {_bin("loco-vib")} analyze {args.out}')


def run(args):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from rclpy.executors import SingleThreadedExecutor

    from .. import topics
    from ..ros.param_client import ParamClient
    from ..ros.topic_qos import rclpy_qos

    from ..config.limits import DEMO_DURATION_S
    DEMO_DURATION_S.check('--duration', args.duration)
    name, fault_value = _parse_fault(args.fault)
    domain, env = _join_domain(args.domain_id)
    from ..bag import BagError
    from ..bag.writer import remove_bag_directory
    from ..outputs import for_option, output_directory
    try:                     # the bag of an earlier demo only: never a directory that holds anything else
        remove_bag_directory(args.out)
    except BagError as exc:
        raise CommandError(f'--out {exc}') from None
    with for_option('--out'):
        output_directory(log_dir(args.out))
    print(f'loco_vib demo on ROS_DOMAIN_ID={domain} ({env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}); '
          f'fault {name}={fault_value:g} at t={args.fault_at:g} s; {args.duration:g} s in all '
          '(t: simulation time)')
    print('legend: per point  LEVEL  ' + ' '.join(SHORT.values()) + '   (. ok  w warn  A alarm)')
    commands = _node_commands(args)
    rclpy.init()
    node = rclpy.create_node('loco_vib_demo')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    board = _DiagnosticsBoard()
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, board.on_diagnostics, 50)
    node.create_subscription(Clock, topics.CLOCK.name, board.on_clock, rclpy_qos(topics.CLOCK))
    procs, logs = {}, {}
    try:
        _start_nodes(commands, env, args.out, procs, logs)
        client = ParamClient(node, '/loco_vib_simulator', executor=executor, timeout_s=5.0)
        if not client.wait(timeout_s=SIMULATOR_TIMEOUT_S):
            raise CommandError(simulator_timeout_message(args.out))
        _watch(args, client, executor, procs, board, (name, fault_value))
    finally:
        _stop_nodes(procs, logs)
        node.destroy_node()
        rclpy.try_shutdown()
    _print_summary(args, board.statuses, env)
    return 0
