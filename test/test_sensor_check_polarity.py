"""The sensor check's cross-point polarity rule (loco_vib.monitor.polarity) on the finite-element model
during a speed ramp. The machine's own broadband vertical correlations between points turn sign
within a few per cent of speed (a line sweeping across a mode; the former rule could only be judged
within ±0.5 % of a reference speed), while the cross-spectral phase at the coherent frequencies is
the structure's: a sensor's axes negated in a recorded window are found on that point only, at
every speed of the ramp, and the healthy ramp gives nothing.

References: the pair correlations computed here from scipy's Butterworth band-pass and numpy's
corrcoef (not the check's own code), the cross-spectra and coherence from scipy.signal.csd and
scipy.signal.coherence, the negation applied here to the recorded window, and the speed from the
simulator's shaft."""
import functools

import numpy as np
import pytest
from scipy import signal

from loco_vib.monitor.polarity import PolarityCheck, coherent_phasors, segment_length
from loco_vib.monitor.sensor_check import SensorCheckSettings

FS = 20000.0
BLOCK = 1000
N = int(FS)
REFERENCE_ENDS = (1.0, 1.5, 2.0, 2.5)


@functools.lru_cache(maxsize=1)
def _ramp_record():
    """6 s of the default FE model from 2000 rpm towards 4500 rpm at 60 rpm/s (the acceleration_run
    scenario's rate) under its 4500 N·m: (cfg, simulator, blocks of BLOCK samples)."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator, config_settings
    cfg = load_config(default_config_path())
    start = config_settings(cfg).updated(speed_rpm=2000.0, torque_nm=4500.0)
    sim = TransmissionSimulator(cfg, sample_rate_hz=FS, seed=3, settings=start)
    sim.apply_settings(start.updated(speed_rpm=4500.0, speed_ramp_rpm_per_s=60.0))
    return cfg, sim, [sim.step_block(BLOCK) for _ in range(int(6.0 * FS / BLOCK))]


@pytest.fixture(scope='module')
def ramp():
    """The FE ramp (``_ramp_record``) through the shipped IEPE chain, every sensor fine:
    ({point: (3, n) m/s²}, motor rpm per sample)."""
    from loco_vib.sim.sensors import SensorChain
    cfg, sim, blocks = _ramp_record()
    chain = SensorChain(sim.points, cfg.sensors, FS, 100)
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


def _learnt(x, rpm):
    check = PolarityCheck(SensorCheckSettings(reference_windows=len(REFERENCE_ENDS)), FS)
    for end in REFERENCE_ENDS:
        assert check.check(*_window(x, rpm, end)) == {}          # learning
    return check


LATER_ENDS = np.arange(3.0, 6.01, 0.5)


def test_the_machines_own_sign_change_along_a_ramp_is_no_polarity_finding(ramp):
    x, rpm = ramp
    check = _learnt(x, rpm)
    ref_w, ref_rpm = _window(x, rpm, REFERENCE_ENDS[-1])
    turned = 0
    for end in LATER_ENDS:
        w, speed = _window(x, rpm, end)
        assert 1.005 < speed / ref_rpm < 1.10                    # beyond the former rule's ±0.5 %
        assert check.check(w, speed) == {}, end
        # ... while the healthy machine's correlations of wheel_right with both bearings have turned
        turned += all(_vertical_r(ref_w, p, 'wheel_right') * _vertical_r(w, p, 'wheel_right') < 0 and
                      abs(_vertical_r(w, p, 'wheel_right')) > 0.3 for p in ('bearing_left', 'bearing_right'))
    assert turned >= 3


@pytest.mark.parametrize('point', ['bearing_left', 'bearing_right', 'wheel_left', 'wheel_right'])
def test_a_sensor_upside_down_is_found_on_that_point_only_along_the_ramp(ramp, point):
    """Lateral and vertical negated (a 180° rotation about the axle, the simulator's sign_flip) in
    every window after the reference, 0.5–7 % above its speed: found on that point in every window,
    naming those two axes (the axial one, unchanged, is not named). Fails on the former rule, which
    had no reference window within ±0.5 % of these speeds."""
    x, rpm = ramp
    check = _learnt(x, rpm)
    for end in LATER_ENDS:
        w, speed = _window(x, rpm, end)
        flipped = dict(w, **{point: w[point] * np.array([[1.0], [-1.0], [-1.0]])})
        found = check.check(flipped, speed)
        assert list(found) == [point], (end, found)
        assert found[point].startswith('lateral and vertical turned sign'), found[point]


def test_one_negated_axis_is_named_alone(ramp):
    x, rpm = ramp
    check = _learnt(x, rpm)
    w, speed = _window(x, rpm, 5.0)
    found = check.check(dict(w, wheel_left=w['wheel_left'] * np.array([[-1.0], [1.0], [1.0]])), speed)
    assert list(found) == ['wheel_left'] and found['wheel_left'].startswith('axial turned sign'), found


def test_the_cross_spectral_phasors_and_coherence_are_scipys(ramp):
    """coherent_phasors writes scipy.signal.csd out once for all channel pairs: the unit phasors equal
    csd/|csd| and the bins kept are those where scipy.signal.coherence ≥ the limit."""
    from scipy import signal
    x, rpm = ramp
    w, _ = _window(x, rpm, 4.0)
    ch = np.concatenate([w[p] for p in sorted(w)])
    band = (20.0, 5000.0)
    nfft = segment_length(FS, N)
    assert nfft == 2048
    unit, f = coherent_phasors(ch, FS, band, 0.0)
    kept, _ = coherent_phasors(ch, FS, band, 0.8)
    for i, j in ((2, 5), (2, 11), (1, 7), (0, 9)):
        ff, pxy = signal.csd(ch[i], ch[j], FS, window='hann', nperseg=nfft, noverlap=nfft // 2)
        _, coh = signal.coherence(ch[i], ch[j], FS, window='hann', nperseg=nfft, noverlap=nfft // 2)
        sel = (ff >= band[0]) & (ff <= band[1])
        np.testing.assert_allclose(f, ff[sel])
        np.testing.assert_allclose(unit[i, j], pxy[sel] / np.abs(pxy[sel]), atol=1e-9)
        assert np.array_equal(kept[i, j] != 0, coh[sel] >= 0.8)
        assert np.count_nonzero(kept[i, j]) >= 5          # the FE ramp has coherent bins on these pairs


def test_the_simulators_sign_flip_on_the_ramp_is_found_through_the_monitor_session():
    """The simulator's own sign_flip (sensor.bearing_left.sign_flip from 3 s, its chain) through the
    monitor session (bench_sensors._trial: reference over the 4 windows up to 2.5 s, the node's
    cross-point step): polarity on bearing_left in the windows wholly after the onset (from 4.0 s)
    but the first (reported one window later; the last, 6.0 s, likewise not yet), nowhere before it
    or on another point. The former rule (bench.polarity_correlation)
    finds nothing there: no reference window within ±0.5 % of those speeds."""
    from unittest import mock

    from bench import bench_sensors as bs
    from bench.polarity_correlation import PolarityCheck as Former
    from loco_vib.monitor import session
    cfg, sim, blocks = _ramp_record()
    faulty = sim.settings.updated(**{'sensor.bearing_left.sign_flip': True})

    def polarity(rows):
        return {p: [t for t, st, bands in rs if bands is not None and 'polarity' in st.faults] for p, rs in rows.items()}
    with mock.patch.object(bs, 'ONSET_S', 3.0):
        found = polarity(bs._trial(cfg, sim, blocks, sim.settings, faulty, 100, True, sim.points))
        with mock.patch.object(session, 'PolarityCheck', Former):
            former = polarity(bs._trial(cfg, sim, blocks, sim.settings, faulty, 100, True, sim.points))
    assert found['bearing_left'] == pytest.approx([4.5, 5.0, 5.5], abs=1e-3)
    assert not any(found[p] for p in found if p != 'bearing_left')
    assert not any(former.values())
