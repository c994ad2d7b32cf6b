"""The per-point block stream (loco_vib.monitor.stream): the sample rate comes from the configuration
or the majority of recent blocks, never from the first block alone (issue 12, item 1)."""
import numpy as np
import pytest

from loco_vib.monitor import PointMonitor
from loco_vib.monitor.stream import MalformedBlock, PointStream, StampClock, block_rate_hz
from loco_vib.monitor.synthetic import synthesize

FS = 20000.0
BLOCK = 1000


def t_field(n, fs):
    """The t field as the block layout carries it: float32 seconds since the stamp."""
    return (np.arange(n) / fs).astype(np.float32).astype(np.float64)


def make_stream(rate_hz=None):
    built = []

    def make(fs):
        built.append(fs)
        return PointMonitor(sample_rate_hz=fs, window_s=0.5, update_period_s=0.25)
    return PointStream(make, rate_hz=rate_hz), built


def good_blocks(k0, k1, accel):
    for k in range(k0, k1):
        yield k * BLOCK / FS, t_field(BLOCK, FS), accel[k * BLOCK:(k + 1) * BLOCK]


def test_block_rate_from_float32_t_is_the_true_rate():
    for fs in (1000.0, 20000.0, 51200.0, 1e6):
        for n in (2, 100, 20000):
            assert block_rate_hz(t_field(n, fs)) == pytest.approx(fs, rel=1e-6)
    assert block_rate_hz([0.0]) is None


@pytest.mark.parametrize('t, why', [
    ([0.0, 1e-3, np.nan], 'not finite'),
    ([0.0, 2e-3, 1e-3], 'not increasing'),
    ([0.0, 0.0, 0.0], 'not increasing'),
    ([0.0, 1e-3, 2e-3, 4e-3, 5e-3], 'not uniformly spaced'),     # a dropped sample
    ([], 'empty'),
])
def test_bad_time_fields_are_named(t, why):
    with pytest.raises(MalformedBlock, match=why):
        block_rate_hz(np.asarray(t, dtype=float))


def test_bad_first_block_does_not_lock_the_point_out():
    """The issue's case: a first block with t spaced 1 ms, then valid 20 kHz blocks. The stream
    re-locks at 20 kHz after a majority of blocks agree and the held good blocks are not lost."""
    accel = synthesize(2.0, FS, 3200, seed=5).accel
    stream, built = make_stream()
    verdict = stream.push(0.0, t_field(BLOCK, 1000.0), accel[:BLOCK])
    assert verdict == 'accepted' and built == [1000.0]                     # provisional lock
    verdicts = [stream.push(*b) for b in good_blocks(1, 40, accel)]
    assert verdicts[:2] == ['held', 'held'] and verdicts[2] == 'relocked'
    assert set(verdicts[3:]) == {'accepted'}
    assert built == [1000.0, FS] and stream.rate_hz == FS
    assert stream.relocks == 1 and stream.malformed == 1                     # only the bad block is lost
    assert stream.monitor.counters['blocks'] == 39 and stream.monitor.counters['gaps'] == 0
    # the recovered monitor sees exactly what a monitor fed only the good blocks sees
    ref = PointMonitor(sample_rate_hz=FS, window_s=0.5, update_period_s=0.25)
    for b in good_blocks(1, 40, accel):
        ref.push(b[0], b[2])
    got, want = stream.monitor.update(), ref.update()
    assert got.t_s == want.t_s and got.rms == pytest.approx(want.rms, rel=1e-12)


def test_one_bad_block_inside_a_good_stream_is_dropped_without_relock():
    accel = synthesize(1.0, FS, 3200, seed=6).accel
    stream, built = make_stream()
    for b in good_blocks(0, 5, accel):
        assert stream.push(*b) == 'accepted'
    assert stream.push(5 * BLOCK / FS, t_field(BLOCK, 1000.0), accel[:BLOCK]) == 'held'
    for b in good_blocks(6, 20, accel):
        assert stream.push(*b) == 'accepted'
    assert built == [FS] and stream.relocks == 0
    assert stream.malformed == 1                    # counted once it can no longer win the vote


def test_a_real_rate_change_relocks_without_counting_the_old_blocks():
    stream, built = make_stream()
    x = np.zeros((BLOCK, 3)) + 1.0
    for k in range(10):
        stream.push(k * BLOCK / FS, t_field(BLOCK, FS), x)
    fs2 = 10000.0
    t0 = 10 * BLOCK / FS
    verdicts = [stream.push(t0 + k * BLOCK / fs2, t_field(BLOCK, fs2), x) for k in range(5)]
    assert verdicts == ['held', 'held', 'relocked', 'accepted', 'accepted']
    assert built == [FS, fs2] and stream.malformed == 0 and stream.relocks == 1
    assert stream.monitor.counters['blocks'] == 5


def test_configured_rate_refuses_other_rates_at_once():
    accel = synthesize(1.0, FS, 3200, seed=7).accel
    stream, built = make_stream(rate_hz=FS)
    with pytest.raises(MalformedBlock, match='differs from the configured 20000.000 Hz'):
        stream.push(0.0, t_field(BLOCK, 1000.0), accel[:BLOCK])
    for b in good_blocks(1, 10, accel):
        assert stream.push(*b) == 'accepted'
    assert built == [FS] and stream.malformed == 1


def test_non_finite_samples_and_shape_mismatch_are_malformed_and_do_not_vote():
    stream, built = make_stream()
    x = np.ones((BLOCK, 3))
    bad = x.copy()
    bad[3, 1] = np.inf
    with pytest.raises(MalformedBlock, match='NaN or inf'):
        stream.push(0.0, t_field(BLOCK, FS), bad)
    with pytest.raises(MalformedBlock, match='shape'):
        stream.push(0.0, t_field(BLOCK, FS), x[:10])
    with pytest.raises(MalformedBlock, match='1-sample'):
        stream.push(0.0, [0.0], x[:1])
    assert stream.monitor is None and stream.malformed == 3
    assert stream.push(0.0, t_field(BLOCK, FS), x) == 'accepted'
    assert stream.push(BLOCK / FS, [0.0], x[:1]) == 'accepted'          # one sample fits the lock


def test_stamp_clock_keeps_microseconds_of_epoch_stamps():
    c = StampClock()
    t0 = 1_765_000_000_123_456_789
    assert c.seconds(t0) == pytest.approx(0.123456789, abs=1e-12)
    assert c.seconds(t0 + 50_000) - c.seconds(t0) == pytest.approx(50e-6, abs=1e-12)


def test_one_block_stamped_in_the_future_costs_little():
    """A block stamped 0.5 s ahead: the good blocks after it go back in time; after three of them
    follow each other the point restarts on their timeline, and they are not lost."""
    accel = synthesize(2.0, FS, 3200, seed=8).accel
    stream, built = make_stream()
    for b in good_blocks(0, 10, accel):
        stream.push(*b)
    assert stream.push(0.5 + 10 * BLOCK / FS, t_field(BLOCK, FS), accel[:BLOCK]) == 'accepted'   # a gap, as far as it can tell
    verdicts = [stream.push(*b) for b in good_blocks(10, 30, accel)]
    assert verdicts[:3] == ['held', 'held', 'rewound'] and set(verdicts[3:]) == {'accepted'}
    assert stream.rewinds == 1 and built == [FS, FS]
    assert stream.monitor.counters['blocks'] == 20 and stream.monitor.counters['gaps'] == 0


def test_a_looping_replay_restarts_without_loss_and_a_duplicate_is_dropped():
    accel = synthesize(2.0, FS, 3200, seed=9).accel
    stream, built = make_stream()
    for b in good_blocks(0, 20, accel):
        stream.push(*b)
    blocks = list(good_blocks(0, 20, accel))       # the loop starts over at t = 0
    assert [stream.push(*b) for b in blocks[:4]] == ['held', 'held', 'rewound', 'accepted']
    assert stream.malformed == 0 and stream.monitor.counters['blocks'] == 4
    assert stream.push(*blocks[3]) == 'held'       # a duplicate of the newest block
    assert stream.push(*blocks[4]) == 'accepted'
    assert stream.malformed == 1 and stream.rewinds == 1


def test_a_start_time_too_large_to_resolve_the_samples_is_malformed_and_the_stream_goes_on():
    """At 9e14 s float64 steps are 0.125 s, coarser than a 1 kHz sample: such a block (found by the fuzz test
    after four 1-sample blocks at t = 0) once reached the analysis with an empty window. Now it is refused
    with its reason, and epoch-like times (1.8e9 s, steps of 2.4e-7 s) at 20 kHz still pass."""
    stream = PointStream(lambda fs: PointMonitor(sample_rate_hz=fs, window_s=0.1, update_period_s=0.05))
    for _ in range(4):
        with pytest.raises(MalformedBlock, match='1-sample'):
            stream.push(0.0, np.array([0.0]), np.zeros((1, 3)))
    t_rel = np.arange(50) / 1000.0
    for _ in range(2):
        with pytest.raises(MalformedBlock, match=r'block start time 9\.0072e\+14 s is too large to resolve its '
                                                 r'1000 Hz sample spacing \(float64 steps of 0\.125 s'):
            stream.push(900719938895872.0, t_rel, np.zeros((50, 3)))
    assert stream.malformed == 6 and stream.monitor is None
    fs, n = 20000.0, 2000
    t0 = 1.8e9
    for i in range(3):
        assert stream.push(t0 + i * n / fs, np.arange(n) / fs, np.ones((n, 3))) in ('accepted', 'held', 'relocked')
    assert stream.rate_hz == fs and stream.monitor.ready
    while stream.monitor.ready:
        assert stream.monitor.update(want_spectra=False) is not None
