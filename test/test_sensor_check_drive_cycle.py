"""The sensor check's gain rule along a speed ramp, and the cross-point quantity that was measured as
its replacement on drive cycles (bench_sensors ``cross``, docs/sensor_check.md "The sensor check away from one
operating point") and kept out of the monitor.

On the finite-element model from 2000 rpm at 60 rpm/s under 4500 N·m (acceleration_run's rate and
torque; the ramp fixture of test_sensor_check_polarity): a healthy ramp raises no sensor finding; a
gain is found only where the window's 5 % speed bin (or a neighbour) has a learnt reference and the
rule can judge the spectrum; and the ratio of one point's octave-band levels to the other points'
(which cancels whatever scales all points alike) moves beyond the ±3 dB gain limit within one 5 %
bin of speed, so a reference of those ratios learnt at one speed cannot judge a ±3 dB gain at
another. The noise rule there is judged across points instead (``cross_point_noise``): loose-mount
noise on one point lifts its high-frequency floor far above the other points', which the machine's
own floor does not do.

References: the octave-band powers from scipy.signal.periodogram summed over each octave (not the
check's own code), the dB arithmetic of a factor applied to one point's samples (a closed form), the
speed from the simulator's shaft."""
import math

import numpy as np
import pytest
from scipy import signal

from bench.bench_sensors import cross_point_judged, cross_point_ratios, cross_point_shift
from loco_vib.monitor.sensor_check import (SensorCheck, SensorCheckSettings, _levels, common_band_factor,
                                           cross_point_noise, gain_bands, median_levels, speed_bin)
from test_sensor_check_polarity import ramp  # noqa: F401  (the FE ramp fixture, one definition)
from cli_process import run_cli

FS = 20000.0
N = int(FS)
REFERENCE_ENDS = (1.0, 1.5, 2.0, 2.5)
LATER_ENDS = tuple(3.0 + 0.5 * k for k in range(7))          # 3.0 … 6.0 s: 2150 … 2330 rpm
GAIN_LIMIT_DB = 20 * math.log10(1.41)
ST = SensorCheckSettings()


def _window(x, rpm, end):
    k = int(round(end * FS))
    return {p: v[:, k - N:k] for p, v in x.items()}, float(np.mean(rpm[k - N:k]))


def _band_db(w):
    """Octave-band power (dB) of one point's window (3, n): scipy's periodogram summed over each
    ``gain_bands`` octave."""
    edges = gain_bands(FS, ST)
    f, p = signal.periodogram(np.asarray(w, dtype=float), FS, detrend='constant', axis=1)
    power = np.array([[p[a, (f >= lo) & (f < hi)].sum() * (f[1] - f[0]) for lo, hi in zip(edges[:-1], edges[1:])]
                      for a in range(3)])
    return 10 * np.log10(power), power


def _cross_db(windows):
    """Each point's band levels minus the mean of the other points' (dB), (P, 3, n_bands), points sorted."""
    db = np.array([_band_db(windows[p])[0] for p in sorted(windows)])
    return db - (db.sum(axis=0) - db) / (len(windows) - 1)


def _reference(x, rpm):
    wins = [_window(x, rpm, e)[0] for e in REFERENCE_ENDS]
    ref = np.median([_cross_db(w) for w in wins], axis=0)
    power = np.median([[_band_db(w[p])[1] for p in sorted(w)] for w in wins], axis=0)
    return ref, cross_point_judged(power / power.sum(axis=2, keepdims=True), ST.gain_band_min_share)


def test_the_cross_point_quantity_is_the_band_levels_against_the_other_points(ramp):  # noqa: F811
    """The bench's cross-point ratio against scipy's band powers, and a factor g on one point's samples
    moves that point's shift by exactly 20·log10 g and each of the three others' by −1/3 of it."""
    x, rpm = ramp
    w, _ = _window(x, rpm, 3.0)
    names, d, _ = cross_point_ratios({p: _levels(v, FS, ST) for p, v in w.items()})
    assert names == sorted(w)
    assert d == pytest.approx(_cross_db(w), abs=1e-4)
    ref, judged = _reference(x, rpm)
    assert np.count_nonzero(judged) >= 4
    healthy_shift, healthy_spread = cross_point_shift(_cross_db(w), ref, judged)
    for gain in (0.5, 2.0):
        gained = dict(w, bearing_left=gain * w['bearing_left'])
        shift, spread = cross_point_shift(_cross_db(gained), ref, judged)
        g_db = 20 * math.log10(gain)
        assert shift - healthy_shift == pytest.approx([g_db, -g_db / 3, -g_db / 3, -g_db / 3], abs=1e-6)
        assert spread == pytest.approx(healthy_spread, abs=1e-6)


def test_healthy_cross_point_ratios_move_beyond_the_gain_limit_within_one_speed_bin(ramp):  # noqa: F811
    """Why the cross-point reference is not in the monitor: on the healthy ramp, against the ratios
    learnt over the first 2 s (about 2060–2120 rpm), a point's cross-point shift passes ±3 dB less
    than one 5 % bin further on (4.0 dB on wheel_left at 0.6 bins, README), with the others at most
    half of it (what a gain on that point alone would look like), while the bands' spread around
    that shift is several dB (so a real gain there would not look like one factor either)."""
    x, rpm = ramp
    ref, judged = _reference(x, rpm)
    ref_rpm = float(np.mean(rpm[int((REFERENCE_ENDS[-1] - 1.0) * FS):int(REFERENCE_ENDS[-1] * FS)]))
    like_a_gain = []
    for end in LATER_ENDS:
        w, speed = _window(x, rpm, end)
        bins = math.log(speed / ref_rpm) / math.log1p(ST.speed_step)
        shift, spread = cross_point_shift(_cross_db(w), ref, judged)
        i = int(np.argmax(np.abs(shift)))
        if bins <= 1.0 and abs(shift[i]) > GAIN_LIMIT_DB and np.delete(np.abs(shift), i).max() <= 0.5 * abs(shift[i]):
            like_a_gain.append((end, sorted(w)[i], float(shift[i]), float(spread[i])))
    assert like_a_gain, 'no healthy window within one bin whose cross-point shift looks like a gain'
    assert all(s > ST.gain_spread_db for _, _, _, s in like_a_gain), like_a_gain


def test_a_healthy_ramp_raises_nothing_and_a_gain_is_judged_only_within_the_learnt_bins(ramp):  # noqa: F811
    """The monitor's rule along the ramp (README: a bin first reached after the learning period is
    never judged): no finding on the healthy windows; a gain 0.5 or 2.0 on wheel_left found in the
    windows whose 5 % bin or a neighbour has a reference (up to 4.5 s, 2240 rpm), not in bin 159
    (from 5.5 s) which has none; bearing_left's gain is not judged at all here: fewer than 4 of its
    octaves hold 0.1 % of an axis's power at 2000 rpm and 4500 N·m (the scipy bands say so)."""
    x, rpm = ramp
    for point in sorted(x):
        chk = SensorCheck(SensorCheckSettings(reference_windows=len(REFERENCE_ENDS)))
        for end in REFERENCE_ENDS:
            w, speed = _window(x, rpm, end)
            chk.on_window(end, w[point], FS, speed)
        assert not chk.learning
        learnt = set(chk._reference)
        for end in LATER_ENDS:
            w, speed = _window(x, rpm, end)
            chk.on_window(end, w[point], FS, speed)
            assert chk.status().faults == (), (point, end, chk.status().message)
            b = speed_bin(speed, ST.speed_step)
            has_reference = bool(learnt & {b - 1, b, b + 1})
            for gain in (0.5, 2.0):
                chk.on_window(end, gain * w[point], FS, speed)
                found = 'gain' in chk.status().faults
                if point == 'wheel_left' and end <= 4.5:
                    assert has_reference and found, (point, end, gain, b, learnt, chk.status().message)
                if not has_reference:
                    assert not found, (point, end, gain, b, learnt)
    ref_power = median_levels([_levels(_window(x, rpm, e)[0]['bearing_left'], FS, ST) for e in REFERENCE_ENDS])[2]
    scipy_power = np.median([_band_db(_window(x, rpm, e)[0]['bearing_left'])[1] for e in REFERENCE_ENDS], axis=0)
    for axis in range(3):
        assert np.count_nonzero(scipy_power[axis] >= ST.gain_band_min_share * scipy_power[axis].sum()) < ST.gain_min_bands
        assert common_band_factor(ref_power[axis], ref_power[axis], ST.gain_band_min_share, ST.gain_min_bands) is None


def _floor_db(w):
    """The noise rule's floor of one point's window (3, n), from scipy's periodogram: the root of the
    median bin power in 0.35–0.44·fs (dB re 1, per axis; the scaling cancels in a difference)."""
    f, p = signal.periodogram(np.asarray(w, dtype=float), FS, detrend='constant', axis=1)
    sel = (f >= ST.hf_band_fraction[0] * FS) & (f <= ST.hf_band_fraction[1] * FS)
    return 10 * np.log10(np.median(p[:, sel], axis=1))


def test_noise_on_one_point_is_found_across_points_where_no_reference_exists(ramp):  # noqa: F811
    """From 5.5 s the ramp is in bin 159, which has no reference (above): the per-bin rule judges
    nothing there. Gaussian noise of 1 m/s² RMS added to bearing_left's recorded window is found there
    against the other points (its floor, by scipy, lies more than cross_noise_db above their median),
    on bearing_left only; the healthy windows and a windows with a reference raise nothing."""
    x, rpm = ramp
    rng = np.random.default_rng(5)
    checks = {p: SensorCheck(SensorCheckSettings(reference_windows=len(REFERENCE_ENDS))) for p in x}
    for end in REFERENCE_ENDS:
        w, speed = _window(x, rpm, end)
        for p, chk in checks.items():
            chk.on_window(end, w[p], FS, speed)
    for end in (3.0, 5.5, 6.0):
        w, speed = _window(x, rpm, end)
        noisy = dict(w, bearing_left=w['bearing_left'] + rng.standard_normal(w['bearing_left'].shape))
        for windows, noise_on in ((w, False), (noisy, True)):
            for p, chk in checks.items():
                chk.on_window(end, windows[p], FS, speed)
            found = cross_point_noise(checks, windows, FS, ST)
            floor = {p: _floor_db(v) for p, v in windows.items()}
            above = floor['bearing_left'] - np.median([floor[p] for p in floor if p != 'bearing_left'], axis=0)
            if end < 5.5:            # a reference exists (bin 157): the per-bin rule's window, not this one's
                assert found == {} and not checks['bearing_left'].unreferenced, (end, found)
                continue
            assert checks['bearing_left'].unreferenced
            if noise_on:
                assert above.max() > ST.cross_noise_db, above
                assert list(found) == ['bearing_left'] and 'Gaussian' in found['bearing_left'], found
                checks['bearing_left'].set_cross_noise(found['bearing_left'])
                assert checks['bearing_left'].status().faults == ('noise',)
            else:
                assert found == {}, (end, found)


def analyze_ramp_with_sensor_fault(tmp_path, setting):
    """``loco-vib simulate`` 8 s from 2000 rpm towards 2480 rpm (60 rpm/s) under 4500 N·m with the
    sensor ``setting`` ('sensor.<point>.<kind>: value') from 5 s, then ``loco-vib analyze --json
    --baseline-windows 4``: its points."""
    import json
    scenario = tmp_path / 'ramp_fault.yaml'
    scenario.write_text('name: ramp_fault\nduration_s: 8\nseed: 1\ninitial:\n  speed_rpm: 2000\n  torque_nm: 4500\n'
                        'events:\n  - {at_s: 0, ramp: {speed_rpm: 2480}, over_s: 8, label: accelerate}\n'
                        f'  - {{at_s: 5, set: {{{setting}}}, label: sensor fault}}\n')
    out = tmp_path / 'bag'
    res = run_cli('simulate', '--scenario', scenario, '--quiet', '--out', out, '--start-time-ns', '1700000000000000000')
    assert res.returncode == 0, res.stderr
    res = run_cli('analyze', out, '--json', '--baseline-windows', '4')
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)['points']


def test_simulate_then_analyze_finds_noise_on_a_ramp_beyond_the_learnt_speeds(tmp_path):
    """The whole path (simulate → analyze, the node's MonitorSession): from 2000 rpm at 60 rpm/s under
    4500 N·m, reference over the first 4 windows (bins 156–157), loose-mount noise of 1 m/s² on
    bearing_left from 5 s, where every window lies in bin 159 or above (no reference: before this
    rule nothing was judged there). The noise is found on bearing_left within the two windows after
    the onset; no other point has a noise finding."""
    pts = analyze_ramp_with_sensor_fault(tmp_path, 'sensor.bearing_left.extra_noise_m_s2: 1.0')
    for p in ('bearing_right', 'wheel_left', 'wheel_right'):
        assert 'noise' not in pts[p]['sensor']['faults'], (p, pts[p]['sensor'])
    noise = pts['bearing_left']['sensor']['faults']
    assert 'noise' in noise and 5.0 < noise['noise']['first_s'] <= 7.0, noise
    assert 'other points' in noise['noise']['detail'], noise
