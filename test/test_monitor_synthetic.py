"""The independent test-signal generator: its ground truth is what it says it is."""
import math

import numpy as np
import pytest

from loco_vib.monitor.bands import CatalogueInputs
from loco_vib.monitor.synthetic import Fault, synthesize

FS = 20000.0


def test_outer_race_impacts_have_the_fault_period_and_slip():
    sig = synthesize(10.0, FS, 3200, faults=[Fault('outer_race', 0.2, slip=0.015, mean_slip=0.01)], seed=1)
    f = sig.truth['faults'][0]
    b = CatalogueInputs().bearing
    axle_hz = 3200 / 60 * 14 / 63
    d = np.diff(f['impact_times'])
    assert d.mean() == pytest.approx(1 / (b.bpfo_order * axle_hz) * 1.01, rel=2e-3)
    assert d.std() / d.mean() == pytest.approx(0.015, rel=0.1)
    assert f['freq_hz'] == pytest.approx(b.bpfo_order * axle_hz)


def test_snr_definition():
    sig = synthesize(8.0, FS, 3200, faults=[Fault('inner_race', 0.4)], snr_db=-15, mesh_amplitudes=(),
                     shaft_amplitudes=(0, 0), seed=2)
    assert sig.truth['snr_db'] == pytest.approx(-15.0)
    # vertical = fault + noise, axial = 0.3·fault + noise (same noise rms): solve for both powers
    var_v, var_a = np.var(sig.accel[:, 2]), np.var(sig.accel[:, 0])
    p_fault = (var_v - var_a) / (1 - 0.09)
    p_noise = var_v - p_fault
    assert 10 * math.log10(p_fault / p_noise) == pytest.approx(-15.0, abs=0.5)
    assert math.sqrt(p_fault) == pytest.approx(0.4, rel=0.1)


def test_inner_race_amplitudes_follow_the_load_zone():
    sig = synthesize(6.0, FS, 3000, faults=[Fault('inner_race', 0.3, slip=0.0)], seed=3)
    f = sig.truth['faults'][0]
    a = f['impact_amplitudes']
    # Stribeck zone ±90°: about half of the impacts are unloaded, the others cos^(10/9)
    assert 0.4 < np.mean(a == 0) < 0.6
    assert a.max() <= 1.0 + 1e-12
    # the amplitude pattern repeats once per axle revolution
    axle_hz = 3000 / 60 * 14 / 63
    ph = np.mod(f['impact_times'] * axle_hz, 1.0)
    loaded = ph[a > 0.5]
    assert np.abs(np.mean(np.exp(2j * np.pi * loaded))) > 0.8       # loaded impacts share one shaft phase


def test_speed_samples_are_consistent_with_the_ramp():
    sig = synthesize(3.0, FS, (np.array([0, 3.0]), np.array([1500, 3000])), seed=4)
    sp = sig.speeds
    assert sp['axle'] == pytest.approx(sp['motor_shaft'] * 14 / 63)
    assert sp['motor_shaft'][[0, -1]] == pytest.approx(np.array([1500, 1500 + 500 * sp['t'][-1]]) * 2 * math.pi / 60,
                                                       rel=1e-6)
    ang = np.concatenate(([0], np.cumsum(0.5 * (sp['axle'][1:] + sp['axle'][:-1]) * np.diff(sp['t']))))
    assert sp['axle_angle'] == pytest.approx(ang, abs=1e-3)


def test_cracked_tooth_makes_pinion_sidebands():
    # 18 pinion revolutions at constant speed: lines on exact bins of a plain FFT
    f_p = 3200 / 60
    n = int(round(18 / f_p * FS))
    sig = synthesize(n / FS, FS, 3200, faults=[Fault('gear_crack', 0.3)], noise_rms=0.0, shaft_amplitudes=(0, 0),
                     seed=5)
    healthy = synthesize(n / FS, FS, 3200, noise_rms=0.0, shaft_amplitudes=(0, 0), seed=5)
    diff = sig.accel[:, 2] - healthy.accel[:, 2]
    amp = np.abs(np.fft.rfft(diff)) * 2 / n
    df = FS / n
    gmf = 14 * f_p
    for k in (1, 2, 3):
        for s in (-1, 1):
            assert amp[int(round((gmf + s * k * f_p) / df))] > 0.01
    # nothing between the pinion orders
    assert amp[int(round((gmf + 0.5 * f_p) / df))] < 1e-6


def test_unknown_fault_kind_is_refused():
    with pytest.raises(ValueError, match='unknown fault kind'):
        Fault('spalled_axle')
