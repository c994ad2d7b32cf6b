"""The simulator node at real-time factor 1 with the default config, as a separate process (issue 4).

Measured in one run:
- the baseline: CPU per simulated second of TransmissionSimulator.step_block alone in this process
  (the physics the node must do whatever else it does);
- the node process's CPU (/proc utime + stime, all threads) over MEASURE_S of steady state, as a
  percentage of one core and as a ratio against that baseline (the node's overhead on top of the
  physics), against the issue's target of 35 %;
- the node's own /diagnostics figures: achieved real-time factor, overruns, publish lateness
  against the schedule (mean, p95, max);
- a speed change to 2000 rpm and back (ramps at 500 rpm/s), then a torque change to 2600 N·m and
  back, through the parameter service: overruns and worst lateness while the static point and the
  modal bases are rebuilt.
Run: python -m bench.bench_simulator_node   (ROS domain 78, localhost only)
"""
import os
import signal
import subprocess
import sys
import time

WARMUP_S = 12.0
MEASURE_S = 30.0
DOMAIN = 78 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))


def _baseline_cpu_percent(**simulator_options):
    """CPU of TransmissionSimulator.step_block alone at 20 kHz (options passed on), in % of one core at factor 1."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator
    sim = TransmissionSimulator(load_config(default_config_path()), seed=0, **simulator_options)
    sim.step_block(1000)
    n = 40
    c0 = time.process_time()
    for _ in range(n):
        sim.step_block(1000)
    return 100.0 * (time.process_time() - c0) / (n * 1000 / sim.sample_rate_hz)


def _proc_cpu_s(pid):
    tck = os.sysconf('SC_CLK_TCK')
    f = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(f[11]) + int(f[12])) / tck


def run():
    baseline = _baseline_cpu_percent()
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    exe = os.path.join(os.path.dirname(sys.executable), 'simulator')
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from loco_vib.ros.param_client import ParamClient
    proc = subprocess.Popen([exe], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('bench_simulator_probe')
    history = []

    def on_diag(msg):
        for st in msg.status:
            if st.name.endswith(': realtime'):
                v = {kv.key: kv.value for kv in st.values}
                v['_wall'] = time.monotonic()
                history.append(v)

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
            if proc.poll() is not None:
                raise RuntimeError(f'simulator exited with {proc.returncode}')

    try:
        deadline = time.monotonic() + 60
        while not history and time.monotonic() < deadline:     # discovery and start-up, not a blind sleep
            spin_for(0.2)
        if not history:
            raise RuntimeError('no /diagnostics from the simulator within 60 s')
        spin_for(WARMUP_S)
        c0, t0, n0 = _proc_cpu_s(proc.pid), time.monotonic(), len(history)
        spin_for(MEASURE_S)
        cpu = 100.0 * (_proc_cpu_s(proc.pid) - c0) / (time.monotonic() - t0)
        steady = history[-1]
        steady_overruns = int(steady['overruns']) - int(history[n0]['overruns'])
        client = ParamClient(node, '/loco_vib_simulator')
        if not client.wait(10.0):
            raise RuntimeError('simulator parameter services not available')
        n1 = len(history)
        before = int(history[-1]['overruns'])
        for rpm, wait in ((2000.0, 5.0), (3200.0, 5.0)):
            (name, ok, reason), = client.set({'speed_rpm': rpm})
            if not ok:
                raise RuntimeError(f'{name} refused: {reason}')
            spin_for(wait)
        ramp_overruns = int(history[-1]['overruns']) - before
        ramp_late = max(float(h['publish_late_max_ms']) for h in history[n1:])
        n2, before = len(history), int(history[-1]['overruns'])
        for torque in (2600.0, 2000.0):
            (name, ok, reason), = client.set({'torque_nm': torque})
            if not ok:
                raise RuntimeError(f'{name} refused: {reason}')
            spin_for(3.0)
        torque_overruns = int(history[-1]['overruns']) - before
        torque_late = max(float(h['publish_late_max_ms']) for h in history[n2:])
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        node.destroy_node()
        rclpy.shutdown()
    row = {'cpu_percent_one_core': cpu, 'target_cpu_percent': 35.0, 'baseline_step_block_cpu_percent': baseline,
           'ratio_vs_baseline': cpu / baseline, 'achieved_real_time_factor': float(steady['achieved_real_time_factor']),
           'overruns_steady': steady_overruns, 'jitter_mean_ms': float(steady['publish_jitter_mean_ms']),
           'jitter_p95_ms': float(steady['publish_jitter_p95_ms']), 'late_max_ms': float(steady['publish_late_max_ms']),
           'ramp_overruns': ramp_overruns, 'ramp_late_max_ms': ramp_late,
           'torque_change_overruns': torque_overruns, 'torque_change_late_max_ms': torque_late}
    print(f"   baseline: step_block alone {baseline:.1f} % of one core per real-time second")
    print(f"   simulator node, real-time factor 1, default config: CPU {cpu:.1f} % of one core over {MEASURE_S:.0f} s "
          f"(target <= 35 %; ratio {cpu / baseline:.2f} of the baseline), achieved factor "
          f"{row['achieved_real_time_factor']:.4f}, {steady_overruns} overruns, publish lateness mean "
          f"{row['jitter_mean_ms']:.2f} ms, p95 {row['jitter_p95_ms']:.2f} ms, max {row['late_max_ms']:.1f} ms "
          f"(the node's own figures over its last 400 blocks)")
    print(f"   speed 3200 -> 2000 -> 3200 rpm through the parameter service (500 rpm/s ramps): {ramp_overruns} overruns, "
          f"worst publish lateness {ramp_late:.1f} ms (one block period = 50 ms)")
    print(f"   torque 2000 -> 2600 -> 2000 N·m through the parameter service: {torque_overruns} overruns, "
          f"worst publish lateness {torque_late:.1f} ms")
    return row


if __name__ == '__main__':
    run()
