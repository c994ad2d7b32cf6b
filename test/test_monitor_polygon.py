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
