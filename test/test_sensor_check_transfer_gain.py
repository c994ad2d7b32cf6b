"""The sensor check's gain judged across points by frequency (``transfer_check``), where the per-bin
rule has no reference for the window's speed (docs/sensor_check.md "The sensor check away from one operating
point"; bench_sensors ``transfer``, ``transfer-drive``).

References: a known linear filter between two signals (its frequency response by scipy.signal.freqz,
coherence 1), scipy.signal.welch and scipy.signal.coherence per pair (not the module's assembly), the
dB of a factor applied to one point's recorded samples (a closed form), and the whole path (simulate →
analyze) on a speed ramp beyond the learnt speeds, where the monitor of e2ad42c judged no gain."""
import math

import numpy as np
import pytest
from scipy import signal

from loco_vib.monitor.sensor_check import SensorCheck, SensorCheckSettings, speed_bin
from loco_vib.monitor.transfer_check import (CROSS_GAIN_CELL_TOLERANCE_DB, TRANSFER_NPERSEG, TransferGainCheck,
                                             gain_verdicts, pair_shifts, point_shifts, transfer_reference,
                                             transfer_spectra)
from test_sensor_check_drive_cycle import analyze_ramp_with_sensor_fault
from test_sensor_check_polarity import ramp  # noqa: F401  (the FE ramp fixture, one definition)

FS = 20000.0
N = int(FS)
REFERENCE_ENDS = (1.0, 1.5, 2.0, 2.5)
UNREFERENCED_ENDS = (5.5, 6.0)         # bin 159: no learnt bin (156–157) within one (test_sensor_check_drive_cycle)
ST = SensorCheckSettings(reference_windows=len(REFERENCE_ENDS))


def _window(x, rpm, end):
    k = int(round(end * FS))
    return {p: v[:, k - N:k] for p, v in x.items()}, float(np.mean(rpm[k - N:k]))


def test_transmissibility_of_a_known_filter_is_its_frequency_response():
    """Point b = a filtered by a known FIR (every axis): coherence ≈ 1 and T(b, a) = 20·log10 |H(f)|
    from scipy.signal.freqz where the filter passes; a third point of independent noise is incoherent."""
    rng = np.random.default_rng(1)
    a = rng.standard_normal((3, N))
    taps = signal.firwin(31, [500.0, 3000.0], pass_zero=False, fs=FS)
    b = signal.lfilter(taps, 1.0, a, axis=1)
    names, pairs, T, coherence, f = transfer_spectra({'a': a, 'b': b, 'c': rng.standard_normal((3, N))}, FS)
    assert names == ['a', 'b', 'c'] and pairs == [(0, 1), (0, 2), (1, 2)]
    assert f[1] == pytest.approx(FS / TRANSFER_NPERSEG)
    _, h = signal.freqz(taps, worN=f, fs=FS)
    passing = (f > 800.0) & (f < 2700.0)
    assert np.all(coherence[0][:, passing] > 0.97)
    assert -T[0][:, passing] == pytest.approx(np.broadcast_to(20 * np.log10(np.abs(h[passing])), (3, passing.sum())),
                                              abs=0.3)
    assert np.median(coherence[1]) < 0.1 and np.median(coherence[2]) < 0.1


def test_the_pair_quantities_are_scipys_and_a_factor_moves_only_its_own_pairs(ramp):  # noqa: F811
    """On a recorded window set: each pair's coherence and T are scipy.signal.coherence and the ratio of
    scipy.signal.welch spectra; a factor g on one point's samples shifts its three pairs by exactly
    ±20·log10 g (sign by the pair's order), leaves the other pairs and every coherence unchanged."""
    x, rpm = ramp
    w, _ = _window(x, rpm, 3.0)
    names, pairs, T, coherence, f = transfer_spectra(w, FS)
    for k, (i, j) in enumerate(pairs):
        _, c = signal.coherence(w[names[i]], w[names[j]], FS, nperseg=TRANSFER_NPERSEG, axis=1)
        _, pi = signal.welch(w[names[i]], FS, nperseg=TRANSFER_NPERSEG, axis=1)
        _, pj = signal.welch(w[names[j]], FS, nperseg=TRANSFER_NPERSEG, axis=1)
        assert coherence[k] == pytest.approx(c, abs=1e-9)
        assert T[k] == pytest.approx(10 * np.log10(pi / pj), abs=1e-9)
    for point, g in (('bearing_left', 0.5), ('wheel_right', 2.0)):
        _, _, Tg, cg, _ = transfer_spectra(dict(w, **{point: g * w[point]}), FS)
        for k, (i, j) in enumerate(pairs):
            expect = 20 * math.log10(g) * ((names[i] == point) - (names[j] == point))
            assert Tg[k] - T[k] == pytest.approx(np.full_like(T[k], expect), abs=1e-9)
        assert cg == pytest.approx(coherence, abs=1e-9)


def test_verdicts_need_one_point_one_factor_and_the_other_pairs_still():
    """gain_verdicts on constructed pair shifts {(p, q): (shift dB, cells, agreeing cells)}: a 6 dB shift
    of every pair with a is a gain on a alone; the same with half the cells disagreeing (a source
    added near a) is none; so is a shift of every left–right pair (the structure's change)."""
    def shifts(d, agree=1.0):
        return {k: (v, 40, int(round(40 * (agree if 'a' in k else 1.0)))) for k, v in d.items()}
    gain_on_a = {('a', 'b'): 6.0, ('a', 'c'): 6.0, ('a', 'd'): 6.0, ('b', 'c'): 0.1, ('b', 'd'): -0.2, ('c', 'd'): 0.0}
    assert list(gain_verdicts(shifts(gain_on_a), ST)) == ['a']
    assert point_shifts(shifts(gain_on_a))['a'] == (6.0, 0.1, 1.0, 3, 0.0)   # own, others, agreeing, pairs, deviation
    assert point_shifts(shifts(gain_on_a))['b'][0] == pytest.approx(-0.2)   # median of −6, +0.1, −0.2
    assert gain_verdicts(shifts(gain_on_a, agree=ST.cross_gain_min_agreement - 0.05), ST) == {}
    sides = {('a', 'b'): 6.0, ('a', 'c'): 0.0, ('a', 'd'): 6.0, ('b', 'c'): -6.0, ('b', 'd'): 0.0, ('c', 'd'): 6.0}
    assert gain_verdicts(shifts(sides), ST) == {}
    assert gain_verdicts(shifts({k: 2.0 * (v > 0) for k, v in gain_on_a.items()}), ST) == {}   # below ±3 dB


def test_a_point_whose_pairs_moved_by_different_amounts_is_no_gain():
    """The pair shifts (dB, judged cells, agreeing cells) of one window set recorded on
    outer_race_spall_growth (seed 11) at 131 s, 2400 rpm, no reference at that speed, every sensor
    fine, the spall growing on bearing_left: bearing_right's pairs moved by −3.65 (to bearing_left),
    −3.2 (to wheel_left) and −0.33 dB (to wheel_right), median −3.2 dB beyond ±3 dB, the pairs without
    it by 0.5–1.6 dB (median 1.42, within half of 3.2), 57 % of its cells within ±3 dB of their pair:
    the rule of 0721ff6 called it a gain ×0.69. A sensitivity moves every pair of its point alike
    (pair_shifts' closed form above); these moved by amounts 3 dB apart (the left side's levels rose
    under the spall): no finding. The same point with every pair at −3.2 dB is one."""
    recorded = {('bearing_left', 'bearing_right'): (3.65, 24, 10), ('bearing_left', 'wheel_left'): (1.42, 58, 19),
                ('bearing_left', 'wheel_right'): (1.61, 26, 12), ('bearing_right', 'wheel_left'): (-3.2, 23, 13),
                ('bearing_right', 'wheel_right'): (-0.33, 50, 37), ('wheel_left', 'wheel_right'): (0.46, 26, 24)}
    own, others, agreeing, n = point_shifts(recorded)['bearing_right'][:4]
    assert own == pytest.approx(-3.2) and abs(own) > ST.cross_gain_db and others == pytest.approx(1.42)
    assert others <= 0.5 * abs(own) and agreeing >= ST.cross_gain_min_agreement and n == 3   # the former conditions
    mine = [-3.65, -3.2, -0.33]                                   # its pairs, oriented towards it
    assert max(abs(d - own) for d in mine) == pytest.approx(2.87)  # one pair 0.9 of the shift away
    assert gain_verdicts(recorded, ST) == {}
    one_factor = {**recorded, ('bearing_left', 'bearing_right'): (3.2, 24, 10),
                  ('bearing_right', 'wheel_right'): (-3.2, 50, 37), ('bearing_left', 'wheel_left'): (0.0, 58, 19),
                  ('bearing_left', 'wheel_right'): (0.0, 26, 12), ('wheel_left', 'wheel_right'): (0.0, 26, 24)}
    assert list(gain_verdicts(one_factor, ST)) == ['bearing_right']


def _checks_through_learning(x, rpm):
    checks = {p: SensorCheck(ST) for p in x}
    transfer = TransferGainCheck(ST, FS)
    for end in REFERENCE_ENDS:
        w, speed = _window(x, rpm, end)
        for p, chk in checks.items():
            chk.on_window(end, w[p], FS, speed)
        assert transfer.check(checks, w, speed) == {}
    assert not transfer.learning and not any(c.learning for c in checks.values())
    return checks, transfer


def test_a_gain_beyond_the_learnt_speeds_is_found_on_that_point_only(ramp):  # noqa: F811
    """Where the ramp has left the learnt bins (5.5 and 6.0 s: bin 159, no reference: the per-bin rule
    judges nothing), a gain 0.5 or 2.0 applied to one point's recorded window is a gain finding on
    that point alone, its shift within 1 dB of 20·log10 g; the healthy windows give none; where a bin
    reference exists (3.0 s) the rule leaves the window to the per-bin rule (whose candidates it only
    confirms, on that point)."""
    x, rpm = ramp
    checks, transfer = _checks_through_learning(x, rpm)
    learnt = set(checks['bearing_left']._reference)
    for end in (3.0,) + UNREFERENCED_ENDS:
        w, speed = _window(x, rpm, end)
        b = speed_bin(speed, ST.speed_step)
        assert bool(learnt & {b - 1, b, b + 1}) == (end == 3.0)
        for point, g in ((None, 1.0), ('bearing_left', 0.5), ('bearing_left', 2.0), ('wheel_right', 0.5)):
            windows = dict(w, **({point: g * w[point]} if point else {}))
            for p, chk in checks.items():
                chk.on_window(end, windows[p], FS, speed)
            found = transfer.check(checks, windows, speed)
            if point is None:
                assert found == {}, (end, point, found)
                continue
            if end == 3.0:     # the per-bin rule's window: only its octave-band candidates, confirmed here
                assert set(found) <= {point} and all('octave bands' in d for d in found.values()), found
                continue
            assert list(found) == [point], (end, point, g, found)
            db = float(found[point].split(' dB')[0].split()[-1])
            assert db == pytest.approx(20 * math.log10(g), abs=1.0), found[point]
            checks[point].set_cross_gain(found[point])
            assert checks[point].status().faults == ('gain',)
            checks[point].set_cross_gain(None)


def test_a_source_added_at_one_point_in_one_band_is_no_gain(ramp):  # noqa: F811
    """A new path into bearing_left in one band (the other points' wheel_left signal band-passed to
    400–800 Hz and added with 10× its level: what a local source does where it dominates) moves that
    point's pairs only at those frequencies: not one factor, no finding; the same point with a pure
    gain 0.5 is found."""
    x, rpm = ramp
    checks, transfer = _checks_through_learning(x, rpm)
    sos = signal.butter(4, [400.0, 800.0], 'bandpass', fs=FS, output='sos')
    w, speed = _window(x, rpm, 6.0)
    ref = transfer._reference
    added = dict(w, bearing_left=w['bearing_left'] + 10.0 * signal.sosfiltfilt(sos, w['wheel_left'], axis=1))
    shifts = pair_shifts(transfer_spectra(added, FS), ref, ST.cross_gain_min_coherence, ST.cross_gain_min_cells)
    own, _, agreeing, _, _ = point_shifts(shifts)['bearing_left']
    for p, chk in checks.items():
        chk.on_window(6.0, added[p], FS, speed)
    found = transfer.check(checks, added, speed)
    assert 'bearing_left' not in found, (own, agreeing, found)
    assert abs(own) <= ST.cross_gain_db or agreeing < ST.cross_gain_min_agreement, (own, agreeing)
    assert CROSS_GAIN_CELL_TOLERANCE_DB == 3.0
    gained = dict(w, bearing_left=0.5 * w['bearing_left'])
    for p, chk in checks.items():
        chk.on_window(6.0, gained[p], FS, speed)
    assert list(transfer.check(checks, gained, speed)) == ['bearing_left']


def test_reference_is_the_median_of_the_learnt_sets(ramp):  # noqa: F811
    x, rpm = ramp
    sets = [transfer_spectra(_window(x, rpm, e)[0], FS) for e in REFERENCE_ENDS]
    ref = transfer_reference(sets)
    assert sorted(ref) == [(p, q) for i, p in enumerate(sets[0][0]) for q in sets[0][0][i + 1:]]
    t, c = ref[('bearing_left', 'wheel_left')]
    assert t == pytest.approx(np.median([s[2][1] for s in sets], axis=0))
    assert c == pytest.approx(np.median([s[3][1] for s in sets], axis=0))


def test_simulate_then_analyze_finds_a_gain_on_a_ramp_beyond_the_learnt_speeds(tmp_path):
    """The whole path (simulate → analyze, the node's MonitorSession), from 2000 rpm at 60 rpm/s under
    4500 N·m with the reference over the first 4 windows: a gain 0.5 on bearing_left from 5 s, where
    every window lies beyond the learnt bins. The monitor of e2ad42c judged no gain there (README);
    now it is found on bearing_left within 2 s of the onset, and on no other point."""
    pts = analyze_ramp_with_sensor_fault(tmp_path, 'sensor.bearing_left.gain: 0.5')
    for p in ('bearing_right', 'wheel_left', 'wheel_right'):
        assert 'gain' not in pts[p]['sensor']['faults'], (p, pts[p]['sensor'])
    gain = pts['bearing_left']['sensor']['faults']
    assert 'gain' in gain and 5.0 < gain['gain']['first_s'] <= 7.0, gain
    assert 'transmissibility' in gain['gain']['detail'] and '×0.5' in gain['gain']['detail'], gain
