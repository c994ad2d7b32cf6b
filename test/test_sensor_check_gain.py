"""The sensor check's gain rule on the finite-element model's own signals: a sensitivity error scales
every octave band by one factor and is found with that factor; a real bearing spall or wheel flat
with the sensor fine raises the broadband level far beyond ±3 dB (the former broadband rule called
that a gain error) but changes the spectrum's shape, and is no sensor finding."""
import numpy as np
import pytest

from loco_vib.monitor.sensor_check import SensorCheck, SensorCheckSettings, common_band_factor

FS = 20000.0
BLOCK = 1000
ONSET_S = 4.0
RECORD_S = 6.0
RPM = 3200.0
REFERENCE_WINDOWS = 4


def _record(fault=None):
    """{point: (n, 3) m/s²} of the default FE model at 3200 rpm through the shipped IEPE chain with
    every sensor fine; fault (parameter, value) switched on in the simulator at ONSET_S."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator
    from loco_vib.sim.sensors import SensorChain
    cfg = load_config(default_config_path())
    sim = TransmissionSimulator(cfg, sample_rate_hz=FS, seed=3)
    healthy = sim.settings
    chain = SensorChain(sim.points, cfg.sensors, FS, 7)
    out = {p: [] for p in sim.points}
    for k in range(int(RECORD_S * FS / BLOCK)):
        if fault and k == int(ONSET_S * FS / BLOCK):
            sim.apply_settings(healthy.updated(**{fault[0]: fault[1]}))
        m = chain.measure(sim.step_block(BLOCK), healthy)
        for p in sim.points:
            out[p].append(m.accel[p])
    return {p: np.concatenate(v) for p, v in out.items()}


@pytest.fixture(scope='module')
def healthy():
    return _record()


@pytest.fixture(scope='module')
def spall():
    return _record(('fault.bearing_left.outer_race_depth_mm', 0.1))     # the demo's fault


@pytest.fixture(scope='module')
def wheel_flat():
    return _record(('fault.wheel_left.flat_length_mm', 50.0))           # braking_wheel_flat's flat


def _windows(x, ends):
    """1 s windows (3, n) of the record x (n, 3) ending at the given times (s)."""
    n = int(FS)
    return [x[int(round(e * FS)) - n:int(round(e * FS))].T for e in ends]


def _learned(x):
    """A SensorCheck that learned its reference on the record's first REFERENCE_WINDOWS windows."""
    chk = SensorCheck(SensorCheckSettings(reference_windows=REFERENCE_WINDOWS))
    for k, w in enumerate(_windows(x, 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS))):
        chk.on_window(1.0 + 0.5 * k, w, FS, RPM)
    assert not chk.learning
    return chk


def _factor(detail):
    """The ×factor of a gain detail ('axis 0: level ×0.50 of the reference …')."""
    return float(detail.split('×')[1].split()[0])


@pytest.mark.parametrize('gain', [0.5, 2.0])
def test_a_pure_gain_on_model_data_is_found_with_its_factor(healthy, gain):
    for point in ('bearing_left', 'wheel_left'):
        chk = _learned(healthy[point])
        for end, w in zip((3.0, 3.5, 4.0), _windows(healthy[point], (3.0, 3.5, 4.0))):
            chk.on_window(end, w, FS, RPM)
            assert chk.status().faults == (), (point, end, chk.status().message)
            chk.on_window(end, gain * w, FS, RPM)
            st = chk.status()
            assert st.faults == ('gain',), (point, end, st.message)
            assert _factor(st.details['gain']) == pytest.approx(gain, rel=0.1), st.details['gain']


@pytest.mark.parametrize('fault', ['spall', 'wheel_flat'])
def test_a_mechanical_fault_is_no_sensor_finding(fault, request):
    """The demo's 0.1 mm outer-race spall, a 50 mm wheel flat, every sensor fine: on the left box and
    wheel the broadband level is up far beyond ±3 dB (so the test would catch a broadband rule), yet
    no window after the onset reports gain, noise or anything else."""
    record = request.getfixturevalue(fault)
    ends = (5.0, 5.5, 6.0)
    for point in ('bearing_left', 'wheel_left'):
        x = record[point]
        ref_rms = np.median([w.std(axis=1) for w in _windows(x, 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS))], axis=0)
        chk = _learned(x)
        for end, w in zip(ends, _windows(x, ends)):
            assert np.max(w.std(axis=1) / ref_rms) > 1.6, point      # the machine does vibrate more
            chk.on_window(end, w, FS, RPM)
            assert chk.status().faults == (), (point, end, chk.status().message)


def test_a_gain_error_on_top_of_the_spall_is_still_a_gain(spall):
    """Reference learned on the faulty bearing, then its sensor loses half its sensitivity."""
    x = spall['bearing_left']
    chk = SensorCheck(SensorCheckSettings(reference_windows=REFERENCE_WINDOWS))
    for k, w in enumerate(_windows(x, 5.0 + 0.25 * np.arange(REFERENCE_WINDOWS))):
        chk.on_window(5.0 + 0.25 * k, w, FS, RPM)
    (w,) = _windows(x, (6.0,))
    chk.on_window(6.0, w, FS, RPM)
    assert chk.status().faults == ()
    chk.on_window(6.0, 0.5 * w, FS, RPM)
    assert chk.status().faults == ('gain',) and _factor(chk.status().details['gain']) == pytest.approx(0.5, rel=0.1)


def test_common_band_factor_on_hand_made_spectra():
    ref = np.array([1e-6, 0.1, 1.0, 10.0, 2.0, 0.5, 1e-5])       # the 1e-6 and 1e-5 bands are not judged
    factor, spread, n = common_band_factor(4.0 * ref, ref, 1e-3)
    assert factor == pytest.approx(2.0) and spread == pytest.approx(0.0, abs=1e-9) and n == 5
    tilted = ref * np.array([1.0, 4.0, 4.0, 4.0, 4.0, 40.0, 1e4])  # one judged band 10 dB off the others
    factor, spread, n = common_band_factor(tilted, ref, 1e-3)
    assert factor == pytest.approx(2.0) and spread == pytest.approx(10.0) and n == 5
    assert common_band_factor(ref, np.array([0.0, 1.0, 1e-6, 1.0]), 1e-3) is None   # two bands: no shape
