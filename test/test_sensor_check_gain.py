"""The sensor check's gain rule on the finite-element model's own signals: a sensitivity error scales
every octave band by one factor and is found with that factor; a real bearing spall or wheel flat
with the sensor fine raises the broadband level far beyond ±3 dB (the former broadband rule called
that a gain error) but changes the spectrum's shape, and is no sensor finding."""
import numpy as np
import pytest

from loco_vib.monitor.sensor_check import SensorCheck, SensorCheckSettings, common_band_factor
from cli_process import run_cli

FS = 20000.0
BLOCK = 1000
ONSET_S = 4.0
RECORD_S = 6.0
RPM = 3200.0
REFERENCE_WINDOWS = 4


def _record(fault=None, rpm=RPM):
    """{point: (n, 3) m/s²} of the default FE model at rpm (motor) through the shipped IEPE chain with
    every sensor fine; fault (parameter, value) switched on in the simulator at ONSET_S."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator, config_settings
    from loco_vib.sim.sensors import SensorChain
    cfg = load_config(default_config_path())
    sim = TransmissionSimulator(cfg, sample_rate_hz=FS, seed=3, settings=config_settings(cfg).updated(speed_rpm=rpm))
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


def _learned(x, rpm=RPM):
    """A SensorCheck that learned its reference on the record's first REFERENCE_WINDOWS windows."""
    chk = SensorCheck(SensorCheckSettings(reference_windows=REFERENCE_WINDOWS))
    for k, w in enumerate(_windows(x, 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS))):
        chk.on_window(1.0 + 0.5 * k, w, FS, rpm)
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


def test_a_wheel_flat_at_1600_rpm_is_no_gain_a_gain_there_is():
    """At 1600 rpm the left box's axial reference holds ≥ 0.1 % of its power in three octaves only. A
    50 mm flat lifts those three by 31–38 dB along a slope (median ratio far beyond ±3 dB, spread
    within the former ±4 dB: one factor to a three-band rule) and the other octaves by other
    amounts; it is no sensor finding. A gain of 2 on the same record is still found (on the axes
    with ≥ 4 bands)."""
    record = _record(('fault.wheel_left.flat_length_mm', 50.0), rpm=1600.0)
    x = record['bearing_left']
    ends = (5.0, 5.5, 6.0)
    ref = np.median([_band_powers(w[0]) for w in _windows(x, 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS))], axis=0)
    chk = _learned(x, 1600.0)
    st = chk.settings
    for end, w in zip(ends, _windows(x, ends)):
        chk.on_window(end, w, FS, 1600.0)
        assert chk.status().faults == (), (end, chk.status().message)
        three = common_band_factor(_band_powers(w[0]), ref, st.gain_band_min_share, 3)
        assert three[2] == 3 and three[0] > 10.0 and three[1] < 4.0    # 3f32eda's rule (3 bands, ±4 dB): a gain
        assert common_band_factor(_band_powers(w[0]), ref, st.gain_band_min_share) is None
    healthy = _learned(x, 1600.0)
    (w,) = _windows(x, (3.5,))
    healthy.on_window(3.5, 2.0 * w, FS, 1600.0)
    assert healthy.status().faults == ('gain',)
    assert _factor(healthy.status().details['gain']) == pytest.approx(2.0, rel=0.1)


def test_a_cracked_tooth_at_4500_rpm_is_no_gain():
    """At 4500 rpm a cracked tooth (stiffness loss 0.5) lifts the left box's octaves by nearly one
    factor: in some windows the median ratio is beyond ±3 dB with every judged band (≥ 4) within
    ±4 dB of it, which the former ±4 dB limit called a gain. The judged bands still spread by more
    than ±3 dB (3.9 dB at the least in bench_sensors; a healthy or purely gained window at most
    2.2 dB): no sensor finding."""
    record = _record(('fault.gear.tooth_crack_loss', 0.5), rpm=4500.0)
    ends = np.arange(5.0, RECORD_S + 1e-9, 0.1)
    former = 0
    for point in ('bearing_left', 'bearing_right'):
        x = record[point]
        ref = np.median([np.array([_band_powers(a) for a in w])
                         for w in _windows(x, 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS))], axis=0)
        chk = _learned(x, 4500.0)
        st = chk.settings
        for end, w in zip(ends, _windows(x, ends)):
            chk.on_window(end, w, FS, 4500.0)
            assert chk.status().faults == (), (point, end, chk.status().message)
            for axis in range(3):
                c = common_band_factor(_band_powers(w[axis]), ref[axis], st.gain_band_min_share)
                former += c is not None and not 1 / st.gain_ratio <= c[0] <= st.gain_ratio and c[1] <= 4.0
    assert former >= 1           # the record does hold windows the ±4 dB rule took for a gain


def _band_powers(x):
    """Power (m²/s⁴) of x (n,) in the gain rule's octaves from scipy.signal.periodogram (density × bin
    width, bins lo ≤ f < hi): an independent route to the check's own band powers."""
    from scipy import signal

    from loco_vib.monitor.sensor_check import gain_bands
    f, p = signal.periodogram(x, FS, detrend='constant')
    edges = gain_bands(FS, SensorCheckSettings())
    return np.array([p[(f >= lo) & (f < hi)].sum() * (f[1] - f[0]) for lo, hi in zip(edges[:-1], edges[1:])])


def test_common_band_factor_on_hand_made_spectra():
    ref = np.array([1e-6, 0.1, 1.0, 10.0, 2.0, 0.5, 1e-5])       # the 1e-6 and 1e-5 bands are not judged
    factor, spread, n = common_band_factor(4.0 * ref, ref, 1e-3)
    assert factor == pytest.approx(2.0) and spread == pytest.approx(0.0, abs=1e-9) and n == 5
    tilted = ref * np.array([1.0, 4.0, 4.0, 4.0, 4.0, 40.0, 1e4])  # one judged band 10 dB off the others
    factor, spread, n = common_band_factor(tilted, ref, 1e-3)
    assert factor == pytest.approx(2.0) and spread == pytest.approx(10.0) and n == 5
    two = np.array([0.0, 1.0, 1e-6, 1.0])
    assert common_band_factor(3.0 * two, two, 1e-3, 3) is None                # two bands: no shape to compare
    three = np.array([0.0, 1.0, 1e-6, 1.0, 1.0])
    assert common_band_factor(3.0 * three, three, 1e-3) is None               # three: a slope looks flat
    assert common_band_factor(3.0 * three, three, 1e-3, 3)[2] == 3


def test_simulate_then_analyze_blames_the_sensor_with_the_gain_only(tmp_path):
    """The whole path (simulate → analyze, the node's MonitorSession), reference over the first 6
    windows (to 3.5 s): the right wheel's sensor loses half its sensitivity at 4 s, the demo's spall
    appears on the left box at 8 s. The gain is named on its point, the spall is seen as a bearing
    fault and is no sensor finding anywhere."""
    import json
    out = tmp_path / 'bag'
    res = run_cli('simulate', '--duration', '12', '--quiet', '--out', out, '--start-time-ns', '1700000000000000000',
                  '--set', 'sensor.wheel_right.gain=0.5@4', '--set', 'fault.bearing_left.outer_race_depth_mm=0.1@8')
    assert res.returncode == 0, res.stderr
    res = run_cli('analyze', out, '--json', '--baseline-windows', '6')
    assert res.returncode == 0, res.stderr
    pts = json.loads(res.stdout)['points']
    assert pts['bearing_left']['bands']['bearing_outer_race']['state_worst'] in ('warn', 'alarm')
    for p in ('bearing_left', 'bearing_right', 'wheel_left'):
        assert not pts[p]['sensor']['faults'], (p, pts[p]['sensor'])
    gain = pts['wheel_right']['sensor']['faults']
    assert set(gain) == {'gain'}, gain
    # found within the two windows after the onset, long before the spall; once the spall has changed
    # the wheel's spectrum too, a gain can no longer be told from it (README: what the rule cannot do)
    assert 4.0 < gain['gain']['first_s'] <= 6.0 and _factor(gain['gain']['detail']) == pytest.approx(0.5, rel=0.1), gain


@pytest.fixture(scope='module')
def inner_race():
    return _record(('fault.bearing_left.inner_race_depth_mm', 0.1))


def test_impacts_that_lift_the_high_frequency_floor_are_not_noise(inner_race):
    """An inner-race spall lifts the left box's high-frequency floor by more than 20 dB beyond its
    broadband level (the floor condition of the noise rule holds: the test checks that it does), but
    as bursts, not as Gaussian noise: no sensor finding in any window after the onset."""
    from loco_vib.monitor.sensor_check import _levels
    st = SensorCheckSettings(reference_windows=REFERENCE_WINDOWS)
    x = inner_race['bearing_left']
    ref = [_levels(w, FS, st) for w in _windows(x, 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS))]
    ref_rms, ref_hf = (np.median([r[i] for r in ref], axis=0) for i in (0, 1))
    ends = 5.0 + 0.05 * np.arange(20)
    floor_up = 0
    chk = _learned(x)
    for end, w in zip(ends, _windows(x, ends)):
        rms, hf, _ = _levels(w, FS, st)
        floor_up += bool(np.any(hf / ref_hf > st.noise_ratio * np.maximum(rms / ref_rms, 1.0)))
        chk.on_window(end, w, FS, RPM)
        assert chk.status().faults == (), (end, chk.status().message)
    assert floor_up >= 3, floor_up


def test_gaussian_noise_on_model_data_is_noise(healthy):
    """White Gaussian noise of 1 m/s² RMS added to the healthy left box's signal (a loose mount or a
    noisy cable): found as noise, not as gain."""
    rng = np.random.default_rng(4)
    chk = _learned(healthy['bearing_left'])
    for end, w in zip((3.0, 3.5, 4.0), _windows(healthy['bearing_left'], (3.0, 3.5, 4.0))):
        chk.on_window(end, w + rng.standard_normal(w.shape), FS, RPM)
        assert chk.status().faults == ('noise',), chk.status().message
        assert 'Gaussian' in chk.status().details['noise']


def test_band_powers_are_scipys_periodogram_summed_over_each_octave(healthy):
    """_levels' band powers against scipy.signal.periodogram (the independent definition), and the
    octave edges at 20 kHz: 7000 Hz halved down to 27.3 Hz."""
    from scipy import signal

    from loco_vib.monitor.sensor_check import _levels, gain_bands
    st = SensorCheckSettings()
    edges = gain_bands(FS, st)
    assert edges == pytest.approx(7000.0 / 2.0 ** np.arange(8, -1, -1))
    (w,) = _windows(healthy['bearing_left'], (3.0,))
    f, p = signal.periodogram(np.asarray(w, dtype=float), FS, detrend='constant', axis=1)
    want = np.array([[p[a, (f >= lo) & (f < hi)].sum() * (f[1] - f[0]) for lo, hi in zip(edges[:-1], edges[1:])]
                     for a in range(3)])
    assert _levels(w, FS, st)[2] == pytest.approx(want, rel=1e-5)


def _cross_checked(record, settings=None):
    """The four points' SensorChecks and the session's TransferGainCheck, learnt on the record's
    first REFERENCE_WINDOWS window sets (the same learning period, as MonitorSession runs them)."""
    from loco_vib.monitor.transfer_check import TransferGainCheck
    st = settings or SensorCheckSettings(reference_windows=REFERENCE_WINDOWS)
    checks = {p: SensorCheck(st) for p in sorted(record)}
    transfer = TransferGainCheck(st, FS)
    for end in 1.0 + 0.5 * np.arange(REFERENCE_WINDOWS):
        windows = {p: _windows(x, (end,))[0] for p, x in record.items()}
        for p, chk in checks.items():
            chk.on_window(end, windows[p], FS, RPM)
        assert transfer.check(checks, windows, RPM) == {}
    assert not any(c.learning for c in checks.values()) and not transfer.learning
    return checks, transfer


def _judged_set(checks, transfer, end, windows):
    """One window set ending at ``end`` s through the per-point checks, then the transmissibility
    (as MonitorSession does, which reports its verdict with the next window): {point: SensorStatus}."""
    for p, chk in checks.items():
        chk.on_window(end, windows[p], FS, RPM)
    found = transfer.check(checks, windows, RPM)
    for p, chk in checks.items():
        chk.set_cross_gain(found.get(p))
    return {p: chk.status() for p, chk in checks.items()}


def test_a_machine_that_vibrates_more_in_every_band_is_no_gain_a_sensor_gain_is(healthy):
    """A broadband change of the machine: every point's signal ×1.6 in every octave (a source that grows,
    e.g. a rougher track: a linear structure scales every response by the source's factor). Each
    point's octave bands move by one factor beyond ±3 dB, which the octave-band rule alone (a
    SensorCheck without the session, the rule of 0721ff6 for every point) calls a gain; the
    transmissibility between the points (ratios of their spectra) does not move, so with it no
    point is a gain finding. A sensitivity ×1.6 (or ×0.5) on bearing_left alone moves that channel's
    transmissibility to every other point by the same factor: found, on that point only, with the
    factor."""
    checks, transfer = _cross_checked(healthy)
    alone = _learned(healthy['bearing_left'])
    for end in (3.0, 3.5, 4.0):
        w = {p: _windows(x, (end,))[0] for p, x in healthy.items()}
        louder = {p: 1.6 * v for p, v in w.items()}
        alone.on_window(end, louder['bearing_left'], FS, RPM)
        assert alone.status().faults == ('gain',)          # the octave-band rule alone: a gain
        status = _judged_set(checks, transfer, end, louder)
        assert all(s.faults == () for s in status.values()), {p: s.message for p, s in status.items()}
        for g in (1.6, 0.5):
            status = _judged_set(checks, transfer, end, dict(w, bearing_left=g * w['bearing_left']))
            assert status['bearing_left'].faults == ('gain',), status['bearing_left'].message
            assert _factor(status['bearing_left'].details['gain']) == pytest.approx(g, rel=0.1)
            assert 'transmissibility' in status['bearing_left'].details['gain']
            assert all(s.faults == () for p, s in status.items() if p != 'bearing_left'), status


def test_without_a_third_point_the_octave_band_rule_judges_alone(healthy):
    """With fewer than 3 points there is no transmissibility to judge a candidate by: the octave-band
    rule's gain is reported as before (the per-point check without a session)."""
    from loco_vib.monitor.transfer_check import TransferGainCheck
    two = {p: healthy[p] for p in ('bearing_left', 'wheel_left')}
    st = SensorCheckSettings(reference_windows=REFERENCE_WINDOWS)
    checks, transfer = {p: _learned(x) for p, x in two.items()}, TransferGainCheck(st, FS)
    (w,) = _windows(two['bearing_left'], (3.0,))
    checks['bearing_left'].on_window(3.0, 0.5 * w, FS, RPM)
    assert transfer.check(checks, {p: w for p in two}, RPM) == {}
    assert checks['bearing_left'].status().faults == ('gain',)
