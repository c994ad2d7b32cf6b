"""A seeded run is bit-reproducible across processes, whether the process compiled the numba kernels
itself or loaded them from numba's on-disk cache (the first run of a fresh clone compiles, every later
run loads). Before, LLVM's floating-point contraction in the vectorised kernels made the two differ by
rounding, which moved ~1 % of the samples by one ADC step at constant speed and up to 0.7 m/s² on a
scenario (a contact's fine-step decision flipped), so the same seed did not give the same bag."""
import os

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from cli_process import run_cli

# a low-speed ramp through re-basings (creep), an outer-race spall and a wheel flat (fine steps)
RUN = ['simulate', '--duration', '1.5', '--speed-rpm', '300', '--set', 'speed_ramp_rpm_per_s=2000',
       '--set', 'speed_rpm=900@0.2', '--fault', 'outer_race@bearing_left:0.1@0.3',
       '--fault', 'flat@wheel_left:40@0.6', '--seed', '3', '--start-time-ns', '1700000000000000000', '--quiet']


def _simulate(out, numba_cache):
    res = run_cli(*RUN, '--out', out, timeout=900, env=dict(os.environ, NUMBA_CACHE_DIR=str(numba_cache)))
    assert res.returncode == 0, res.stderr


def _payloads(path):
    """{topic: [message payload without its header, ...]} of the bag's sample topics, decoded by rosbags."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(path) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic.startswith('/loco_vib/accel/'):
                out.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype).data.tobytes())
            elif conn.topic == '/loco_vib/shaft_speeds':
                out.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype).velocity.tobytes())
    return out


def test_a_compiling_and_a_cache_loading_process_give_the_same_samples(tmp_path):
    cache = tmp_path / 'numba_cache'
    _simulate(tmp_path / 'compiled', cache)           # empty cache: this process compiles every kernel
    assert any(cache.rglob('kernel.advance_block-*.nbi')), 'the first run left no cached kernel'
    _simulate(tmp_path / 'cached', cache)             # this one loads them
    a, b = _payloads(tmp_path / 'compiled'), _payloads(tmp_path / 'cached')
    assert set(a) == set(b) and len(a) == 5
    for topic in sorted(a):
        assert len(a[topic]) == len(b[topic]) == 30, topic
        xa = np.frombuffer(b''.join(a[topic]), dtype='<f4' if 'accel' in topic else '<f8')
        xb = np.frombuffer(b''.join(b[topic]), dtype=xa.dtype)
        moved = np.count_nonzero(xa != xb)
        assert moved == 0, f'{topic}: {moved} of {xa.size} values differ (max {np.max(np.abs(xa - xb)):.3g})'
