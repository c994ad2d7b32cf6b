"""The reference monitor's wheel-polygon band on independent synthetic signals (loco_vib.monitor.synthetic plus a
line at a fixed axle order, not the simulator): the line found at its order through a speed ramp, the max-of-M
test's false-alarm rate on noise, a flat's comb not taken for a polygon, and states only against a baseline."""
import math

import numpy as np
import pytest

from loco_vib.monitor import CatalogueInputs, PointMonitor
from loco_vib.monitor.bands import band_specs
from loco_vib.monitor.pipeline import WindowAnalyzer
from loco_vib.monitor.synthetic import Fault, synthesize
from test_monitor_pipeline import _reports

FS = 20000.0


def _with_polygon(sig, order, amplitude):
    """sig with amplitude·cos(order·θ) (m/s²) on every axis, θ the axle angle (interpolated from the speed
    samples: exact for a constant speed, within 1e-3 rad of phase on the ramps here)."""
    theta = np.interp(sig.t, sig.speeds['t'], sig.speeds['axle_angle'])
    sig.accel = sig.accel + amplitude * np.cos(order * theta)[:, None]
    return sig


def test_the_catalogue_searches_integer_orders_of_the_polygon_range():
    assert band_specs(CatalogueInputs())['wheel_polygon'].order == 10.0
    for bad in ((10, 10), (1, 20), (10.0, 40)):
        with pytest.raises(ValueError, match='polygon_orders'):
            CatalogueInputs(polygon_orders=bad)


def test_a_line_on_a_pinion_harmonic_is_the_gears_not_a_polygon():
    """With z2/z1 = 63/14 = 4.5 the pinion's 4th harmonic sits on axle order 18: a cracked tooth raises it
    (once per pinion revolution) before its sidebands are detected, so order 18 is not searched; the
    orders beside it are."""
    for order, found in ((18, False), (19, True)):
        sig = _with_polygon(synthesize(4.0, FS, lambda t: 2800.0, seed=5), order, 0.2)
        reports = _reports(PointMonitor(CatalogueInputs(), FS), sig)
        assert reports and all(r.bands['wheel_polygon'].detected == found for r in reports), order


@pytest.mark.parametrize('order', [12, 22, 37])
def test_a_polygon_line_is_found_at_its_order_through_a_speed_ramp(order):
    sig = _with_polygon(synthesize(6.0, FS, lambda t: 2400.0 + 150.0 * t, seed=3), order, 0.2)
    reports = _reports(PointMonitor(CatalogueInputs(), FS), sig)
    assert len(reports) >= 8
    for r in reports:
        b = r.bands['wheel_polygon']
        assert b.detected and b.freq_hz == pytest.approx(order * r.axle_hz, rel=1e-6)
        assert b.level == pytest.approx(0.2, rel=0.1)                # the line's amplitude, m/s² (noise ±0.01)


def test_false_alarm_rate_of_the_polygon_test_on_noise_is_the_closed_form():
    """White noise and the gear's own lines (mesh at 63 orders, shafts at 1 and 4.5: outside 10-40). An order
    flags when its bin's z exceeds the max-of-31 threshold T, both neighbouring bins are below z/4 and both
    adjacent orders below z/10 (independent Exp(1) bins under noise):
    p = ∫_T^∞ e^{−z}(1 − e^{−z/4})²(1 − e^{−z/10})² dz, and a window flags with 1 − (1 − p)^31.
    At P_fa = 0.3 (T = 4.47) that is 0.0354: 14.2 of 400 windows (binomial sd 3.7); 4-26 accepted."""
    from scipy.integrate import quad
    from loco_vib.monitor import detection
    wa = WindowAnalyzer(CatalogueInputs())
    wa.settings.false_alarm_probability = 0.3
    T = detection.max_sum_threshold([31], 0.3)
    p = quad(lambda z: math.exp(-z) * (1 - math.exp(-z / 4)) ** 2 * (1 - math.exp(-z / 10)) ** 2, T, math.inf)[0]
    assert 400 * (1 - (1 - p) ** 31) == pytest.approx(14.2, abs=0.1)
    hits = 0
    for seed in range(400):
        sig = synthesize(1.05, FS, 3200.0, seed=seed)          # the speed samples reach past the window's end
        theta = np.interp(sig.t, sig.speeds['t'], sig.speeds['axle_angle'])[:int(FS)]
        band = wa.analyze(sig.accel[:int(FS), 2], FS, theta, want_spectra=False)['bands']['wheel_polygon']
        assert band.evaluated
        hits += band.detected
    assert 4 <= hits <= 26, hits


def test_a_flats_comb_is_not_a_polygon_but_does_not_hide_one():
    flat = synthesize(4.0, FS, 3200, faults=[Fault('wheel_flat', 0.3)], snr_db=-12.0, seed=12)
    reports = _reports(PointMonitor(CatalogueInputs(), FS), flat)
    assert all(r.bands['wheel_flat'].detected for r in reports)
    assert not any(r.bands['wheel_polygon'].detected for r in reports)
    flat = synthesize(4.0, FS, 3200, faults=[Fault('wheel_flat', 0.3)], snr_db=-12.0, seed=12)
    comb = max(r.bands['wheel_polygon'].level for r in reports)      # the comb's strongest order's level
    both = _reports(PointMonitor(CatalogueInputs(), FS), _with_polygon(flat, 22, 10 * comb))
    assert all(r.bands['wheel_polygon'].detected for r in both)
    assert all(r.bands['wheel_polygon'].freq_hz == pytest.approx(22 * r.axle_hz) for r in both)


def test_polygon_states_come_only_from_a_baseline():
    """A healthy machine holds lines on integer axle orders (the simulator: z up to ~100 over the floor at
    3200 rpm), so the band is judged against a healthy baseline (or thresholds) only: a healthy line at
    order 19 warns nothing without a baseline and after one; a polygon at 22 ten times stronger alarms. A
    baseline learnt where no order qualifies (noise alone) has the strongest order's level, not 0 (which
    would leave the band unjudged)."""
    def signal(t0, seed, polygon, healthy_line=0.06):
        sig = _with_polygon(synthesize(6.0, FS, 3200.0, seed=seed, t0=t0), 19, healthy_line)
        return _with_polygon(sig, 22, 0.6) if polygon else sig
    plain = _reports(PointMonitor(CatalogueInputs(), FS), signal(0.0, 1, False), signal(6.0, 2, True))
    assert all(r.bands['wheel_polygon'].detected for r in plain)
    assert all(r.bands['wheel_polygon'].state == 'ok' for r in plain)
    for line in (0.06, 0.0):
        mon = PointMonitor(CatalogueInputs(), FS, baseline_windows=8)
        reports = _reports(mon, signal(0.0, 1, False, line), signal(6.0, 2, False, line),
                           signal(12.0, 3, True, line))
        assert mon.baseline.lookup(3200.0, 'wheel_polygon')['level'] > 0
        healthy = [r for r in reports if r.t_s <= 12.0]
        faulty = [r for r in reports if r.t_s > 14.0]
        assert all(r.bands['wheel_polygon'].state == 'ok' for r in healthy), line
        assert faulty and all(r.bands['wheel_polygon'].state == 'alarm' for r in faulty), line
        assert all(r.bands['wheel_polygon'].freq_hz == pytest.approx(22 * r.axle_hz) for r in faulty)


def test_without_non_synchronous_bins_the_polygon_band_is_not_evaluated():
    """At 1900 motor rpm a 1 s window holds 7.04 axle revolutions and is cut to 6 (a multiple of the 2-revolution
    common period): bins of 1/6 order, synchronous every 3 bins, ±1 bin dilated: no bin is left for the floor,
    which would be the median of the lines themselves (outer_race_spall_growth, coasting at 1575-1994 rpm: a
    spall's harmonic beside order 29 stood 10^6 over it and warned on three points). Like the flat and the
    sidebands the band is not evaluated there; with 2 s windows (14 revolutions) the line is found."""
    sig = _with_polygon(synthesize(4.0, FS, 1900.0, seed=7), 29, 0.2)
    reports = _reports(PointMonitor(CatalogueInputs(), FS), sig)
    assert reports and all(r.evaluated and not r.bands['wheel_polygon'].evaluated for r in reports)
    assert not any(r.bands['wheel_polygon'].detected for r in reports)
    sig = _with_polygon(synthesize(6.0, FS, 1900.0, seed=7), 29, 0.2)
    reports = _reports(PointMonitor(CatalogueInputs(), FS, window_s=2.0), sig)
    assert reports and all(r.bands['wheel_polygon'].detected for r in reports)
    assert all(r.bands['wheel_polygon'].freq_hz == pytest.approx(29 * r.axle_hz, rel=1e-6) for r in reports)


def _polygon_run(extra, polygon=0.6, seed=40):
    """A PointMonitor learnt on 6 s of the healthy synthetic machine at 3200 rpm (12 windows), then 6 s with a
    22nd-order polygon line of ``polygon`` m/s² plus ``extra(sig)`` (the faulty windows' reports); the demodulation
    band is the resonance band, as on simulator data."""
    mon = PointMonitor(CatalogueInputs(), FS, baseline_windows=12, demod_band='resonance')
    healthy = synthesize(6.0, FS, 3200.0, seed=seed)
    faulty = extra(_with_polygon(synthesize(6.0, FS, 3200.0, seed=seed + 1, t0=6.0), 22, polygon))
    reports = _reports(mon, healthy, faulty)
    return [r for r in reports if r.t_s > 8.0]


def test_a_sideband_that_is_a_polygon_harmonic_is_explained_by_the_flagged_polygon():
    """63 + 3 = 66 = 3 × 22: the third harmonic of a 22nd-order polygon sits on a gear-family sideband of the
    mesh (wheel_polygon_growth: a warn each on three points at 3200 rpm). Beside the flagged polygon the
    sideband detection it carries is the polygon's; a sideband that is no polygon line (63 + 2) stands."""
    faulty = _polygon_run(lambda s: _with_polygon(s, 66, 0.3))
    assert faulty and all(r.bands['wheel_polygon'].state == 'alarm' for r in faulty)
    assert all(not r.bands['gear_sidebands'].detected and r.bands['gear_sidebands'].explained_by == 'wheel_polygon'
               for r in faulty)
    assert all(r.bands['gear_sidebands'].state == 'ok' for r in faulty)
    real = _polygon_run(lambda s: _with_polygon(_with_polygon(s, 66, 0.3), 65, 0.3))
    assert all(r.bands['gear_sidebands'].detected and r.bands['gear_sidebands'].state != 'ok' for r in real[4:])


def test_without_a_flagged_polygon_the_same_sideband_stands():
    """The line on 66 alone, the polygon's own line too weak to flag: the sideband is judged as before."""
    faulty = _polygon_run(lambda s: _with_polygon(s, 66, 0.3), polygon=0.0)
    assert all(r.bands['gear_sidebands'].detected and not r.bands['gear_sidebands'].explained_by for r in faulty)


def _bouncing(sig, amplitude=0.3):
    """The subharmonic comb of a bouncing contact under a 22nd-order polygon: lines at k × 5.5 axle orders up to
    110 (22/4: the contact opens every 4th wave), each ``amplitude`` m/s²."""
    for k in range(1, 21):
        if k % 4:
            sig = _with_polygon(sig, k * 5.5, amplitude)
    return sig


def test_a_bouncing_polygons_subharmonic_comb_is_its_own_not_a_flat():
    """A severe polygon's contact opens on every 2nd or 4th wave (wheel_polygon_growth at 2400 rpm: orders 11 and
    16.5 beside 22). Its comb of k × 11 integer orders carried the flat's comb test, which left out only the
    polygon's own harmonics (k × 22 and their mesh intermodulation): the flat band alarmed. The lines share the
    subharmonic 5.5 found in the window, so the flat is explained by the polygon; a real flat beside it is not."""
    faulty = _polygon_run(_bouncing)
    assert faulty and all(r.bands['wheel_polygon'].detected for r in faulty)
    assert all(not r.bands['wheel_flat'].detected and r.bands['wheel_flat'].explained_by == 'wheel_polygon'
               for r in faulty)
    flat = _polygon_run(lambda s: _bouncing(_add(s, synthesize(6.0, FS, 3200, faults=[Fault('wheel_flat', 0.3)],
                                                               snr_db=-12.0, seed=12, t0=6.0))))
    assert all(r.bands['wheel_flat'].detected for r in flat)


def _add(sig, other):
    sig.accel = sig.accel + other.accel
    return sig


def test_a_bouncing_polygons_spread_harmonics_are_its_own_not_a_bearings():
    """Beside the rotor's bending modes a bouncing polygon's harmonics are not sharp (wheel_polygon_growth at
    2400 rpm: lines ±0.75 orders from 99 and 110 axle orders) and fall into the bearings' comb windows
    (± the 2 % slip tolerance round h × BPFO): the outer-race, inner-race and roller combs warned. Lines
    within the slip tolerance of the subharmonic comb (k × 11 + 0.3 orders here) are the flagged polygon's;
    a real outer-race spall beside it is still found."""
    def spread(sig):
        for k in range(8, 15):
            sig = _with_polygon(sig, 11 * k + 0.3, 0.1)
        return _bouncing(sig)
    faulty = _polygon_run(spread)
    assert faulty and all(r.bands['wheel_polygon'].state == 'alarm' for r in faulty)
    for name in ('bearing_outer_race', 'bearing_inner_race', 'bearing_roller'):
        assert all(not r.bands[name].detected for r in faulty), name
        assert all(r.bands[name].state == 'ok' for r in faulty), name
    assert any(r.bands['bearing_outer_race'].explained_by == 'wheel_polygon' for r in faulty)
    spall = _polygon_run(lambda s: spread(_add(s, synthesize(6.0, FS, 3200, faults=[Fault('outer_race', 0.3)],
                                                             snr_db=-10.0, seed=13, t0=6.0))))
    assert all(r.bands['bearing_outer_race'].detected for r in spall)


RINGING_ORDERS = (90.23, 97.43, 103.2, 110.33, 116.2, 123.33, 128.77)   # in the roller's comb windows (±2 %)


def _ringing(sig, amplitude=0.1):
    """Lines in the roller's comb windows h × 2·BSF ± 2 % (h = 14..20) at uneven offsets, off the synchronous
    grid and not all near a polygon line: the bending modes ringing under impacts, which carry no envelope
    line of the roller's own."""
    for order in RINGING_ORDERS:
        sig = _with_polygon(sig, order, amplitude)
    return sig


def test_comb_only_bearing_lines_beside_a_flagged_polygon_need_their_own_long_record_evidence():
    """A bouncing polygon's contact rings the rotor's bending modes as an outer-race spall's impacts do
    (wheel_polygon_growth, the ramp to 2400 rpm: roller combs on 95-110 axle orders warned on every point).
    Beside a flagged polygon a comb-only roller detection stands only on its own long-record evidence, as
    beside a flagged outer race; without the polygon the same lines are the roller's."""
    faulty = _polygon_run(_ringing)
    assert faulty and all(r.bands['wheel_polygon'].state == 'alarm' for r in faulty)
    assert all(not r.bands['bearing_roller'].detected for r in faulty)
    assert all(r.bands['bearing_roller'].state == 'ok' for r in faulty)
    assert any(r.bands['bearing_roller'].explained_by == 'wheel_polygon' for r in faulty)
    alone = _polygon_run(_ringing, polygon=0.0)
    assert all(r.bands['bearing_roller'].detected for r in alone)
