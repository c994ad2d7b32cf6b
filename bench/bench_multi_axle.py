"""A whole locomotive on one core: `loco-vib sim --axles N` at real-time factor 1 (issue 16).

For N = 1, 2, 4, 6 (BENCH_AXLES to choose), one process each, measured in one run:
- the process's CPU (/proc utime + stime, all threads: compute, publisher, executor, basis worker)
  over the measurement window, in % of one core, total and per axle (total / N);
- every axle's own /diagnostics: overruns in the window, publish lateness (p95 and max of the
  node's last 400 blocks), achieved real-time factor;
- speed changes inside the window (every axle 3200 -> 2600 rpm at a third of it, back at two
  thirds; 500 rpm/s ramps), so re-basing (shared by the axles) is part of what is measured;
- the baseline of the same run: CPU per simulated second of TransmissionSimulator.step_block alone,
  times N (the physics that must be done whatever else happens), with the default stepping and with the
  stepping before the issue 16 step work (2 substeps, no mesh split).
The target is six axles within 100 % of one core with 0 overruns over 60 s. The machine is shared:
CPU and lateness figures rise when other jobs run (see the load average printed with them).
Run: python -m bench.bench_multi_axle   (ROS domain 79, localhost only)
"""
import os
import signal
import subprocess
import sys
import time

from bench.bench_simulator_node import _baseline_cpu_percent, _proc_cpu_s

AXLE_COUNTS = tuple(int(n) for n in os.environ.get('BENCH_AXLES', '1,2,4,6').split(','))
WARMUP_S = 10.0
MEASURE_S = float(os.environ.get('BENCH_AXLES_MEASURE_S', '60'))
DOMAIN = 79 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))
BEFORE_STEPS = {'substeps': 2, 'mesh_subnodes': 0}     # the integrator's stepping before the issue 16 step work


def _measure(node, n_axles):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from loco_vib.ros.param_client import ParamClient
    exe = os.path.join(os.path.dirname(sys.executable), 'loco-vib')
    proc = subprocess.Popen([exe, 'sim', '--axles', str(n_axles)], env=dict(os.environ),
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    latest = {}            # hardware id -> [values dicts]

    def on_diag(msg):
        for st in msg.status:
            if st.name.endswith(': realtime') and st.hardware_id.startswith('/axle'):
                latest.setdefault(st.hardware_id, []).append({kv.key: kv.value for kv in st.values})

    sub = node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            if proc.poll() is not None:
                raise RuntimeError(f'loco-vib sim --axles {n_axles} exited with {proc.returncode}')

    names = [f'/axle{i}/loco_vib_simulator' for i in range(1, n_axles + 1)]
    try:
        deadline = time.monotonic() + 120
        while len(latest) < n_axles and time.monotonic() < deadline:
            spin_for(0.2)
        if len(latest) < n_axles:
            raise RuntimeError(f'diagnostics from {len(latest)} of {n_axles} axles within 120 s')
        clients = [ParamClient(node, n) for n in names]
        for c in clients:
            if not c.wait(10.0):
                raise RuntimeError('parameter services not available')
        spin_for(WARMUP_S)
        start = {n: len(latest[n]) for n in names}
        before = {n: int(latest[n][-1]['overruns']) for n in names}
        c0, t0 = _proc_cpu_s(proc.pid), time.monotonic()
        for rpm in (2600.0, 3200.0):
            spin_for(MEASURE_S / 3)
            for c in clients:
                (name, ok, reason), = c.set({'speed_rpm': rpm})
                if not ok:
                    raise RuntimeError(f'{name} refused: {reason}')
        spin_for(MEASURE_S - 2 * (MEASURE_S / 3))
        cpu = 100.0 * (_proc_cpu_s(proc.pid) - c0) / (time.monotonic() - t0)
        spin_for(1.5)                          # the diagnostics covering the window's end
        overruns = sum(int(latest[n][-1]['overruns']) - before[n] for n in names)
        window = [v for n in names for v in latest[n][start[n]:]]
        late_max = max(float(v['publish_late_max_ms']) for v in window)
        p95 = max(float(v['publish_jitter_p95_ms']) for v in window)
        achieved = min(float(latest[n][-1]['achieved_real_time_factor']) for n in names)
        bases = int(latest[names[0]][-1].get('bases_computed', -1))
        requests = int(latest[names[0]][-1].get('bases_requested', -1))
    finally:
        node.destroy_subscription(sub)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
    return {'axles': n_axles, 'cpu_percent_total': cpu, 'cpu_percent_per_axle': cpu / n_axles,
            'overruns': overruns, 'publish_late_max_ms': late_max, 'publish_jitter_p95_ms': p95,
            'achieved_real_time_factor_min': achieved, 'bases_computed': bases, 'bases_requested': requests,
            'load_average_1min': os.getloadavg()[0]}


def run():
    baseline = _baseline_cpu_percent()
    before = _baseline_cpu_percent(**BEFORE_STEPS)
    print(f'   step_block alone: {baseline:.1f} % of one core per axle (2 substeps without the mesh split, as '
          f'before: {before:.1f} %; load average {os.getloadavg()[0]:.1f})', flush=True)
    os.environ.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    import rclpy
    rclpy.init()
    node = rclpy.create_node('bench_multi_axle_probe')
    rows = []
    try:
        for n in AXLE_COUNTS:
            r = _measure(node, n)
            r['baseline_step_block_cpu_percent'] = baseline * n
            r['before_step_block_cpu_percent'] = before * n
            rows.append(r)
            print(f"   {n} axle(s), factor 1, {MEASURE_S:.0f} s with speed changes 3200 -> 2600 -> 3200 rpm: CPU "
                  f"{r['cpu_percent_total']:.1f} % of one core ({r['cpu_percent_per_axle']:.1f} % per axle; "
                  f"step_block alone x {n}: {baseline * n:.1f} %), {r['overruns']} overruns, publish lateness p95 "
                  f"{r['publish_jitter_p95_ms']:.1f} ms, max {r['publish_late_max_ms']:.1f} ms, achieved factor >= "
                  f"{r['achieved_real_time_factor_min']:.3f}, bases computed {r['bases_computed']} for "
                  f"{r['bases_requested']} requests (load average {r['load_average_1min']:.1f})", flush=True)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return rows


if __name__ == '__main__':
    run()
