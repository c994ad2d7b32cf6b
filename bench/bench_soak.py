"""Soak: simulator + monitor + recorder at real time, a parameter change every 30 s.

The three nodes run as separate processes on ROS domain 74 (localhost only) with their defaults (the
real FE simulator at real-time factor 1, the monitor on the four points, the recorder with its
default topic filter). A probe node in this process subscribes to the four acceleration streams
and /diagnostics and steers the simulator through its parameter service every CHANGE_S seconds
(speed, torque, a bearing fault on and off, track irregularity on and off).

Reported, for SECONDS of run time (after WARMUP_S):
- RSS of each process (/proc/<pid>/status VmRSS, every 10 s): after warm-up, final, and the growth
  rate in MB/min (least-squares slope, scipy.stats.linregress) over the whole run and over its
  second half (the steady state, where a leak shows as a steady slope);
- the simulator's overruns and blocks published (its /diagnostics), the monitor's malformed blocks,
  gaps and worst state per point (its /diagnostics), parameter changes refused;
- dropped messages: for each acceleration topic, blocks missing between the first and the last
  stamp, as seen by the probe and as found in the bag;
- the bag: opened with loco_vib's reader and with the mcap library's own reader (message counts
  must agree), every acceleration message decoded.
The baseline of each ratio (RSS after warm-up, stamps of the first block) comes from the same run.

Run: python -m bench.bench_soak [--seconds S]   (BENCH_SOAK_SECONDS, default 90; the README's
figures come from --seconds 600). The bag is deleted after the check unless BENCH_SOAK_KEEP_BAG=1.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench.ros_procs import ros_env, stop

DOMAIN = 74 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))
SECONDS = float(os.environ.get('BENCH_SOAK_SECONDS', '90'))
WARMUP_S = 20.0
CHANGE_S = 30.0
RSS_PERIOD_S = 10.0
POINTS = ('bearing_left', 'bearing_right', 'wheel_left', 'wheel_right')
SIM = '/loco_vib_simulator'
# cycled every CHANGE_S seconds; every value is inside the parameter's range
CHANGES = ({'speed_rpm': 2400.0}, {'torque_nm': 2600.0}, {'fault.bearing_left.outer_race_depth_mm': 0.1},
           {'speed_rpm': 3200.0}, {'excitation.track_irregularity': 'german_low'}, {'torque_nm': 2000.0},
           {'fault.bearing_left.outer_race_depth_mm': 0.0}, {'excitation.track_irregularity': 'none'})


def _rss_mb(pid):
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


def _slope_mb_per_min(samples):
    from scipy.stats import linregress
    if len(samples) < 3:
        return float('nan')
    t, rss = np.array(samples).T
    return float(linregress(t, rss).slope) * 60.0


def _missing_blocks(stamps_ns, period_ns):
    """Blocks missing between the first and the last stamp of one stream (duplicates ignored)."""
    s = np.unique(np.asarray(stamps_ns, dtype=np.int64))
    if s.size < 2:
        return 0
    expected = int(round((s[-1] - s[0]) / period_ns)) + 1
    return expected - s.size


class Probe:
    """Subscriber to the streams and /diagnostics, plus the parameter client of the simulator."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import PointCloud2

        from loco_vib.ros.param_client import ParamClient
        rclpy.init()
        self.node = rclpy.create_node('bench_soak_probe')
        self.param_node = rclpy.create_node('bench_soak_params')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.executor.add_node(self.param_node)      # the streams keep flowing while a set waits
        self.stamps = {p: [] for p in POINTS}
        self.sim_status = {}
        self.monitor = {p: {} for p in POINTS}
        self.worst_monitor_level = {p: 0 for p in POINTS}
        for p in POINTS:
            self.node.create_subscription(PointCloud2, f'/loco_vib/accel/{p}', lambda m, p=p: self._on_block(p, m),
                                          qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.params = ParamClient(self.param_node, SIM, executor=self.executor, timeout_s=10.0)

    def _on_block(self, point, msg):
        self.stamps[point].append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))

    def _on_diag(self, msg):
        from loco_vib.ros.messages import diagnostic_level, diagnostic_values
        for s in msg.status:
            if s.name.endswith(': realtime'):
                self.sim_status = diagnostic_values(s)
            elif s.name.startswith('loco_vib_monitor: ') and s.hardware_id in self.monitor:
                self.monitor[s.hardware_id] = dict(diagnostic_values(s), level=diagnostic_level(s), message=s.message)
                lvl = diagnostic_level(s)
                if lvl != 3:
                    self.worst_monitor_level[s.hardware_id] = max(self.worst_monitor_level[s.hardware_id], lvl)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))

    def close(self):
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        self.param_node.destroy_node()
        rclpy.shutdown()


def _check_bag(path, period_ns):
    from mcap.reader import make_reader

    from loco_vib.bag import open_bag
    from loco_vib.topics import cdr
    stamps = {p: [] for p in POINTS}
    undecodable = 0
    with open_bag(path) as bag:
        ours = {t: info.message_count for t, info in bag.topics.items()}
        read = 0
        for topic, _type, _log_ns, raw in bag.messages():
            read += 1
            if topic.startswith('/loco_vib/accel/'):
                try:
                    stamp_ns, _frame, _t, _a = cdr.decode_accel_block(raw)
                    stamps[topic.rsplit('/', 1)[1]].append(stamp_ns)
                except ValueError:
                    undecodable += 1
    files = sorted(os.path.join(path, f) for f in os.listdir(path) if f.endswith('.mcap'))
    by_mcap = 0
    for f in files:
        with open(f, 'rb') as fh:
            by_mcap += sum(1 for _ in make_reader(fh).iter_messages())
    return {'messages_indexed': sum(ours.values()), 'messages_read': read, 'messages_mcap_reader': by_mcap,
            'undecodable_accel': undecodable, 'files': len(files),
            'bytes': sum(os.path.getsize(f) for f in files),
            'accel_blocks': {p: len(s) for p, s in stamps.items()},
            'missing_in_bag': {p: _missing_blocks(s, period_ns) for p, s in stamps.items()}}


def run(seconds=None):
    seconds = SECONDS if seconds is None else float(seconds)
    bindir = os.path.dirname(sys.executable)
    env = ros_env(DOMAIN)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    tmp = tempfile.mkdtemp(prefix='bench_soak_')
    bag = os.path.join(tmp, 'soak')
    probe = Probe()
    logs = {name: open(os.path.join(tmp, f'{name}.log'), 'w') for name in ('simulator', 'monitor', 'recorder')}
    procs = {}
    try:
        procs['recorder'] = subprocess.Popen([os.path.join(bindir, 'recorder'), '--ros-args', '-p', f'output:={bag}'],
                                             env=env, stdout=logs['recorder'], stderr=subprocess.STDOUT)
        procs['monitor'] = subprocess.Popen([os.path.join(bindir, 'monitor')], env=env, stdout=logs['monitor'],
                                            stderr=subprocess.STDOUT)
        procs['simulator'] = subprocess.Popen([os.path.join(bindir, 'simulator')], env=env,
                                              stdout=logs['simulator'], stderr=subprocess.STDOUT)
        if not probe.params.wait(60):
            raise RuntimeError('the simulator did not come up within 60 s')
        deadline = time.monotonic() + 120
        while not all(probe.stamps.values()) and time.monotonic() < deadline:
            probe.spin_for(0.5)
        if not all(probe.stamps.values()):
            raise RuntimeError(f'no acceleration blocks within 120 s (logs in {tmp})')
        probe.spin_for(WARMUP_S)
        load_start = os.getloadavg()
        blocks_at_start = len(probe.stamps[POINTS[0]])
        rss = {name: [] for name in procs}
        refused = []
        changes = 0
        t0 = time.monotonic()
        next_rss, next_change = 0.0, CHANGE_S
        while True:
            t = time.monotonic() - t0
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f'{name} exited with {p.returncode} after {t:.0f} s (log in {tmp})')
            if t >= next_rss:
                for name, p in procs.items():
                    rss[name].append((t, _rss_mb(p.pid)))
                next_rss += RSS_PERIOD_S
            if t >= seconds:
                break
            if t >= next_change:
                change = CHANGES[changes % len(CHANGES)]
                for name, ok, reason in probe.params.set(change):
                    if not ok:
                        refused.append(f'{name}: {reason}')
                changes += 1
                next_change += CHANGE_S
            probe.spin_for(min(next_rss, next_change, seconds) - (time.monotonic() - t0))
        probe.spin_for(1.0)
        load_end = os.getloadavg()
        blocks_in_run = len(probe.stamps[POINTS[0]]) - blocks_at_start
        sim_status = dict(probe.sim_status)
        monitor = {p: dict(v) for p, v in probe.monitor.items()}
        stamps = {p: list(s) for p, s in probe.stamps.items()}
    finally:
        for name in ('simulator', 'monitor', 'recorder'):        # the recorder last: it gets everything
            if name in procs:
                stop(procs[name], timeout=30)
        for f in logs.values():
            f.close()
        probe.close()
    block_size = int(float(sim_status.get('block_size', 1000)))
    rate = float(sim_status.get('sample_rate_hz', 20000.0))
    period_ns = block_size / rate * 1e9
    bag_check = _check_bag(bag, period_ns)
    if not os.environ.get('BENCH_SOAK_KEEP_BAG'):
        shutil.rmtree(bag)              # ~0.4 MB per second of run; the logs stay in ``tmp``
    with open(os.path.join(tmp, 'recorder.log')) as f:
        wrote = [ln.strip() for ln in f if 'wrote' in ln]
    result = {
        'seconds': seconds, 'load_average_start_end': (load_start, load_end),
        'parameter_changes': changes, 'parameter_changes_refused': refused,
        'rss_mb': {name: {'after_warmup': s[0][1], 'final': s[-1][1], 'ratio': s[-1][1] / s[0][1],
                          'growth_mb_per_min': _slope_mb_per_min(s),
                          'growth_second_half_mb_per_min': _slope_mb_per_min([x for x in s if x[0] >= seconds / 2])}
                   for name, s in rss.items()},
        'simulator': {k: sim_status.get(k) for k in ('overruns', 'blocks_published', 'achieved_real_time_factor',
                                                     'divergences', 'publish_late_max_ms')},
        'monitor': {p: {k: v.get(k) for k in ('malformed_blocks', 'gaps', 'speed_rpm', 'level', 'message')}
                    for p, v in monitor.items()},
        'monitor_worst_level': dict(probe.worst_monitor_level),
        'probe_blocks': {p: len(s) for p, s in stamps.items()},
        'achieved_real_time_factor_over_run': blocks_in_run * period_ns * 1e-9 / seconds,
        'missing_at_probe': {p: _missing_blocks(s, period_ns) for p, s in stamps.items()},
        'bag': bag_check, 'recorder_summary': wrote[-1] if wrote else '',
        'logs': tmp,
    }
    _print(result)
    return result


def _print(r):
    la = r['load_average_start_end']
    print(f"   machine load average (1/5/15 min) {la[0][0]:.1f}/{la[0][1]:.1f}/{la[0][2]:.1f} at the start, "
          f"{la[1][0]:.1f}/{la[1][1]:.1f}/{la[1][2]:.1f} at the end ({os.cpu_count()} CPUs)")
    refused = r['parameter_changes_refused']
    print(f"   {r['seconds']:.0f} s at real time, {r['parameter_changes']} parameter changes "
          f"({len(refused)} refused{': ' + '; '.join(refused) if refused else ''})")
    for name, m in r['rss_mb'].items():
        print(f"   {name}: RSS {m['after_warmup']:.1f} -> {m['final']:.1f} MB (ratio {m['ratio']:.3f}), growth "
              f"{m['growth_mb_per_min']:+.3f} MB/min over the run, {m['growth_second_half_mb_per_min']:+.3f} MB/min "
              f"over the second half")
    s = r['simulator']
    print(f"   simulator: {s['overruns']} overruns, {s['blocks_published']} blocks published, achieved factor "
          f"{r['achieved_real_time_factor_over_run']:.3f} over the run ({s['achieved_real_time_factor']} in its last "
          f"diagnostics window), {s['divergences']} divergences, latest block late by at most "
          f"{s['publish_late_max_ms']} ms (last window)")
    print('   monitor: ' + ', '.join(f"{p} malformed {m['malformed_blocks']} gaps {m['gaps']} "
                                     f"(last: {m['message']})" for p, m in r['monitor'].items()))
    print(f"   monitor worst level (0 OK .. 2 ERROR, STALE left out): {r['monitor_worst_level']}")
    print(f"   probe: blocks {r['probe_blocks']}, missing {r['missing_at_probe']}")
    b = r['bag']
    print(f"   bag: {b['files']} file(s), {b['bytes'] / 1e6:.1f} MB, {b['messages_read']} messages read "
          f"({b['messages_indexed']} indexed, {b['messages_mcap_reader']} by the mcap reader), "
          f"{b['undecodable_accel']} undecodable; accel blocks {b['accel_blocks']}, missing {b['missing_in_bag']}")
    print(f"   recorder: {r['recorder_summary']}")


if __name__ == '__main__':
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=SECONDS, help=f'run time after warm-up (default {SECONDS:g})')
    a = ap.parse_args()
    run(a.seconds)
