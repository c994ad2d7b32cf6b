"""Bag writer/reader throughput on loco_vib's stream, against rosbags' writer in the same run.

Stream per simulated second (the default simulator output): 4 accel topics x 20 blocks of 1000
samples as PointCloud2 (16 B/sample, about 16 kB/message), JointState at 20 Hz, /clock at 20 Hz,
/diagnostics at 1 Hz: about 1.3 MB/s. The requirement is to sustain >= 10x that.
Run: python -m bench.bench_bag
"""
import os
import shutil
import tempfile
import time

import numpy as np

from loco_vib.bag import BagWriter, open_bag
from loco_vib.topics import cdr

STREAM_SECONDS = 20
POINTS = ('axlebox_left', 'axlebox_right', 'gearbox', 'motor')
BLOCKS_PER_S = 20
BLOCK = 1000
REQUIRED_FACTOR = 10.0


def make_stream(seconds=STREAM_SECONDS):
    rng = np.random.default_rng(0)
    out = []
    t0 = 1_765_000_000_000_000_000
    dt = 1_000_000_000 // BLOCKS_PER_S
    for k in range(seconds * BLOCKS_PER_S):
        t = t0 + k * dt
        for p in POINTS:
            out.append((f'/loco_vib/accel/{p}', 'sensor_msgs/msg/PointCloud2',
                        cdr.encode_accel_block(p, t, 20000.0, rng.normal(scale=5.0, size=(BLOCK, 3))), t))
        out.append(('/loco_vib/joint_states', 'sensor_msgs/msg/JointState',
                    cdr.encode_joint_state(t, ['motor_shaft', 'axle'], [k, k], [335.0, 67.0], [2e3, 1e4]), t))
        out.append(('/clock', 'rosgraph_msgs/msg/Clock', cdr.encode_clock(t - t0), t))
        if k % BLOCKS_PER_S == 0:
            out.append(('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                        cdr.encode_diagnostic_array(t, [{'level': 0, 'name': f'n{i}', 'message': 'ok',
                                                         'values': {'rms_g': '0.1'}} for i in range(8)]), t))
    return out


def _best_of(fn, repeats=3):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def run():
    stream = make_stream()
    n_bytes = sum(len(raw) for _, _, raw, _ in stream)
    stream_rate = n_bytes / STREAM_SECONDS  # bytes per simulated second (1x real time)
    tmp = tempfile.mkdtemp(prefix='bench_bag_')
    results = []
    try:
        counter = [0]

        def ours(compression='zstd'):
            counter[0] += 1
            with BagWriter(os.path.join(tmp, f'ours{counter[0]}'), compression=compression) as w:
                for topic, msg_type, raw, t in stream:
                    w.add_topic(topic, msg_type)
                    w.write(topic, raw, t)

        def reference():
            from rosbags.rosbag2 import StoragePlugin, Writer
            from rosbags.typesys import Stores, get_typestore
            ts = get_typestore(Stores.ROS2_JAZZY)
            counter[0] += 1
            with Writer(os.path.join(tmp, f'ref{counter[0]}'), version=9, storage_plugin=StoragePlugin.MCAP) as w:
                conns = {}
                for topic, msg_type, raw, t in stream:
                    if topic not in conns:
                        conns[topic] = w.add_connection(topic, msg_type, typestore=ts)
                    w.write(conns[topic], t, raw)

        t_ours = _best_of(ours)
        t_ours_none = _best_of(lambda: ours('none'))
        try:
            t_ref = _best_of(reference)
        except ImportError:
            t_ref = float('nan')
        bag_dir = os.path.join(tmp, 'ours1')

        def read():
            with open_bag(bag_dir) as bag:
                for _ in bag.messages():
                    pass
        t_read = _best_of(read)
        file_bytes = sum(os.path.getsize(os.path.join(bag_dir, f)) for f in os.listdir(bag_dir))

        for name, seconds, baseline in (('bag_write', t_ours, t_ref), ('bag_write_uncompressed', t_ours_none, t_ref),
                                        ('bag_read', t_read, None)):
            mb_s = n_bytes / seconds / 1e6
            results.append({
                'name': name, 'seconds': seconds, 'messages': len(stream), 'payload_bytes': n_bytes,
                'MB_per_s': mb_s, 'msgs_per_s': len(stream) / seconds,
                'x_realtime_default_stream': n_bytes / seconds / stream_rate,
                'required_x_realtime': REQUIRED_FACTOR if name == 'bag_write' else None,
                'baseline': 'rosbags.rosbag2.Writer (mcap, uncompressed)' if baseline is not None else None,
                'baseline_seconds': baseline,
                'speedup_vs_baseline': (baseline / seconds) if baseline else None,
                'file_bytes': file_bytes,
            })
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for r in results:
        line = (f"{r['name']:<22} {r['MB_per_s']:8.1f} MB/s {r['msgs_per_s']:9.0f} msg/s  "
                f"{r['x_realtime_default_stream']:6.1f}x the default stream ({stream_rate / 1e6:.2f} MB/s)")
        if r['required_x_realtime']:
            line += f", required {r['required_x_realtime']:.0f}x"
        if r['speedup_vs_baseline']:
            line += f"; {r['speedup_vs_baseline']:.2f}x the speed of {r['baseline']}"
        print(line)
    return results


if __name__ == '__main__':
    run()
