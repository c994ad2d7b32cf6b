"""End-to-end recorder throughput and replay timing error on a real ROS graph (separate processes).

A publisher process sends FACTOR x the default simulator stream (4 accel topics x 20 blocks/s of
1000 samples as PointCloud2, JointState and /clock at 20 Hz, /diagnostics at 1 Hz) for SECONDS;
the recorder node records it; the counts in the bag are compared with what was sent (the baseline
measured in the same run). Then the replay node plays the bag at rate 1 and reports its send-time
error against the ideal schedule.
Run: python -m bench.bench_record   (ROS domain 79, localhost only)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench.ros_procs import ros_env
from bench.ros_procs import stop as _stop

FACTOR = 10
SECONDS = 5.0
POINTS = ('bearing_left', 'bearing_right', 'wheel_left', 'wheel_right')
BLOCK = 1000
BLOCKS_PER_S = 20
DOMAIN = 79 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))


def publisher_main(argv):
    import argparse

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState, PointCloud2

    from loco_vib.topics import cdr

    ap = argparse.ArgumentParser()
    ap.add_argument('--factor', type=float, default=FACTOR)
    ap.add_argument('--seconds', type=float, default=SECONDS)
    ap.add_argument('--qos', choices=('sensor', 'reliable'), default='sensor')
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    qos = qos_profile_sensor_data if a.qos == 'sensor' else QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {f'/loco_vib/accel/{p}': node.create_publisher(PointCloud2, f'/loco_vib/accel/{p}', qos) for p in POINTS}
    js = node.create_publisher(JointState, '/loco_vib/shaft_speeds', qos)
    clock = node.create_publisher(Clock, '/clock', 10)
    diag = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    rng = np.random.default_rng(0)
    blocks = {p: [cdr.encode_accel_block(p, 0, 20000.0, rng.normal(size=(BLOCK, 3))) for _ in range(4)] for p in POINTS}
    deadline = time.monotonic() + 30
    everything = list(pubs.values()) + [js, clock, diag]
    while time.monotonic() < deadline and not all(p.get_subscription_count() for p in everything):
        rclpy.spin_once(node, timeout_sec=0.05)
    # the writer side matches first; give the recorder's readers time to match too, so that start-up
    # losses are not counted as throughput losses
    settle = time.monotonic() + 1.0
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.05)
    period = 1.0 / (BLOCKS_PER_S * a.factor)
    n_blocks = int(a.seconds / period)
    sent = {}
    nbytes = 0
    t0 = time.monotonic()
    for k in range(n_blocks):
        target = t0 + k * period
        now = time.monotonic()
        if target > now:
            time.sleep(target - now)
        for p in POINTS:
            raw = blocks[p][k % 4]
            pubs[f'/loco_vib/accel/{p}'].publish(raw)
            nbytes += len(raw)
        raw = cdr.encode_joint_state(k, ['motor_shaft', 'axle'], [k, k], [335.0, 67.0], [2e3, 1e4])
        js.publish(raw)
        clock.publish(cdr.encode_clock(k * 50_000_000))
        nbytes += len(raw) + 12
        if k % int(BLOCKS_PER_S * a.factor) == 0:
            diag.publish(cdr.encode_diagnostic_array(k, [{'level': 0, 'name': 'x', 'values': {'a': 'b'}}]))
            sent['/diagnostics'] = sent.get('/diagnostics', 0) + 1
    elapsed = time.monotonic() - t0
    for p in POINTS:
        sent[f'/loco_vib/accel/{p}'] = n_blocks
    sent['/loco_vib/shaft_speeds'] = n_blocks
    sent['/clock'] = n_blocks
    time.sleep(1.0)
    print(json.dumps({'sent': sent, 'seconds': elapsed, 'bytes': nbytes}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


def _env():
    return ros_env(DOMAIN)


def _record_once(tmp, qos, factor=FACTOR):
    from loco_vib.bag import open_bag
    bindir = os.path.dirname(sys.executable)
    out = os.path.join(tmp, f'rec_{qos}_{factor:g}')
    env = _env()
    rec = subprocess.Popen([os.path.join(bindir, 'recorder'), '--ros-args', '-p', f'output:={out}',
                            '-p', 'discovery_period_s:=0.1'], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        pub = subprocess.run([sys.executable, '-m', 'bench.bench_record', 'publish', '--qos', qos,
                              '--factor', str(factor)], env=env,
                             capture_output=True, text=True, timeout=120,
                             cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    finally:
        _stop(rec)
    rec_err = rec.stderr.read()
    if pub.returncode != 0:
        raise RuntimeError(f'publisher failed: {pub.stderr[-2000:]}')
    sent = json.loads(pub.stdout.strip().splitlines()[-1])
    with open_bag(out) as bag:
        counts = {t: info.message_count for t, info in bag.topics.items()}
    recorded = sum(counts.get(t, 0) for t in sent['sent'])
    total_sent = sum(sent['sent'].values())
    dropped_line = [ln for ln in rec_err.splitlines() if 'dropped' in ln and 'wrote' in ln]
    return out, {
        'name': f'recorder_{factor:g}x_stream_{qos}_qos', 'publisher_seconds': sent['seconds'],
        'sent_messages': total_sent, 'recorded_messages': recorded,
        'recorded_fraction': recorded / total_sent, 'lost_messages': total_sent - recorded,
        'recorder_summary': dropped_line[0] if dropped_line else rec_err[-300:],
        'sent_MB_per_s': sent['bytes'] / sent['seconds'] / 1e6,
        'achieved_x_default_stream': factor * (SECONDS / sent['seconds']),
        'per_topic_sent': sent['sent'], 'per_topic_recorded': {t: counts.get(t, 0) for t in sent['sent']},
    }


def _replay_timing(bag, rate=1.0):
    bindir = os.path.dirname(sys.executable)
    report = bag + f'_replay_{rate}.json'
    res = subprocess.run([os.path.join(bindir, 'replay'), '--ros-args', '-p', f'bag:={bag}', '-p', f'rate:={rate}',
                          '-p', f'report_file:={report}'], env=_env(), capture_output=True, text=True, timeout=120)
    if res.returncode != 0:
        raise RuntimeError(f'replay failed: {res.stderr[-2000:]}')
    with open(report) as f:
        rep = json.load(f)
    t = rep['timing_error']
    return {'name': f'replay_timing_error_rate_{rate:g}', 'messages': t['messages'],
            'mean_ms': t['mean_s'] * 1e3, 'p50_ms': t['p50_s'] * 1e3, 'p99_ms': t['p99_s'] * 1e3,
            'max_ms': t['max_s'] * 1e3}


def run():
    results = []
    with tempfile.TemporaryDirectory(prefix='bench_record_') as tmp:
        bag = None
        for qos in ('sensor', 'reliable'):
            bag_q, r = _record_once(tmp, qos)
            bag = bag or bag_q
            results.append(r)
            print(f"{r['name']}: recorded {r['recorded_messages']}/{r['sent_messages']} messages "
                  f"({r['recorded_fraction']:.4f} of what was sent) at {r['sent_MB_per_s']:.1f} MB/s, "
                  f"{r['achieved_x_default_stream']:.1f}x the default stream; {r['recorder_summary'].strip()}")
        for rate in (1.0,):
            r = _replay_timing(bag, rate)
            results.append(r)
            print(f"{r['name']}: {r['messages']} messages, send error vs ideal schedule mean {r['mean_ms']:.3f} ms, "
                  f"p50 {r['p50_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms, max {r['max_ms']:.3f} ms")
    return results


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == 'publish':
        sys.exit(publisher_main(sys.argv[2:]))
    run()
