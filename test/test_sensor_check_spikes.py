"""The sensor check's ``spikes`` rule: an electrical spike (one displaced sample, added after the
anti-alias filter) is found; a mechanical impact (a slope break that rings, through the structure
and the chain's filters) is not, so a wheel flat or a spall does not withhold its own bands.

References: hand-built signals with the second-difference pattern written out, the injected spikes
of the simulator's chain (the difference of the same chain with and without the fault), and the FE
faults located independently of the rule (a wheel flat's impacts once per wheel revolution)."""
import numpy as np
import pytest
from scipy import signal

from loco_vib.monitor.sensor_check import SensorCheckSettings, spike_count, window_findings

FS = 20000.0
ST = SensorCheckSettings()
N = int(FS)          # the monitor's 1-s window


def _vibration(seed, n=N):
    rng = np.random.default_rng(seed)
    sos = signal.butter(4, 3000.0, fs=FS, output='sos')
    return signal.sosfilt(sos, rng.standard_normal(n)) + 0.005 * rng.standard_normal(n)


def test_one_displaced_sample_is_a_spike_a_slope_break_is_not():
    x = _vibration(0)
    at = np.arange(700, N - 700, 1900)
    displaced = x.copy()
    displaced[at] += 30.0 * np.where(np.arange(at.size) % 2, 1.0, -1.0)      # r = (−A/2, A, −A/2)
    assert spike_count(x, ST.spike_k) == 0
    assert spike_count(displaced, ST.spike_k) == at.size
    # an impact's onset: the acceleration's slope breaks at one sample and the response decays
    # smoothly (r = (0, c, small)), as big in r as the spikes above
    impact = x.copy()
    for i in at:
        m = np.arange(200.0)
        impact[i:i + 200] += 30.0 * m * np.exp(-m / 10.0)
    r = impact[1:-1] - 0.5 * (impact[:-2] + impact[2:])
    sigma = 1.4826 * np.median(np.abs(r - np.median(r)))
    assert np.all(np.abs(r[at - 1]) > 12 * sigma)         # each onset is a 12-σ outlier of r ...
    assert spike_count(impact, ST.spike_k) == 0        # ... but no displaced sample


def test_spike_neighbour_tolerance_is_validated():
    for bad in (0.0, 0.5, -0.1):
        with pytest.raises(ValueError, match='spike_neighbour_tolerance'):
            SensorCheckSettings(spike_neighbour_tolerance=bad)


@pytest.fixture(scope='module')
def fe_records():
    """FE records (shipped config, 3200 rpm), 3 s each: healthy, a 50 mm flat on the left wheel and
    a 0.1 mm inner-race spall on the left bearing, both from t = 0. Per record: (sim, blocks)."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator
    cfg = load_config(default_config_path())
    out = {}
    for name, change in (('healthy', {}), ('flat', {'fault.wheel_left.flat_length_mm': 50.0}),
                         ('inner', {'fault.bearing_left.inner_race_depth_mm': 0.1})):
        sim = TransmissionSimulator(cfg, sample_rate_hz=FS, seed=3)
        sim.apply_settings(sim.settings.updated(**change))
        out[name] = (sim, [sim.step_block(1000) for _ in range(int(3 * FS / 1000))])
    return cfg, out


def _measured(cfg, sim, blocks, seed, **faults):
    """Each point's (n, 3) record through the shipped sensor chain (seed) with sensor settings."""
    from loco_vib.sim.sensors import SensorChain
    chain = SensorChain(sim.points, cfg.sensors, FS, seed)
    settings = sim.settings.updated(**faults)
    ms = [chain.measure(b, settings) for b in blocks]
    return {p: np.concatenate([m.accel[p] for m in ms]) for p in sim.points}


def _windows(x):
    """1-s windows (3, N) of an (n, 3) record, ending every 0.25 s from 1 s on."""
    return [x[e - N:e].T for e in range(N, x.shape[0] + 1, N // 4)]


@pytest.mark.parametrize('record', ['healthy', 'flat'])
def test_electrical_spikes_from_the_chain_are_found(fe_records, record):
    """The chain's EMI spikes (``spike_rate_hz``) on bearing_right, on a healthy machine and on the
    wheel flat (whose impacts ring on that box): every injected spike is counted, nothing else."""
    cfg, recs = fe_records
    sim, blocks = recs[record]
    fault = {'sensor.bearing_right.spike_rate_hz': 10.0, 'sensor.bearing_right.spike_amplitude_m_s2': 200.0}
    clean = _measured(cfg, sim, blocks, 5)['bearing_right']
    spiked = _measured(cfg, sim, blocks, 5, **fault)['bearing_right']
    injected = np.flatnonzero(np.abs(spiked[:, 0] - clean[:, 0]) > 1.0)    # the same spike on the 3 axes
    assert injected.size >= 15                                            # ~30 expected in 3 s
    for end, w in zip(range(N, spiked.shape[0] + 1, N // 4), _windows(spiked)):
        inside = injected[(injected >= end - N + 7) & (injected < end - 7)]
        isolated = inside[(np.abs(inside[:, None] - injected[None, :]) <= 7).sum(axis=1) == 1]
        for axis in range(3):
            assert spike_count(w[axis], ST.spike_k) == isolated.size
        assert ('spikes' in window_findings(w, FS, ST)) == (isolated.size >= ST.spike_count)


def test_wheel_flat_impacts_are_not_spikes(fe_records):
    """The flat's impacts reach bearing_right once per wheel revolution as the record's largest
    second-difference outliers on the axial axis (> 12 robust σ: the rule has to judge them);
    neither the FE signal itself nor the IEPE chain's output is taken for spikes."""
    cfg, recs = fe_records
    sim, blocks = recs['flat']
    true = np.concatenate([b.accel['bearing_right'] for b in blocks])
    wheel_period_s = 2 * np.pi / abs(float(np.mean([b.shaft_speed_rad_s['axle'] for b in blocks])))
    x = true[N // 2:, 0]
    r = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    sigma = 1.4826 * np.median(np.abs(r - np.median(r)))
    # the largest outlier of each wheel revolution, and that they recur at the wheel period
    per_rev = int(round(wheel_period_s * FS))
    peaks = [k * per_rev + int(np.argmax(np.abs(r[k * per_rev:(k + 1) * per_rev])))
             for k in range(r.size // per_rev)]
    assert len(peaks) >= 6
    assert all(abs(r[i]) > 12 * sigma for i in peaks)
    assert np.allclose(np.diff(peaks) / FS, wheel_period_s, atol=2e-3)
    for x in (true, _measured(cfg, sim, blocks, 7)['bearing_right']):
        for w in _windows(x):
            assert 'spikes' not in window_findings(w, FS, ST)
            assert all(spike_count(w[axis], ST.spike_k) == 0 for axis in range(3))


def test_inner_race_impacts_are_not_spikes(fe_records):
    """The spall's impacts on bearing_left: > 12 robust σ outliers of the second difference in
    every window (far more than a healthy box has), none of them taken for spikes."""
    cfg, recs = fe_records
    sim, blocks = recs['inner']
    healthy = np.concatenate([b.accel['bearing_left'] for b in recs['healthy'][1]])

    def outliers(w):
        r = w[1:-1] - 0.5 * (w[:-2] + w[2:])
        return int(np.count_nonzero(np.abs(r) > 12 * 1.4826 * np.median(np.abs(r - np.median(r)))))
    true = np.concatenate([b.accel['bearing_left'] for b in blocks])
    for w, h in zip(_windows(true), _windows(healthy)):
        assert outliers(w[0]) >= 10 and outliers(h[0]) == 0
    for x in (true, _measured(cfg, sim, blocks, 7)['bearing_left']):
        for w in _windows(x):
            assert 'spikes' not in window_findings(w, FS, ST)


def _measured_from(cfg, sim, blocks, seed, onset_s, **faults):
    """As ``_measured``, with the sensor faults switched on at onset_s (s) instead of from the start."""
    from loco_vib.sim.sensors import SensorChain
    chain = SensorChain(sim.points, cfg.sensors, FS, seed)
    faulty = sim.settings.updated(**faults)
    ms = [chain.measure(b, faulty if b.t0_s >= onset_s - 1e-9 else sim.settings) for b in blocks]
    return {p: np.concatenate([m.accel[p] for m in ms]) for p in sim.points}


def _pattern_count(x, k, tolerance):
    """The displaced-sample pattern judged against the window's σ alone (the rule before the local σ),
    written out here: |r| > k·1.4826·MAD(r), both neighbours within ±tolerance·|r| of −r/2, every |r|
    2 … 6 samples away below a third."""
    r = np.zeros_like(x)
    r[1:-1] = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    a = np.abs(r)
    sigma = 1.4826 * np.median(np.abs(r - np.median(r)))
    n = 0
    for i in np.flatnonzero(a > k * sigma):
        if 7 <= i < x.size - 7 and abs(r[i - 1] + r[i] / 2) <= tolerance * a[i] and \
                abs(r[i + 1] + r[i] / 2) <= tolerance * a[i] and max(a[i - 6:i - 1].max(), a[i + 2:i + 7].max()) <= a[i] / 3:
            n += 1
    return n


def test_noise_switched_on_within_the_window_is_not_spikes(fe_records):
    """Loose-mount noise (extra_noise_m_s2 1.0) switched on half-way through the window: its loud half
    has thousands of > 12 window-σ outliers of r, and Gaussian noise puts some of them into the
    displaced-sample pattern by chance (counted here against the window's σ, as the rule did before
    the local σ: ≥ 2 in some windows, enough for a finding that withheld the bands). Against the
    noise around them they are ordinary: no spikes. The chain's 200 m/s² spikes on top of the same
    noise are all still counted."""
    cfg, recs = fe_records
    sim, blocks = recs['healthy']
    chance = 0
    for seed in range(100, 112):
        x = _measured_from(cfg, sim, blocks, seed, 1.5, **{'sensor.bearing_left.extra_noise_m_s2': 1.0})['bearing_left']
        for end in (2 * N, 2 * N + N // 4):            # windows 1.0-2.0 s and 1.25-2.25 s: half noisy
            w = x[end - N:end].T
            chance = max(chance, max(_pattern_count(w[axis], ST.spike_k, ST.spike_neighbour_tolerance) for axis in range(3)))
            assert all(spike_count(w[axis], ST.spike_k, ST.spike_neighbour_tolerance) == 0 for axis in range(3))
            assert 'spikes' not in window_findings(w, FS, ST)
    assert chance >= ST.spike_count
    fault = {'sensor.bearing_left.extra_noise_m_s2': 1.0, 'sensor.bearing_left.spike_rate_hz': 10.0,
             'sensor.bearing_left.spike_amplitude_m_s2': 200.0}
    noisy = _measured_from(cfg, sim, blocks, 5, 1.5, **{'sensor.bearing_left.extra_noise_m_s2': 1.0})['bearing_left']
    spiked = _measured_from(cfg, sim, blocks, 5, 1.5, **fault)['bearing_left']
    injected = np.flatnonzero(np.abs(spiked[:, 0] - noisy[:, 0]) > 1.0)
    assert injected.size >= 5
    w = spiked[2 * N - N:2 * N].T
    inside = injected[(injected >= N + 7) & (injected < 2 * N - 7)]
    isolated = inside[(np.abs(inside[:, None] - injected[None, :]) <= 7).sum(axis=1) == 1]
    assert isolated.size >= 3
    assert all(spike_count(w[axis], ST.spike_k) == isolated.size for axis in range(3))


def test_spike_count_is_the_rule_in_any_order_of_its_conditions():
    """spike_count tests its conditions cheapest first (the pattern, the local σ, then the window's σ);
    the count is the rule written in its documented order: the window-σ outliers of
    second_difference_outliers, then the displaced-sample pattern, then the local σ."""
    from loco_vib.monitor.sensor_check import displaced_sample, local_sigma, second_difference_outliers
    rng = np.random.default_rng(11)
    for seed in range(6):
        x = _vibration(seed) * rng.uniform(0.5, 5.0)
        at = rng.choice(np.arange(20, N - 20), size=seed * 3, replace=False)
        x[at] += rng.choice([-1.0, 1.0], at.size) * rng.uniform(0.05, 30.0, at.size)   # some below 12 σ
        r, sigma, cand = second_difference_outliers(x, ST.spike_k)
        want = sum(1 for i in cand if displaced_sample(r, i) and abs(r[i]) > ST.spike_k * local_sigma(r, i, 100))
        assert spike_count(x, ST.spike_k) == want
