"""The sensor check's cross-point polarity rule on the finite-element model during a speed ramp: the
machine's own vertical correlations between points turn sign within a few per cent of speed (a
line sweeping across a mode), so a reference learnt at one speed says nothing a bin further on; a
flipped sensor is still found at the speed the reference was learnt at.

Reference: the pair correlations computed here from scipy's Butterworth band-pass and numpy's
corrcoef (not the check's own code), and the speed from the simulator's shaft."""
import numpy as np
import pytest
from scipy import signal

from loco_vib.monitor.sensor_check import PolarityCheck, SensorCheckSettings

FS = 20000.0
BLOCK = 1000
N = int(FS)
REFERENCE_ENDS = (1.0, 1.5, 2.0, 2.5)


@pytest.fixture(scope='module')
def ramp():
    """6 s of the default FE model from 2000 rpm towards 4500 rpm at 60 rpm/s (the acceleration_run
    scenario's rate) under its 4500 N·m, through the shipped IEPE chain, every sensor fine:
    ({point: (3, n) m/s²}, motor rpm per sample)."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator, config_settings
    from loco_vib.sim.sensors import SensorChain
    cfg = load_config(default_config_path())
    start = config_settings(cfg).updated(speed_rpm=2000.0, torque_nm=4500.0)
    sim = TransmissionSimulator(cfg, sample_rate_hz=FS, seed=3, settings=start)
    sim.apply_settings(start.updated(speed_rpm=4500.0, speed_ramp_rpm_per_s=60.0))
    chain = SensorChain(sim.points, cfg.sensors, FS, 100)
    blocks = [sim.step_block(BLOCK) for _ in range(int(6.0 * FS / BLOCK))]
    ms = [chain.measure(b, sim.settings) for b in blocks]
    x = {p: np.concatenate([m.accel[p] for m in ms]).T for p in sim.points}
    rpm = np.concatenate([b.shaft_speed_rad_s['motor_shaft'] for b in blocks]) * 30 / np.pi
    return x, rpm


def _window(x, rpm, end):
    k = int(round(end * FS))
    return {p: v[:, k - N:k] for p, v in x.items()}, float(np.mean(rpm[k - N:k]))


def _vertical_r(w, p, q):
    sos = signal.butter(4, (20.0, 2000.0), 'bandpass', fs=FS, output='sos')
    return float(np.corrcoef(signal.sosfiltfilt(sos, w[p][2]), signal.sosfiltfilt(sos, w[q][2]))[0, 1])


def test_the_machines_own_sign_change_along_a_ramp_is_no_polarity_finding(ramp):
    x, rpm = ramp
    check = PolarityCheck(SensorCheckSettings(reference_windows=len(REFERENCE_ENDS)), FS)
    for end in REFERENCE_ENDS:
        assert check.check(*_window(x, rpm, end)) == {}          # learning
    ref_w, ref_rpm = _window(x, rpm, REFERENCE_ENDS[-1])
    turned = 0
    for end in np.arange(3.0, 6.01, 0.5):
        w, speed = _window(x, rpm, end)
        assert 1.0 < speed / ref_rpm < 1.10                      # in the reference's 5 % speed bin or the next
        assert check.check(w, speed) == {}, end
        # ... while the healthy machine's correlations of wheel_right with both bearings have turned
        turned += all(_vertical_r(ref_w, p, 'wheel_right') * _vertical_r(w, p, 'wheel_right') < 0 and
                      abs(_vertical_r(w, p, 'wheel_right')) > 0.3 for p in ('bearing_left', 'bearing_right'))
    assert turned >= 3


def test_a_flipped_sensor_is_found_at_the_reference_speed(ramp):
    x, rpm = ramp
    check = PolarityCheck(SensorCheckSettings(reference_windows=len(REFERENCE_ENDS)), FS)
    for end in REFERENCE_ENDS:
        check.check(*_window(x, rpm, end))
    w, speed = _window(x, rpm, REFERENCE_ENDS[-1])
    flipped = dict(w, wheel_left=w['wheel_left'] * np.array([[1.0], [-1.0], [-1.0]]))
    found = check.check(flipped, speed)
    assert list(found) == ['wheel_left'] and 'turned sign' in found['wheel_left']
    assert check.check(w, speed) == {}
