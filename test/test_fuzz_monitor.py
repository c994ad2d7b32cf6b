"""Fuzz the monitor's input surface (issue 12): the block decoder (PointCloud2 → arrays, the node's
``pointcloud2_to_accel``) and the per-point stream state machine (``PointStream``) with random
layouts, widths, stamps, rates, NaN/inf and orders. Properties: only ``MalformedBlock`` (a
ValueError the node counts) ever leaves decoder + stream + analysis, the counters stay consistent,
and a valid 20 kHz stream after any of it is analysed normally at 20 kHz. Hypothesis runs
derandomized (the same examples every run), so a failure reproduces."""
import array

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import PointCloud2, PointField

from loco_vib.monitor import PointMonitor
from loco_vib.monitor.stream import MalformedBlock, PointStream, StampClock
from loco_vib.ros.messages import accel_block_to_pointcloud2, pointcloud2_to_accel, time_from_ns

FS = 20000.0
BLOCK = 500
FUZZ = settings(derandomize=True, deadline=None, max_examples=150, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=32)
RATES = st.sampled_from([FS, FS, 1000.0, 10000.0, 51200.0, 100.0, 1e6]) | st.floats(1.0, 2e6)


def monitor_factory(fs):
    return PointMonitor(sample_rate_hz=fs, window_s=0.1, update_period_s=0.05)


def run_like_the_node(stream, clock, msg):
    """What MonitorNode._on_accel and _on_timer do with one message (minus ROS and logging)."""
    try:
        try:
            stamp_ns, t_rel, accel = pointcloud2_to_accel(msg)
        except ValueError as exc:
            raise stream.reject(exc) from None
        stream.push(clock.seconds(stamp_ns), t_rel, accel)
    except MalformedBlock:
        pass
    mon = stream.monitor
    while mon is not None and mon.ready:
        mon.update(want_spectra=False)


@st.composite
def pointclouds(draw):
    """A PointCloud2 that is the loco_vib layout, or that layout broken in one or more ways."""
    n = draw(st.integers(0, 1200))
    fs = draw(RATES)
    t = (np.arange(n) / fs).astype(np.float32)
    kind = draw(st.sampled_from(['good', 'nan_accel', 'inf_t', 'reversed_t', 'random_t', 'huge',
                                 'random_bytes', 'layout']))
    acc = np.asarray(draw(st.lists(st.floats(-100, 100, width=32), min_size=3, max_size=3)), np.float32)
    block = np.empty((n, 4), np.float32)
    block[:, 0] = t
    block[:, 1:] = acc + np.sin(np.arange(n))[:, None].astype(np.float32)
    if n and kind == 'nan_accel':
        block[draw(st.integers(0, n - 1)), draw(st.integers(1, 3))] = draw(FLOATS.filter(lambda v: not np.isfinite(v)))
    elif n and kind == 'inf_t':
        block[draw(st.integers(0, n - 1)), 0] = np.inf
    elif kind == 'reversed_t':
        block[:, 0] = t[::-1]
    elif n and kind == 'random_t':
        block[:, 0] = np.asarray(draw(st.lists(FLOATS, min_size=n, max_size=n)), np.float32)
    elif kind == 'huge':
        block[:, 1:] = np.float32(3.4e38) * np.sign(block[:, 1:] + 0.5)
    data = block.tobytes()
    if kind == 'random_bytes':
        data = draw(st.binary(min_size=0, max_size=16 * n + 8))
    fields = [('t', 0), ('ax', 4), ('ay', 8), ('az', 12)]
    height, point_step, row_step, bigendian, width = 1, 16, 16 * n, False, n
    if kind == 'layout':
        what = draw(st.sampled_from(['drop', 'swap', 'dtype', 'offset', 'height', 'step', 'row', 'width',
                                     'endian', 'extra']))
        if what == 'drop':
            fields = fields[:-1]
        elif what == 'swap':
            fields = [fields[1], fields[0]] + fields[2:]
        elif what == 'offset':
            fields = [(name, off + 1) for name, off in fields]
        elif what == 'height':
            height = draw(st.integers(0, 3).filter(lambda h: h != 1))
        elif what == 'step':
            point_step = draw(st.integers(0, 64).filter(lambda s: s != 16))
        elif what == 'row':
            row_step = draw(st.integers(0, 2 ** 32 - 1))
        elif what == 'width':
            width = draw(st.integers(0, 2 ** 32 - 1))
        elif what == 'endian':
            bigendian = True
        elif what == 'extra':
            fields = fields + [('intensity', 16)]
    msg = PointCloud2()
    msg.header.stamp = time_from_ns(draw(st.integers(0, 2 ** 31 * 10 ** 9 - 1)))
    msg.header.frame_id = 'p'
    msg.height = height
    msg.width = width
    datatype = draw(st.sampled_from([PointField.FLOAT32] * 5 + [PointField.FLOAT64, PointField.INT32])) \
        if kind == 'layout' else PointField.FLOAT32
    msg.fields = [PointField(name=name, offset=off, datatype=datatype, count=1) for name, off in fields]
    msg.is_bigendian = bigendian
    msg.point_step = point_step
    msg.row_step = row_step
    buf = array.array('B')
    buf.frombytes(data)
    msg.data = buf
    msg.is_dense = True
    return msg


def good_stream(stamp0_ns, count):
    rng = np.random.default_rng(1)
    for k in range(count):
        yield accel_block_to_pointcloud2('p', stamp0_ns + k * BLOCK * 50_000, FS, rng.normal(0, 1, (BLOCK, 3)))


def assert_recovers(stream, clock, stamp0_ns):
    """A valid 20 kHz stream after the junk: the stream settles at 20 kHz and analyses windows."""
    updates = 0
    for msg in good_stream(stamp0_ns, 20):
        before = stream.monitor
        done_before = before.counters['updates'] if before is not None else 0
        run_like_the_node(stream, clock, msg)
        updates += stream.monitor.counters['updates'] - (done_before if stream.monitor is before else 0)
    assert stream.rate_hz == FS
    assert updates >= 5, updates


@FUZZ
@given(st.lists(pointclouds(), min_size=1, max_size=8))
def test_random_pointclouds_never_escape_and_the_stream_recovers(msgs):
    stream, clock = PointStream(monitor_factory), StampClock()
    for msg in msgs:
        run_like_the_node(stream, clock, msg)
    assert 0 <= stream.malformed <= len(msgs)
    assert_recovers(stream, clock, 1_765_000_000_000_000_000)


@st.composite
def decoded_blocks(draw):
    """(t0_s, t_rel, accel) as the decoder returns them, with random rates, widths, stamps."""
    n = draw(st.integers(1, 800))
    fs = draw(RATES)
    t_rel = (np.arange(n) / fs).astype(np.float32).astype(np.float64)
    t0 = draw(st.floats(-1e9, 1e9) | st.sampled_from([0.0, 1.0, 1e-3]) | FLOATS.map(float))
    accel = np.full((n, 3), draw(st.floats(-1e3, 1e3)))
    if draw(st.booleans()):
        accel[draw(st.integers(0, n - 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    return t0, t_rel, accel


@FUZZ
@given(st.lists(decoded_blocks(), min_size=1, max_size=12), st.booleans(), st.randoms(use_true_random=False))
def test_stream_state_machine_any_order(blocks, configured, rnd):
    rnd.shuffle(blocks)
    stream = PointStream(monitor_factory, rate_hz=FS if configured else None)
    rates_seen = set()
    for t0, t_rel, accel in blocks:
        try:
            stream.push(t0, t_rel, accel)
        except MalformedBlock:
            pass
        if stream.monitor is not None:
            rates_seen.add(stream.rate_hz)
            while stream.monitor.ready:
                stream.monitor.update(want_spectra=False)
    assert 0 <= stream.malformed <= len(blocks)
    if configured:
        assert rates_seen <= {FS}
    clock = StampClock()
    assert_recovers(stream, clock, 1_900_000_000_000_000_000)


@pytest.mark.parametrize('bad_rate', [1000.0, 19000.0, 1e6])
def test_bad_first_blocks_at_any_rate_then_recovery(bad_rate):
    """Seeded, not generated: up to two bad-rate blocks first (the issue's case and worse)."""
    for n_bad in (1, 2):
        stream, clock = PointStream(monitor_factory), StampClock()
        rng = np.random.default_rng(int(bad_rate) + n_bad)
        for k in range(n_bad):
            run_like_the_node(stream, clock, accel_block_to_pointcloud2('p', k * 10 ** 8, bad_rate,
                                                                        rng.normal(size=(BLOCK, 3))))
        assert_recovers(stream, clock, 10 ** 9)
        assert stream.malformed == n_bad and stream.relocks == 1
