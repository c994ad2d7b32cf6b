"""Bag writer/reader throughput on loco_vib's stream, against the former hand-written bag layer and
rosbags' writer in the same run.

Stream per simulated second (the default simulator output): 4 accel topics x 20 blocks of 1000
samples as PointCloud2 (16 B/sample, about 16 kB/message), JointState at 20 Hz, /clock at 20 Hz,
/diagnostics at 1 Hz: about 1.3 MB/s. The requirement is to sustain >= 10x that.
The baseline is loco_vib/bag as it was before it moved onto the mcap library (commit a47dc02's
parent), loaded from git history. The cases run interleaved, ROUNDS times; each keeps its least CPU
time (process time: the machine is shared, wall time is reported too).
Run: python -m bench.bench_bag
"""
import importlib
import os
import shutil
import subprocess
import sys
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
ROUNDS = int(os.environ.get('BENCH_BAG_ROUNDS', '11'))
HANDWRITTEN_REV = 'a47dc02^'
HANDWRITTEN_FILES = ('mcapio', 'writer', 'reader', 'msgdef', 'qos', 'metadata')


def handwritten_bag(tmp):
    """(writer module, reader module) of the former hand-written bag layer, from git; None without git."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    pkg = os.path.join(tmp, 'handwritten', '_handwritten_bag')
    os.makedirs(pkg)
    try:
        for name in HANDWRITTEN_FILES:
            src = subprocess.run(['git', '-C', root, 'show', f'{HANDWRITTEN_REV}:loco_vib/bag/{name}.py'],
                                 check=True, capture_output=True).stdout
            with open(os.path.join(pkg, name + '.py'), 'wb') as f:
                f.write(src)
    except (OSError, subprocess.CalledProcessError):
        return None
    open(os.path.join(pkg, '__init__.py'), 'w').close()
    sys.path.insert(0, os.path.dirname(pkg))
    return (importlib.import_module('_handwritten_bag.writer'), importlib.import_module('_handwritten_bag.reader'))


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


def run():
    stream = make_stream()
    n_bytes = sum(len(raw) for _, _, raw, _ in stream)
    stream_rate = n_bytes / STREAM_SECONDS  # bytes per simulated second (1x real time)
    tmp = tempfile.mkdtemp(prefix='bench_bag_')
    results = []
    try:
        counter = [0]
        old = handwritten_bag(tmp)

        def write(writer_cls, compression='zstd'):
            counter[0] += 1
            with writer_cls(os.path.join(tmp, f'bag{counter[0]}'), compression=compression) as w:
                for topic, msg_type, raw, t in stream:
                    w.add_topic(topic, msg_type)
                    w.write(topic, raw, t)

        def rosbags_writer():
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

        write(BagWriter)
        bag_dir = os.path.join(tmp, 'bag1')

        def read(open_fn):
            with open_fn(bag_dir) as bag:
                for _ in bag.messages():
                    pass

        cases = {'bag_write': lambda: write(BagWriter), 'bag_write_uncompressed': lambda: write(BagWriter, 'none'),
                 'bag_read': lambda: read(open_bag), 'rosbags_write': rosbags_writer}
        if old is not None:
            cases.update({'handwritten_write': lambda: write(old[0].BagWriter),
                          'handwritten_write_uncompressed': lambda: write(old[0].BagWriter, 'none'),
                          'handwritten_read': lambda: read(old[1].open_bag)})
        for fn in cases.values():
            fn()   # warm-up: imports, typestore, message definitions
        cpu, wall = {k: float('inf') for k in cases}, {k: float('inf') for k in cases}
        for _ in range(ROUNDS):
            for name, fn in cases.items():
                t, c = time.perf_counter(), time.process_time()
                fn()
                cpu[name] = min(cpu[name], time.process_time() - c)
                wall[name] = min(wall[name], time.perf_counter() - t)
            for d in os.listdir(tmp):
                if d not in ('bag1', 'handwritten'):
                    shutil.rmtree(os.path.join(tmp, d))
        file_bytes = sum(os.path.getsize(os.path.join(bag_dir, f)) for f in os.listdir(bag_dir))
        load = os.getloadavg()[0]
        for name, base in (('bag_write', 'handwritten_write'), ('bag_read', 'handwritten_read'),
                           ('bag_write_uncompressed', 'handwritten_write_uncompressed')):
            seconds = cpu[name]
            results.append({
                'name': name, 'cpu_seconds': seconds, 'wall_seconds': wall[name], 'messages': len(stream),
                'payload_bytes': n_bytes, 'MB_per_s': n_bytes / seconds / 1e6, 'msgs_per_s': len(stream) / seconds,
                'x_realtime_default_stream': n_bytes / seconds / stream_rate,
                'required_x_realtime': REQUIRED_FACTOR if name == 'bag_write' else None,
                'baseline': f'the hand-written bag layer ({HANDWRITTEN_REV})' if base in cpu else None,
                'baseline_cpu_seconds': cpu.get(base),
                'speedup_vs_baseline': cpu[base] / seconds if base in cpu else None,
                'rosbags_writer_cpu_seconds': cpu['rosbags_write'] if 'uncompressed' in name else None,
                'file_bytes': file_bytes, 'rounds': ROUNDS, 'load_average_1min': load,
            })
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for r in results:
        line = (f"{r['name']:<22} {r['MB_per_s']:8.1f} MB/s {r['msgs_per_s']:9.0f} msg/s (CPU time)  "
                f"{r['x_realtime_default_stream']:6.1f}x the default stream ({stream_rate / 1e6:.2f} MB/s)")
        if r['required_x_realtime']:
            line += f", required {r['required_x_realtime']:.0f}x"
        if r['speedup_vs_baseline']:
            line += f"; {r['speedup_vs_baseline']:.2f}x the speed of {r['baseline']}"
        if r['rosbags_writer_cpu_seconds']:
            line += f"; {r['rosbags_writer_cpu_seconds'] / r['cpu_seconds']:.2f}x rosbags' writer (uncompressed)"
        print(line)
    print(f'   load average {results[0]["load_average_1min"]:.1f}, best of {ROUNDS} interleaved rounds')
    return results


if __name__ == '__main__':
    run()
