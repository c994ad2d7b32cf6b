"""Shipped scenarios offline (`loco-vib simulate --scenario` path) and live (the node at factor 1).

Measured in one run:
- baseline: real-time factor of the same run loop at constant speed (3200 rpm, no events), into a
  bag, over BASELINE_S: what the machine gives right now;
- offline: each shipped scenario played by loco_vib.sim.run.run_offline into a bag, averaged over the
  run (wall clock), against the issue's >= 4x and as a ratio against the baseline;
- live: the simulator node playing each scenario at real-time factor 1 (a separate process), overruns
  from its own realtime status over the scenario (or its first BENCH_SCENARIO_LIVE_S seconds).
Environment: BENCH_SCENARIOS=a,b (subset), BENCH_SCENARIO_MAX_S (offline: play only the first seconds
of each), BENCH_SCENARIO_LIVE_S (live: seconds per scenario; 0 = skip the live part).
Run: python -m bench.bench_scenario   (ROS domain 85 + LOCO_VIB_TEST_DOMAIN_OFFSET, localhost only)
"""
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.ros_procs import ros_env, stop

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ('acceleration_run', 'outer_race_spall_growth', 'braking_wheel_flat', 'rough_track_section',
             'tooth_crack_growth')
BASELINE_S = 20.0
DOMAIN = 85 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))


def _offline(scenario, out):
    from loco_vib.sim.offline_bag import SimulationBag
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator
    from loco_vib.sim.run import run_offline
    sim = TransmissionSimulator(load_config(default_config_path()))
    sim.step_block(10)                    # numba kernels loaded before the clock starts
    with SimulationBag(out, sim.points, sim.shaft_names, sim.sample_rate_hz) as bag:
        summary = run_offline(sim, scenario, bag, seed=scenario.seed or 0)
    return summary['real_time_factor'], summary['duration_s'], sim.basis_cache.computed


def _live(path, seconds):
    """(overruns, blocks published, achieved factor) of the node playing ``path`` for ``seconds``."""
    env = ros_env(DOMAIN)
    os.environ.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    exe = os.path.join(os.path.dirname(sys.executable), 'simulator')
    proc = subprocess.Popen([exe, '--ros-args', '-p', f'scenario:={path}'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if not rclpy.ok():
        rclpy.init()
    node = rclpy.create_node('bench_scenario_probe')
    last = {}

    def on_diag(msg):
        for st in msg.status:
            v = {kv.key: kv.value for kv in st.values}
            if st.name.endswith(': realtime'):
                last['realtime'] = v
            if st.name.endswith(': scenario'):
                last['scenario'] = v
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    try:
        deadline = time.monotonic() + 90
        while 'scenario' not in last and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if 'scenario' not in last:
            raise RuntimeError(f'no scenario status from the simulator within 90 s ({path})')
        end = time.monotonic() + seconds
        while time.monotonic() < end and last['scenario'].get('state') != 'finished':
            rclpy.spin_once(node, timeout_sec=0.1)
            if proc.poll() is not None:
                raise RuntimeError(f'simulator exited with {proc.returncode}')
        t_end = time.monotonic() + 1.5                  # one more realtime status after the end
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        stop(proc)
        node.destroy_node()
    rt = last['realtime']
    return int(rt['overruns']), int(rt['blocks_published']), float(last['scenario']['scenario_time_s'])


def run():
    from loco_vib.sim.scenario import load_scenario, parse_scenario
    names = [n for n in os.environ.get('BENCH_SCENARIOS', ','.join(SCENARIOS)).split(',') if n]
    max_s = float(os.environ.get('BENCH_SCENARIO_MAX_S', '0') or 0)
    live_s = float(os.environ.get('BENCH_SCENARIO_LIVE_S', '600'))
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        base_rtf, _, _ = _offline(parse_scenario({'name': 'baseline', 'duration_s': BASELINE_S, 'seed': 1}),
                               Path(tmp) / 'baseline')
        print(f'   baseline: constant 3200 rpm, no events, {BASELINE_S:.0f} s into a bag: {base_rtf:.2f}x real time')
        for name in names:
            sc = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
            if max_s:
                sc = sc.with_duration(min(max_s, sc.duration_s))
            rtf, dur, bases = _offline(sc, Path(tmp) / name)
            rows[name] = {'offline_real_time_factor': rtf, 'offline_duration_s': dur,
                          'ratio_vs_baseline': rtf / base_rtf, 'static_points_and_bases': bases}
            print(f'   {name}: offline {dur:.0f} s at {rtf:.2f}x real time (target >= 4; '
                  f'{rtf / base_rtf:.2f} of the baseline), {bases} static points and bases built')
    if live_s > 0:
        for name in names:
            overruns, blocks, t = _live(ROOT / 'config' / 'scenarios' / f'{name}.yaml', live_s)
            rows[name].update(live_overruns=overruns, live_blocks=blocks, live_scenario_time_s=t)
            print(f'   {name}: live at factor 1, {t:.0f} s of the scenario, {blocks} blocks: {overruns} overruns')
    try:
        import rclpy
        if rclpy.ok():
            rclpy.shutdown()
    except ImportError:
        pass
    return {'baseline_real_time_factor': base_rtf, 'scenarios': rows}


if __name__ == '__main__':
    run()
