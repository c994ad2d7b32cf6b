"""The sensor chain (loco_vib.sim.sensors) against closed forms: filter responses, noise power by
Parseval, Poisson/binomial counts, and the fault semantics written out by hand."""
import numpy as np
import pytest
from scipy import signal

from loco_vib.config import ConfigError
from loco_vib.config.loader import parse_config, yaml_load
from loco_vib.config.schema import SensorSpec
from loco_vib.sim.block import SampleBlock
from loco_vib.sim.sensors import G, SensorChain
from loco_vib.sim.settings import SENSOR_SPECS, SettingError, SimulationSettings, ground_truth, validate_setting

FS = 20000.0
POINTS = ['bearing_left', 'bearing_right', 'wheel_left', 'wheel_right']
IEPE = SensorSpec(model='iepe')


def _block(k, n, accel):
    t = (k * n + np.arange(n)) / FS
    return SampleBlock(t0_s=k * n / FS, sample_rate_hz=FS, accel={p: accel(t) for p in POINTS},
                       shaft_angle_rad={'axle': t}, shaft_speed_rad_s={'axle': t}, shaft_torque_nm={'axle': t})


def _run(chain, accel, n_blocks, settings=None, n=1000, on_block=None):
    settings = settings or SimulationSettings()
    out = []
    for k in range(n_blocks):
        s = on_block(k, settings) if on_block else settings
        out.append(chain.measure(_block(k, n, accel), s))
    return out


def _cat(blocks, point):
    return np.concatenate([b.accel[point] for b in blocks])


def tone(f, amp=1.0):
    return lambda t: amp * np.sin(2 * np.pi * f * t)[:, None] * np.ones(3)


def test_ideal_chain_without_faults_is_the_identity():
    chain = SensorChain(POINTS, {}, FS, seed=3)
    blocks = _run(chain, tone(700.0, 3.0), 3)
    t = np.arange(3000) / FS
    assert np.array_equal(_cat(blocks, 'wheel_left'), 3.0 * np.sin(2 * np.pi * 700 * t)[:, None] * np.ones(3))
    assert all(b.published == dict.fromkeys(POINTS, True) for b in blocks)
    assert blocks[0].sensor_faults == []


def _fit_amplitude_phase(y, f, t):
    A = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    return np.hypot(a, b), np.arctan2(b, a)


@pytest.mark.parametrize('f', [200.0, 2000.0, 8000.0])
def test_iepe_gain_and_delay_follow_the_analog_resonance_and_the_fir_delay(f):
    spec = SensorSpec(model='iepe', noise_density_m_s2_rthz=0.0, dc_offset_m_s2=0.0)
    chain = SensorChain(POINTS, dict.fromkeys(POINTS, spec), FS, seed=5)
    y = _cat(_run(chain, tone(f), 40), 'bearing_left')[20000:, 2]
    t = np.arange(20000, 40000) / FS
    amp, phase = _fit_amplitude_phase(y, f, t)
    eps = chain._chains['bearing_left'].sensitivity_error
    assert abs(eps) <= spec.sensitivity_tolerance
    r = f / spec.resonance_hz
    res = 1.0 / np.hypot(1 - r * r, 2 * spec.resonance_damping * r)
    hp = 1.0 / np.sqrt(1 + (spec.highpass_hz / f) ** 2)   # 1st-order high-pass magnitude
    assert amp == pytest.approx((1 + eps) * res * hp, rel=2e-3)
    delay = (spec.antialias_taps - 1) / 2 / FS
    expected_phase = -2 * np.pi * f * delay + np.arctan(spec.highpass_hz / f)
    assert np.angle(np.exp(1j * (phase - expected_phase))) == pytest.approx(0.0, abs=0.01)


def test_in_band_mounted_resonance_peaks_at_one_over_two_zeta():
    spec = SensorSpec(model='iepe', noise_density_m_s2_rthz=0.0, dc_offset_m_s2=0.0, resonance_hz=3000.0,
                      resonance_damping=0.05, sensitivity_tolerance=0.0)
    chain = SensorChain(POINTS, dict.fromkeys(POINTS, spec), FS, seed=0)
    y = _cat(_run(chain, tone(3000.0), 20), 'wheel_right')[10000:, 0]
    amp, _ = _fit_amplitude_phase(y, 3000.0, np.arange(10000, 20000) / FS)
    assert amp == pytest.approx(1.0 / (2 * 0.05), rel=0.01)


def test_sensor_noise_power_is_the_density_through_the_fir_by_parseval():
    spec = SensorSpec(model='iepe', dc_offset_m_s2=0.0, adc_bits=32)
    chain = SensorChain(POINTS, dict.fromkeys(POINTS, spec), FS, seed=9)
    y = _cat(_run(chain, lambda t: np.zeros((len(t), 3)), 40), 'bearing_right')[2000:]
    fir = chain._chains['bearing_right']._fir
    expected = spec.noise_density_m_s2_rthz * np.sqrt(FS / 2) * np.sqrt(np.sum(fir ** 2))
    assert np.std(y) == pytest.approx(expected, rel=0.03)


def test_range_clips_and_the_adc_quantises():
    spec = SensorSpec(model='iepe', noise_density_m_s2_rthz=0.0, dc_offset_m_s2=0.0, range_g=10.0, adc_bits=12,
                      sensitivity_tolerance=0.0, highpass_hz=0.0)
    chain = SensorChain(POINTS, dict.fromkeys(POINTS, spec), FS, seed=0)
    y = _cat(_run(chain, tone(100.0, 30 * G), 10), 'wheel_left')
    q = 2 * 10 * G / 2 ** 12
    assert y.max() == pytest.approx(10 * G - q) and y.min() == pytest.approx(-10 * G)
    assert np.allclose(y / q, np.round(y / q), atol=1e-9)


def test_ac_coupling_removes_a_constant_with_its_time_constant():
    """A constant switched on at t = 0 decays as the analogue first-order high-pass's step response,
    A·exp(−2π f_hp (t − d)), d the FIR's group delay (the chain starts at rest)."""
    spec = SensorSpec(model='iepe', noise_density_m_s2_rthz=0.0, dc_offset_m_s2=0.0, sensitivity_tolerance=0.0)
    chain = SensorChain(POINTS, dict.fromkeys(POINTS, spec), FS, seed=0)
    y = _cat(_run(chain, lambda t: np.full((len(t), 3), 9.81), 60), 'wheel_left')[:, 2]
    d = (spec.antialias_taps - 1) // 2
    t = (np.arange(len(y)) - d) / FS
    late = t > 0.01                                   # past the FIR's ramp
    expected = 9.81 * np.exp(-2 * np.pi * spec.highpass_hz * t[late])
    np.testing.assert_allclose(y[late], expected, rtol=2e-3, atol=1e-3)
    assert abs(y[-1]) < 1e-3                          # 3 s = 9.4 time constants


def test_ac_coupling_starts_at_rest_not_on_the_first_sample():
    """A vibration whose first sample is large (a cosine: x[0] = A) has no DC: every 0.1 s window mean
    stays ~0. Settled on the first sample, the high-pass took x[0] for a DC level and put out
    −A·exp(−t/τ), τ = 0.32 s: a window mean of −0.86 A over the first 0.1 s (the sensor check's bias)."""
    spec = SensorSpec(model='iepe', noise_density_m_s2_rthz=0.0, dc_offset_m_s2=0.0, sensitivity_tolerance=0.0)
    chain = SensorChain(POINTS, dict.fromkeys(POINTS, spec), FS, seed=0)
    amp = 150.0
    y = _cat(_run(chain, lambda t: amp * np.cos(2 * np.pi * 100.0 * t)[:, None] * np.ones(3), 10), 'bearing_left')
    y = y[(spec.antialias_taps - 1) // 2:]             # windows of whole periods of the delayed cosine
    means = y[:len(y) // 2000 * 2000].reshape(-1, 2000, 3).mean(axis=1)
    assert np.abs(means).max() < 0.01 * amp, means


def _faulted(point, **kinds):
    return SimulationSettings().updated(**{f'sensor.{point}.{k}': v for k, v in kinds.items()})


def test_gain_bias_and_sign_flip_on_the_ideal_chain():
    chain = SensorChain(POINTS, {}, FS, seed=0)
    s = _faulted('bearing_left', gain=1.5, bias_m_s2=2.0, sign_flip=True)
    blk = _run(chain, lambda t: np.column_stack([t, 2 * t, 3 * t]) + 1.0, 1, s)[0]
    t = np.arange(1000) / FS
    true = np.column_stack([t, 2 * t, 3 * t]) + 1.0
    assert np.allclose(blk.accel['bearing_left'], 1.5 * true * [1, -1, -1] + 2.0)
    assert np.array_equal(blk.accel['bearing_right'], true)           # the other points untouched


def test_stuck_holds_the_last_value_and_releases():
    chain = SensorChain(POINTS, {p: IEPE for p in POINTS}, FS, seed=1)
    s_stuck = _faulted('wheel_right', stuck=True)
    blocks = _run(chain, tone(300.0, 5.0), 6, on_block=lambda k, s: s_stuck if k in (2, 3) else s)
    held = blocks[1].accel['wheel_right'][-1]
    for k in (2, 3):
        assert np.array_equal(blocks[k].accel['wheel_right'], np.broadcast_to(held, (1000, 3)))
    assert np.std(blocks[4].accel['wheel_right'][:, 2]) > 1.0
    assert np.std(blocks[2].accel['wheel_left'][:, 2]) > 1.0


def test_spikes_are_a_poisson_train_of_the_set_height():
    chain = SensorChain(POINTS, {}, FS, seed=4)
    s = _faulted('bearing_right', spike_rate_hz=40.0, spike_amplitude_m_s2=300.0)
    y = _cat(_run(chain, lambda t: np.zeros((len(t), 3)), 100, s), 'bearing_right')
    nz = np.flatnonzero(y[:, 0])
    mean = 40.0 * 5.0
    assert abs(len(nz) - mean) < 5 * np.sqrt(mean)          # Poisson: 5 sigma
    assert set(np.round(np.abs(y[nz, 0]))) <= {300.0, 600.0}  # two spikes may share a sample
    assert np.array_equal(y[:, 0], y[:, 2])                 # common mode on the three axes


def test_extra_noise_rms_and_independence_of_the_random_streams():
    chain_a = SensorChain(POINTS, {p: IEPE for p in POINTS}, FS, seed=2)
    chain_b = SensorChain(POINTS, {p: IEPE for p in POINTS}, FS, seed=2)
    zero = lambda t: np.zeros((len(t), 3))  # noqa: E731
    a = _cat(_run(chain_a, zero, 20), 'wheel_left')
    b = _cat(_run(chain_b, zero, 20, _faulted('bearing_left', spike_rate_hz=100.0)), 'wheel_left')
    assert np.array_equal(a, b)                              # a fault elsewhere does not move this noise
    chain = SensorChain(POINTS, {}, FS, seed=2)
    y = _cat(_run(chain, zero, 20, _faulted('wheel_left', extra_noise_m_s2=0.7)), 'wheel_left')
    assert np.std(y) == pytest.approx(0.7, rel=0.02)
    c = _cat(_run(SensorChain(POINTS, {p: IEPE for p in POINTS}, FS, seed=3), zero, 20), 'wheel_left')
    assert not np.array_equal(a, c)


def test_dropout_block_loss_and_time_offset_act_on_publication():
    chain = SensorChain(POINTS, {}, FS, seed=7)
    s = SimulationSettings().updated(**{'sensor.wheel_left.dropout': True,
                                        'sensor.bearing_left.block_loss_probability': 0.3,
                                        'sensor.bearing_right.time_offset_ms': -2.5})
    blocks = _run(chain, tone(50.0), 400, s, n=100)
    assert not any(b.published['wheel_left'] for b in blocks)
    lost = sum(not b.published['bearing_left'] for b in blocks)
    assert abs(lost - 120) < 5 * np.sqrt(400 * 0.3 * 0.7)   # binomial, 5 sigma
    assert all(b.published['wheel_right'] and b.stamp_offset_ns['bearing_right'] == -2_500_000 for b in blocks)


def test_same_seed_same_sensors_and_reset_restarts():
    chain = SensorChain(POINTS, {p: IEPE for p in POINTS}, FS, seed=11)
    first = _cat(_run(chain, tone(900.0), 3), 'bearing_left')
    chain.reset()
    again = _cat(_run(chain, tone(900.0), 3), 'bearing_left')
    assert np.array_equal(first, again)
    errors = {p: chain._chains[p].sensitivity_error for p in POINTS}
    assert len(set(errors.values())) == 4 and all(abs(e) <= 0.05 for e in errors.values())


def test_ground_truth_names_the_sensor_faults_with_their_onset():
    chain = SensorChain(POINTS, {}, FS, seed=0)
    s1 = _faulted('wheel_left', spike_rate_hz=10.0)
    blocks = _run(chain, tone(50.0), 5, on_block=lambda k, s: s1 if k >= 2 else s)
    message, values = ground_truth(s1, blocks[-1])
    assert message == 'active: sensor.wheel_left.spike_rate_hz=10 Hz'
    assert values['sensor.wheel_left.spike_rate_hz.onset_s'] == pytest.approx(2 * 1000 / FS)
    assert values['sensor.wheel_left.spike_rate_hz'] == 10.0 and values['sensor.bearing_left.gain'] == 1.0
    assert values['sensor.wheel_left.chain.model'] == 'ideal'
    assert ground_truth(SimulationSettings(), blocks[0])[0] == 'no faults'
    # rate without amplitude is no spike train
    assert SimulationSettings().updated(**{'sensor.wheel_left.spike_rate_hz': 5.0,
                                           'sensor.wheel_left.spike_amplitude_m_s2': 0.0}).active_sensor_faults() == []


@pytest.mark.parametrize('name, value, reason', [
    ('sensor.bearing_left.gain', -0.5, 'below the minimum 0'),
    ('sensor.bearing_left.block_loss_probability', 1.5, 'above the maximum 1'),
    ('sensor.wheel_right.dropout', 1.0, 'must be true or false'),
    ('sensor.wheel_right.time_offset_ms', 'x', 'must be a number'),
])
def test_bad_sensor_settings_are_refused_with_the_limit(name, value, reason):
    with pytest.raises(SettingError, match=reason) as exc:
        validate_setting(name, value)
    assert name in str(exc.value)


@pytest.mark.parametrize('name, value, message', [
    ('sensor.bearing_left.gain', -1, 'sensor.bearing_left.gain: -1 is below the minimum 0'),   # dimensionless
    ('sensor.bearing_left.block_loss_probability', 1.5,
     'sensor.bearing_left.block_loss_probability: 1.5 is above the maximum 1'),
    ('sensor.bearing_left.time_offset_ms', 2000, 'sensor.bearing_left.time_offset_ms: 2000 ms is above the maximum 1000 ms'),
])
def test_a_refused_value_reads_as_a_sentence_without_a_unit_1(name, value, message):
    """`simulate --set sensor.bearing_left.gain=-1` said 'gain: -1 1 is below the minimum 0 1' (unit '1')."""
    with pytest.raises(SettingError) as exc:
        validate_setting(name, value)
    assert str(exc.value) == message


def test_every_point_has_the_ten_sensor_settings():
    kinds = {'dropout', 'stuck', 'spike_rate_hz', 'spike_amplitude_m_s2', 'gain', 'bias_m_s2', 'extra_noise_m_s2',
             'block_loss_probability', 'time_offset_ms', 'sign_flip'}
    for p in POINTS:
        assert {s.name.split('.')[2] for s in SENSOR_SPECS if s.name.split('.')[1] == p} == kinds


def _config(sensors_yaml):
    from loco_vib.config import default_config_path
    text = open(default_config_path()).read().split('\nsensors:')[0]
    return parse_config(yaml_load(text + sensors_yaml))


def test_config_sensors_section_defaults_overrides_and_errors():
    cfg = _config('')
    assert set(cfg.sensors) == set(POINTS) and all(s.model == 'ideal' for s in cfg.sensors.values())
    cfg = _config('\nsensors:\n  model: iepe\n  range_g: 200\n  points:\n    wheel_left: {model: ideal}\n'
                  '    bearing_left: {resonance_hz: 8000.0}\n')
    assert cfg.sensors['bearing_right'] == SensorSpec(model='iepe', range_g=200.0)
    assert cfg.sensors['wheel_left'].model == 'ideal'
    assert cfg.sensors['bearing_left'].resonance_hz == 8000.0 and cfg.sensors['bearing_left'].range_g == 200.0
    for bad, msg in (('\nsensors:\n  model: mems\n', 'sensors.model: must be one of ideal|iepe'),
                     ('\nsensors:\n  range_g: -1\n', 'sensors.range_g: must be > 0'),
                     ('\nsensors:\n  points:\n    axle9: {}\n', 'sensors.points.axle9: not a measurement point'),
                     ('\nsensors:\n  antialias_taps: 64\n', 'sensors.antialias_taps: must be odd'),
                     ('\nsensors:\n  colour: red\n', 'sensors.colour: unknown field')):
        with pytest.raises(ConfigError, match=msg.replace('|', r'\|')):
            _config(bad)


def test_shipped_config_uses_the_iepe_chain():
    from loco_vib.config import default_config_path, load_config
    cfg = load_config(default_config_path())
    assert all(s == SensorSpec(model='iepe') for s in cfg.sensors.values())


def test_simulated_bag_honours_dropout_block_loss_and_time_offset(tmp_path):
    """simulate_bag (the path of `loco-vib simulate` and `loco-vib dataset`), read back with rosbags."""
    import importlib.util
    from pathlib import Path

    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from loco_vib.sim.offline_bag import simulate_bag
    spec = importlib.util.spec_from_file_location('fake_sim', Path(__file__).parent / 'fake_sim.py')
    fake = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fake)
    sim = fake.TransmissionSimulator(sample_rate_hz=FS, seed=0)
    faults = [('sensor.wheel_left.dropout', True, 0.5), ('sensor.bearing_right.time_offset_ms', 1.25, 0.5),
              ('sensor.bearing_left.block_loss_probability', 0.5, 0.5)]
    simulate_bag(None, tmp_path / 'bag', 1.0, faults=faults, sim=sim, block_size=500, start_time_ns=10 ** 18)
    ts = get_typestore(Stores.ROS2_JAZZY)
    stamps, truth = {}, []
    with Reader(tmp_path / 'bag') as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if '/accel/' in conn.topic:
                stamps.setdefault(conn.topic.rsplit('/', 1)[1], []).append(
                    msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec - 10 ** 18)
            elif conn.topic == '/diagnostics':
                truth += [s.message for s in msg.status if s.name.endswith(': faults')]
    block_ns = 25_000_000
    assert stamps['wheel_right'] == [k * block_ns for k in range(40)]
    assert stamps['wheel_left'] == [k * block_ns for k in range(20)]                 # nothing after 0.5 s
    assert stamps['bearing_right'] == [k * block_ns + (1_250_000 if k >= 20 else 0) for k in range(40)]
    assert stamps['bearing_left'][:20] == [k * block_ns for k in range(20)] and 20 < len(stamps['bearing_left']) < 40
    assert 'sensor.wheel_left.dropout=True' in truth[-1] and truth[0] == 'no faults'


def test_block_filtering_equals_one_lfilter_pass_over_the_whole_signal():
    """The chain filters block by block (its FIR by np.convolve with the last taps−1 inputs carried); the
    reference is scipy's lfilter run once over the concatenated signal, from rest."""
    from loco_vib.sim.sensors import _PointChain
    chain = _PointChain(IEPE, FS, np.random.SeedSequence(4))
    rng = np.random.default_rng(5)
    blocks = [rng.standard_normal((n, 3)) + 3.0 for n in (1000, 7, 64, 1000, 333)]
    got = np.concatenate([chain._filter(b) for b in blocks])
    x = np.concatenate(blocks)
    y = signal.lfilter(chain._fir, [1.0], x, axis=0)
    y = signal.lfilter(*chain._hp, y, axis=0)
    np.testing.assert_allclose(got, y, rtol=0, atol=1e-12 * np.abs(y).max())
