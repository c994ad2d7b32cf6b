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


def _default_machine_yaml():
    from loco_vib.config import default_config_path
    from loco_vib.config.loader import yaml_load     # YAML 1.2 numbers (1.4715e5), no parsing into the model
    with open(default_config_path()) as f:
        return yaml_load(f)


def _one_mass_on_hertz_hz(mass, axle_load, radius=None, hertz_g=None):
    """Closed form: F = (δ/G)^1.5 → k = dF/dδ = 1.5 F^(1/3)/G at F = axle_load/2 (two wheels),
    G = 4.57e-8·R^-0.149 m/N^(2/3) (Zhai 2020, eq. 2.18) unless given; f = √(k/m)/2π."""
    g = hertz_g if hertz_g is not None else 4.57e-8 * radius ** -0.149
    k = 1.5 * (axle_load / 2) ** (1 / 3) / g
    return math.sqrt(k / mass) / (2 * math.pi)


def _wheel(data, name='wheel_left'):
    return next(c for s in data['shafts'] for c in s['components'] if c.get('name') == name)


def test_wheel_contact_frequency_is_the_hertz_law_of_the_config(tmp_path):
    import yaml
    from loco_vib.monitor.synthetic import wheel_rail_contact_hz
    data = _default_machine_yaml()
    w = _wheel(data)
    expected = _one_mass_on_hertz_hz(w['mass'], data['wheel_rail']['axle_load'], radius=w['radius'])
    assert wheel_rail_contact_hz() == pytest.approx(expected, rel=1e-9)
    assert wheel_rail_contact_hz() == pytest.approx(319.0, abs=0.5)     # 305 kg, R 0.46 m, 15 t axle
    # another machine: heavier wheels, a lighter axle load and an explicit Hertz constant
    for name in ('wheel_left', 'wheel_right'):
        _wheel(data, name)['mass'] = 400.0
    data['wheel_rail'].update(axle_load=1.2e5, hertz_G=6.0e-8)
    path = tmp_path / 'machine.yaml'
    path.write_text(yaml.safe_dump(data))
    assert wheel_rail_contact_hz(str(path)) == pytest.approx(_one_mass_on_hertz_hz(400.0, 1.2e5, hertz_g=6.0e-8),
                                                             rel=1e-9)


def test_wheel_flat_rings_at_the_wheel_contact_frequency():
    """One flat impact alone (no noise, no background; 50 ms < one wheel revolution of 84 ms): its
    spectrum peaks at √(k_H/m_w)/2π below the axle-box and bearing modes, not at a fixed 350 Hz."""
    sig = synthesize(1.0, FS, 3200, faults=[Fault('wheel_flat', 1.0)], noise_rms=0.0, mesh_amplitudes=(),
                     shaft_amplitudes=(0, 0), seed=2)
    t_hit = sig.truth['faults'][0]['impact_times'][1]
    i = int(math.ceil((t_hit - sig.t[0]) * FS)) + 1
    x = sig.accel[i:i + int(0.05 * FS), 2]
    spec = np.abs(np.fft.rfft(x, n=int(FS)))           # zero-padded to 1 Hz bins
    f = np.fft.rfftfreq(int(FS), 1 / FS)
    data = _default_machine_yaml()
    w = _wheel(data)
    f_contact = _one_mass_on_hertz_hz(w['mass'], data['wheel_rail']['axle_load'], radius=w['radius'])
    low = (f > 150) & (f < 600)
    assert f[low][np.argmax(spec[low])] == pytest.approx(f_contact, rel=0.02)
    for mode in (900.0, CatalogueInputs().bearing_resonance_hz):   # the other two modes ring too
        near = (f > 0.9 * mode) & (f < 1.1 * mode)
        assert spec[near].max() > 5 * np.median(spec[(f > 2500) & (f < 5000)])
