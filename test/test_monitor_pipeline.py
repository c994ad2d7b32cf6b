"""The monitoring pipeline on independent synthetic signals (loco_vib.monitor.synthetic, not the
simulator): every fault found at its band, healthy signals quiet, the false-alarm rate at the set
probability, order tracking through a speed ramp, states from thresholds and baselines, bad input."""
import math

import numpy as np
import pytest

from loco_vib.monitor import BAND_NAMES, CatalogueInputs, MonitorSettings, PointMonitor
from loco_vib.monitor.bands import ENVELOPE_BANDS
from loco_vib.monitor.synthetic import Fault, synthesize

FS = 20000.0


def run_stream(sig, block=1000, **kwargs):
    mon = PointMonitor(CatalogueInputs(), FS, point='p', **kwargs)
    reports = []
    for t0, blk, sp in sig.blocks(block):
        mon.push(t0, blk, sp)
        if mon.ready:
            reports.append(mon.update())
    return mon, reports


def _reports(mon, *signals):
    """mon's reports (no spectra) over the signals in turn, in 1000-sample blocks."""
    out = []
    for sig in signals:
        for t0, blk, sp in sig.blocks(1000):
            mon.push(t0, blk, sp)
            if mon.ready:
                out.append(mon.update(want_spectra=False))
    return out


FAULT_CASES = [
    # kind, severity, snr_db (full band, fault vs white noise), speed
    ('outer_race', 0.3, -10.0, 3200.0),
    ('inner_race', 0.3, -10.0, 3200.0),
    ('roller', 0.3, -10.0, 3200.0),
    ('outer_race', 0.3, -10.0, 1600.0),
    ('inner_race', 0.3, -8.0, 2200.0),
    ('gear_crack', 0.2, None, 3200.0),
    ('wheel_flat', 0.3, -12.0, 3200.0),
]


@pytest.mark.parametrize('kind, severity, snr_db, rpm', FAULT_CASES)
def test_each_fault_is_detected_at_its_band(kind, severity, snr_db, rpm):
    sig = synthesize(4.0, FS, rpm, faults=[Fault(kind, severity, mean_slip=0.01 if kind not in ('gear_crack',
                                                                                                'wheel_flat') else 0)],
                     snr_db=snr_db, seed=21)
    band = sig.truth['faults'][0]['band']
    mon, reports = run_stream(sig)
    last = reports[-1]
    b = last.bands[band]
    assert b.detected and b.state in ('warn', 'alarm'), (band, b)
    assert last.level in ('warn', 'alarm')
    # the frequency reported is the fault's (within the slip tolerance)
    assert b.freq_hz == pytest.approx(sig.truth['faults'][0]['freq_hz'], rel=0.025)
    # no other bearing / gear fault band in alarm (the resonance band may flag impulsiveness)
    others = {n for n, r in last.bands.items() if r.state != 'ok'} - {band, 'bearing_resonance'}
    assert not others, others
    if kind in ('outer_race', 'inner_race', 'roller'):
        assert last.demod_band_hz[0] < 1228 < last.demod_band_hz[1]     # kurtogram found the resonance


def test_cage_comb_is_attributed_to_the_cage():
    # one impact per cage revolution (5 Hz): a 1 s window holds 5 impacts, too few to tell from
    # random shocks; a 4 s window holds 20. The cage comb (BPFO = N·FTF is one of its harmonics)
    # falls into every other bearing window: those detections are explained by the cage.
    sig = synthesize(10.0, FS, 3200, faults=[Fault('cage', 0.3)], snr_db=-10, seed=5)
    _, reports = run_stream(sig, window_s=4.0, update_period_s=1.0)
    last = reports[-1]
    assert last.bands['bearing_cage'].state != 'ok'
    for n in ('bearing_outer_race', 'bearing_inner_race', 'bearing_roller'):
        assert not last.bands[n].detected


def test_healthy_signal_raises_no_alarm():
    sig = synthesize(12.0, FS, (np.array([0, 12.0]), np.array([2400, 3300])), seed=3)
    _, reports = run_stream(sig)
    assert len(reports) >= 20
    for r in reports:
        assert r.evaluated
        assert r.level == 'ok', r.message
        # the gear mesh is present (detected) but a healthy gearbox is not in alarm
        assert r.bands['gear_mesh'].detected and r.bands['gear_mesh'].state == 'ok'
        assert r.bands['gear_mesh'].level == pytest.approx(2.0, rel=0.02)
        assert r.bands['gear_mesh_2x'].level == pytest.approx(0.8, rel=0.03)


def test_false_alarm_rate_matches_the_set_probability():
    """P_fa = 0.05 per band and window over 600 independent (non-overlapping) healthy windows:
    expected 30 ± 5.3 detections per band; the factor-of-2 band [15, 60] is > 2.8 σ wide."""
    pfa = 0.05
    counts = {}
    n_windows = 0
    for seed, rpm in enumerate((3000.0, (np.array([0, 100.0]), np.array([2500, 3400])), 2700.0)):
        sig = synthesize(201.0, FS, rpm, seed=100 + seed)
        mon = PointMonitor(CatalogueInputs(), FS, settings=MonitorSettings(false_alarm_probability=pfa,
                                                                           update_period_s=1.0))
        for t0, blk, sp in sig.blocks(4000):
            mon.push(t0, blk, sp)
            if mon.ready:
                r = mon.update(want_spectra=False)
                n_windows += 1
                for name, b in r.bands.items():
                    if b.evaluated:
                        c = counts.setdefault(name, [0, 0])
                        c[0] += b.detected
                        c[1] += 1
    assert n_windows >= 600
    for name in ENVELOPE_BANDS + ('bearing_resonance', 'gear_sidebands', 'wheel_flat'):
        det, n = counts[name]
        assert n == n_windows
        rate = det / n
        assert pfa / 2 <= rate <= 2 * pfa, (name, rate)


def test_order_tracking_keeps_the_mesh_sharp_during_a_ramp():
    # motor 1800 → 3400 rpm in 4 s: 21 % speed change within each 1 s window
    sig = synthesize(4.0, FS, (np.array([0, 4.0]), np.array([1800, 3400])),
                     faults=[Fault('outer_race', 0.3)], snr_db=-10, seed=8)
    _, reports = run_stream(sig)
    last = reports[-1]
    assert last.bands['gear_mesh'].level == pytest.approx(2.0, rel=0.02)
    assert last.bands['gear_mesh'].snr_db > 35
    assert last.bands['bearing_outer_race'].state == 'alarm'
    # the same window without order tracking: the mesh line is smeared over ~150 Hz
    x = sig.accel[-20000:, 2]
    w = np.hanning(x.size)
    amp = np.abs(np.fft.rfft(x * w)) * 2 / w.sum()
    assert amp[600:1000].max() < 0.5 * 2.0


def test_states_from_thresholds_and_baseline():
    healthy = synthesize(6.0, FS, 3000, seed=1)
    worn = synthesize(4.0, FS, 3000, mesh_amplitudes=(6.0, 0.8, 0.4), seed=2, t0=6.0)
    # absolute thresholds: warn at 1.5 m/s², alarm at 5 m/s²
    _, reps = run_stream(healthy, thresholds={'gear_mesh': (1.5, 5.0)})
    assert reps[-1].bands['gear_mesh'].state == 'warn'
    # learned baseline: the mesh level triples (+9.5 dB) after learning → warn (≥ 2×), not alarm (< 4×)
    mon = PointMonitor(CatalogueInputs(), FS, baseline_windows=8)
    states = [(r.learning, r.bands['gear_mesh'].state, r.bands['gear_mesh_2x'].state)
              for r in _reports(mon, healthy, worn)]
    assert states[0][0] and not states[-1][0]
    assert all(s[1] == 'ok' for s in states[:8])
    assert states[-1][1] == 'warn' and states[-1][2] == 'ok'
    assert mon.baseline.to_dict()['bins']


def test_speed_from_setting_and_without_speed():
    sig = synthesize(2.5, FS, 3200, faults=[Fault('outer_race', 0.3)], snr_db=-6, seed=4)
    mon = PointMonitor(CatalogueInputs(), FS, fixed_speed_rpm=3200.0)
    for t0, blk, _sp in sig.blocks(1000):
        mon.push(t0, blk)                     # no speed samples: the speed_rpm setting is used
    while mon.ready:                           # windows end on the 0.5 s data-time grid, oldest first
        r = mon.update()
    assert r.evaluated and r.speed_rpm == pytest.approx(3200.0, rel=1e-3)
    assert r.bands['bearing_outer_race'].detected
    mon2 = PointMonitor(CatalogueInputs(), FS)
    ends = []
    for t0, blk, _sp in sig.blocks(1000):
        mon2.push(t0, blk)
        while mon2.ready:
            r2 = mon2.update()
            ends.append(r2.t_s)
    assert ends == pytest.approx([1.0, 1.5, 2.0])    # every grid point with a full window, in order
    assert not r2.evaluated and 'speed' in r2.message and r2.level == 'ok'
    end = int(2.0 * FS)                              # the last window holds samples (1.0 s, 2.0 s]
    assert r2.rms == pytest.approx(float(np.std(sig.accel[end - 19999:end + 1, 2])), rel=1e-9)


def test_report_contents():
    sig = synthesize(1.5, FS, 3200, seed=4)
    _, reports = run_stream(sig)
    r = reports[-1]
    assert set(r.bands) == set(BAND_NAMES)
    assert r.spectrum_hz.size == r.spectrum.size <= 2048
    assert r.envelope_hz.size == r.envelope.size > 10
    assert r.speed_rpm == pytest.approx(3200, rel=1e-3)
    end = int(round(r.t_s * FS))                     # the window ends on the data-time grid
    x = sig.accel[end - 19999:end + 1, 2]
    assert r.kurtosis == pytest.approx(float(np.mean((x - x.mean()) ** 4) / np.var(x) ** 2), rel=1e-9)
    d = r.summary()
    assert set(d['bands']['gear_mesh']) >= {'freq_hz', 'level', 'snr_db', 'detected', 'state'}


def test_malformed_input_raises_value_error():
    mon = PointMonitor(CatalogueInputs(), FS)
    with pytest.raises(ValueError, match='shape'):
        mon.push(0.0, np.zeros((10, 2)))
    with pytest.raises(ValueError, match='NaN'):
        mon.push(0.0, np.full((10, 3), np.nan))
    with pytest.raises(ValueError, match='sample rate'):
        mon.push(0.0, np.zeros((10, 3)), sample_rate_hz=10000.0)
    with pytest.raises(ValueError, match='empty'):
        mon.push(0.0, np.zeros((0, 3)))
    with pytest.raises(ValueError, match='speeds'):
        mon.push(0.0, np.zeros((10, 3)), speeds=5.0)
    mon.push(0.0, np.zeros((100, 3)))
    with pytest.raises(ValueError, match='before the end'):
        mon.push(0.002, np.zeros((100, 3)))
    # a gap restarts the window, a jump back by more than a second is a source restart
    mon.push(0.5, np.zeros((100, 3)))
    assert mon.counters['gaps'] == 1
    mon.push(-5.0, np.zeros((100, 3)))
    assert mon.counters['restarts'] == 1
    with pytest.raises(ValueError, match='false_alarm_probability'):
        MonitorSettings(false_alarm_probability=0.7)
    with pytest.raises(ValueError, match='thresholds'):
        MonitorSettings(thresholds={'gear_mesh': (3.0, 1.0)})
    with pytest.raises(ValueError, match='unknown band'):
        MonitorSettings(thresholds={'nope': (1.0, 2.0)})
    _ = math


@pytest.mark.parametrize('cage_margin, roller_margin, roller_stands', [(1.3, 6.0, True), (8.0, 2.0, False)])
def test_a_comb_detection_is_explained_only_by_a_stronger_band(cage_margin, roller_margin, roller_stands):
    # A roller spall's impacts come in bursts at the cage rate, so its envelope also holds FTF lines
    # and the cage band may be detected beside its comb. At the high orders of the comb, the FTF
    # harmonics (0.42 orders apart, searched ±2 %) cover every line, so which band explains which
    # is decided by the margins over the thresholds: the weaker detection gives way.
    from types import SimpleNamespace
    from loco_vib.monitor.pipeline import WindowAnalyzer
    an = WindowAnalyzer(CatalogueInputs())
    n_rev, bsf2 = 10, 2 * an.inputs.bearing.bsf_order
    bands = an._empty(11.85)
    bands['bearing_cage'].detected = True
    roller = bands['bearing_roller']
    roller.detected, roller.severity = True, -1                  # a comb-only detection
    lines = [int(round(h * bsf2 * n_rev)) for h in (12, 13)]   # bins of 2×BSF harmonics 12 and 13
    assert an._covered('bearing_cage', [j / n_rev for j in lines], n_rev, 140.0)
    an._explain_combs(SimpleNamespace(n_rev=n_rev), 700, 700, bands, {'bearing_roller': (roller_margin, lines)},
                      {'bearing_cage': cage_margin})
    assert roller.detected is roller_stands
    assert roller.explained_by == ('' if roller_stands else 'bearing_cage')


def test_baseline_level_is_the_set_quantile_of_the_healthy_levels():
    from loco_vib.monitor import Baseline
    from loco_vib.monitor.report import BandResult
    bl = Baseline(0.05, quantile=0.9)
    for level in range(1, 11):                       # levels 1..10 m/s² in one speed bin
        bl.add(3000.0, {'gear_mesh': BandResult(freq_hz=0.0, level=float(level), evaluated=True)})
    bl.freeze()
    # 90 % quantile, linear between order statistics: 9 + 0.1 × (10 − 9) (Hyndman & Fan type 7)
    assert bl.lookup(3000.0, 'gear_mesh')['level'] == pytest.approx(9.1)
    assert Baseline.from_dict(bl.to_dict()).lookup(3000.0, 'gear_mesh')['level'] == pytest.approx(9.1)
    with pytest.raises(ValueError, match='quantile'):
        MonitorSettings(baseline_quantile=1.0)


def test_a_rough_stretch_of_the_healthy_run_is_not_flagged_later():
    # Learning over a healthy run whose mesh level is 2.5× higher in a third of its windows (rough
    # track, harder load): the same condition afterwards stays ok; judged against the median of the
    # healthy levels it was a warn. A real rise beyond the rough level (5×) still warns.
    calm = synthesize(8.0, FS, 3000, seed=1)
    rough = synthesize(4.0, FS, 3000, mesh_amplitudes=(5.0, 0.8, 0.4), seed=2, t0=8.0)
    again = synthesize(4.0, FS, 3000, mesh_amplitudes=(5.0, 0.8, 0.4), seed=3, t0=12.0)
    worn = synthesize(4.0, FS, 3000, mesh_amplitudes=(11.0, 0.8, 0.4), seed=4, t0=16.0)
    for quantile, expect_again in ((0.9, 'ok'), (0.5, 'warn')):
        mon = PointMonitor(CatalogueInputs(), FS, baseline_windows=22, baseline_quantile=quantile)
        states = {}
        for name, sig in (('learn', calm), ('learn_rough', rough), ('again', again), ('worn', worn)):
            for t0, blk, sp in sig.blocks(1000):
                mon.push(t0, blk, sp)
                if mon.ready:
                    r = mon.update(want_spectra=False)
                    states.setdefault(name, []).append((r.learning, r.bands['gear_mesh'].state))
        assert not states['again'][0][0]
        assert states['again'][-1][1] == expect_again, (quantile, states['again'])
        assert states['worn'][-1][1] in ('warn', 'alarm')


def _with_line(sig, order, amplitude):
    """sig with a sinusoid at a fixed axle order added to every axis (constant speed)."""
    axle_hz = float(np.mean(sig.speeds['axle'])) / (2 * math.pi)
    sig.accel = sig.accel + amplitude * np.cos(2 * math.pi * order * axle_hz * sig.t)[:, None]
    return sig


def _flat_detections(sig):
    _, reports = run_stream(sig)
    return sum(r.bands['wheel_flat'].detected for r in reports), len(reports)


def test_one_line_on_an_integer_order_is_not_a_wheel_flat():
    # Beside an outer-race spall with pocket play, the cage harmonic 181·FTF of the default config's
    # axle-box bearing (order 77.034) is a strong line; in a 1 s window it falls into the integer-order
    # bin 77. A flat raises every integer order alike, so one line must not carry the flat test alone.
    order = 77.034
    sig = _with_line(synthesize(6.0, FS, 3200, seed=12), order, 0.3)
    n_det, n = _flat_detections(sig)
    assert n >= 10 and n_det == 0, (n_det, n)
    # the same line does not hide a real flat
    flat = _with_line(synthesize(6.0, FS, 3200, faults=[Fault('wheel_flat', 0.3)], snr_db=-12.0, seed=12),
                      order, 0.3)
    n_det, n = _flat_detections(flat)
    assert n_det == n, (n_det, n)


def _mesh_3x_states(noisy_line_amplitude):
    """gear_mesh_3x states over 8 s of 40× the healthy broadband noise, after a baseline learnt on a
    healthy signal whose 3× mesh line is 0.03 m/s² (well above the healthy floor)."""
    healthy = synthesize(6.0, FS, 3200, mesh_amplitudes=(2.0, 0.8, 0.03), seed=1)
    noisy = synthesize(8.0, FS, 3200, mesh_amplitudes=(2.0, 0.8, noisy_line_amplitude), noise_rms=20.0, seed=2,
                       t0=6.0)
    mon = PointMonitor(CatalogueInputs(), FS, baseline_windows=8)
    return [(r.bands['gear_mesh_3x'].detected, r.bands['gear_mesh_3x'].state) for r in _reports(mon, healthy, noisy)
            if r.t_s > 7.0]                                       # windows wholly in the noisy signal


def test_a_mesh_line_buried_in_a_raised_floor_is_not_flagged():
    # The 3× mesh line keeps its healthy 0.03 m/s² while the broadband noise rises 40-fold (as beside an
    # outer-race spall, whose impacts lift the floor's amplitude at 3×GMF 100-fold, README demo): the line is no
    # longer detected, and the level measured in its bin is noise. It is not judged, so no warn.
    # Before, mesh bands were judged by that level whether detected or not, and this warned.
    states = _mesh_3x_states(0.03)
    assert not any(d for d, _ in states)
    assert all(s == 'ok' for _, s in states), states
    # the same floor with the line 50× stronger (detected): judged against the baseline, flagged
    states = _mesh_3x_states(1.5)
    assert all(d for d, _ in states)
    assert states[-1][1] == 'alarm'
