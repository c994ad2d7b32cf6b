"""Detection statistics: thresholds against Monte Carlo and closed forms; SES and SK null laws;
order tracking and resampling against analytic signals; persistence."""
import math

import numpy as np
import pytest
from scipy import stats

from loco_vib.monitor import detection, envelope, kurtogram, order_tracking, spectra


def test_single_bin_threshold_closed_form():
    # max of n Exp(1): P(max > T) = 1 - (1 - e^-T)^n
    for n in (1, 4, 25):
        T = detection.max_sum_threshold([n], 1e-3)
        assert 1 - (1 - math.exp(-T)) ** n == pytest.approx(1e-3, rel=1e-9)


@pytest.mark.parametrize('ns', [(3, 3, 3), (2, 5, 9, 4)])
def test_sum_of_maxima_threshold_matches_monte_carlo(ns):
    rng = np.random.default_rng(7)
    n_mc = 400_000
    s = sum(rng.exponential(size=(n_mc, n)).max(axis=1) for n in ns)
    for pfa in (0.05, 2e-3):
        T = detection.max_sum_threshold(ns, pfa)
        rate = float(np.mean(s > T))
        sigma = math.sqrt(pfa * (1 - pfa) / n_mc)
        assert abs(rate - pfa) < 4 * sigma


def test_gamma_and_f_thresholds():
    assert stats.gamma.sf(detection.gamma_threshold(18, 1e-3), 18) == pytest.approx(1e-3)
    rng = np.random.default_rng(3)
    num = rng.exponential(size=(200_000, 30)).mean(axis=1)
    den = rng.exponential(size=(200_000, 400)).mean(axis=1)
    T = detection.f_threshold(30, 400, 0.01)
    assert np.mean(num / den > T) == pytest.approx(0.01, abs=4 * math.sqrt(0.01 / 200_000))


@pytest.mark.parametrize('n_num', [12, 150])
def test_trimmed_f_threshold_matches_monte_carlo(n_num):
    # mean of the n-1 smallest of n Exp(1), over the mean of 500 Exp(1): the wheel-flat statistic
    rng = np.random.default_rng(11)
    n_mc = 100_000
    num = np.sort(rng.exponential(size=(n_mc, n_num)), axis=1)[:, :-1].mean(axis=1)
    den = rng.exponential(size=(n_mc, 500)).mean(axis=1)
    for pfa in (0.05, 2e-3):
        T = detection.trimmed_f_threshold(n_num, 500, pfa)
        rate = float(np.mean(num / den > T))
        assert abs(rate - pfa) < 4 * math.sqrt(pfa * (1 - pfa) / n_mc) + 0.05 * pfa, (pfa, rate)
    with pytest.raises(ValueError, match='n_num >= 2'):
        detection.trimmed_f_threshold(1, 500, 0.01)


def test_merge_windows():
    assert detection.merge_windows([(5, 7), (1, 2), (7, 9), (12, 12)]) == [(1, 2), (5, 9), (12, 12)]


def test_persistence_k_of_n():
    p = detection.Persistence(3, 5)
    states = [p.push(s) for s in (1, 0, 1, 0, 0, 1, 2, 2, 2, 0, 0, 0)]
    assert states == ['ok', 'ok', 'ok', 'ok', 'ok', 'ok', 'warn', 'warn', 'alarm', 'alarm', 'alarm', 'ok']
    with pytest.raises(ValueError):
        detection.Persistence(4, 3)


def _cn(rng, shape):
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / math.sqrt(2)


def test_ses_matches_direct_sum_and_null_is_exponential():
    rng = np.random.default_rng(11)
    X = _cn(rng, 300) * np.sqrt(1 + np.hanning(300) * 4)        # coloured band
    S, F, _ = envelope.ses(X)
    for k in (0, 1, 17, 250):
        assert S[k] == pytest.approx(np.sum(X[k:] * np.conj(X[:X.size - k])), rel=1e-9)
        assert F[k] == pytest.approx(np.sum(np.abs(X[k:]) ** 2 * np.abs(X[:X.size - k]) ** 2), rel=1e-9)
    # many random bands: z = |SES|²/F is Exp(1) (mean 1, P(z > 6.9) = 1e-3)
    zs = []
    rescaled = 0
    for _ in range(600):
        X = _cn(rng, 400) * np.sqrt(1 + 3 * np.hanning(400))
        S, F, _ = envelope.ses(X)
        z, c = envelope.normalized_ses(S, F, 1, 300)
        rescaled += c != 1.0
        zs.append(z[1:301])
    assert rescaled <= 6          # the shock guard almost never fires on Gaussian noise
    zs = np.concatenate(zs)
    assert zs.mean() == pytest.approx(1.0, abs=0.02)
    assert np.mean(zs > 6.9078) == pytest.approx(1e-3, rel=0.35)


def test_ses_rescales_under_a_single_shock():
    rng = np.random.default_rng(2)
    M = 400
    X = _cn(rng, M) + 3.0 * np.exp(-2j * np.pi * np.arange(M) * 0.37)     # one big shock in the window
    S, F, _ = envelope.ses(X)
    z, c = envelope.normalized_ses(S, F, 1, 300)
    assert c > 2.0
    assert np.nanmean(z) < 2.0


def test_sk_test_false_alarm_rate_and_detection():
    rng = np.random.default_rng(5)
    pfa = 0.01
    M = 400
    shape = np.exp(-((np.arange(M) - M / 2) / (M / 6)) ** 2) + 0.1
    hits = 0
    n = 3000
    for _ in range(n):
        sk, thr = kurtogram.sk_test(_cn(rng, M) * np.sqrt(shape), pfa)
        hits += sk > thr
    assert 0.5 * pfa < hits / n < 2.0 * pfa
    # an impulse train in the band is impulsive: detected
    t = np.arange(M)
    X = _cn(rng, M) + sum(0.6 * np.exp(-2j * np.pi * t * t0) for t0 in (0.1, 0.35, 0.6, 0.85))
    sk, thr = kurtogram.sk_test(X, pfa)
    assert sk > thr


def test_kurtogram_finds_the_impulsive_band():
    rng = np.random.default_rng(8)
    X = _cn(rng, 8000)
    k = np.arange(3000, 3400)
    X[k] += sum(1.5 * np.exp(-2j * np.pi * k * t0) for t0 in np.arange(0.05, 1, 0.1))
    grid = kurtogram.candidate_grid(100, 7900, 400)
    m = kurtogram.sk_map(X, 1.0, grid)
    lo, hi = max(m, key=m.get)
    assert lo < 3200 < hi and hi - lo <= 800


def test_robust_floor_ignores_lines():
    rng = np.random.default_rng(4)
    level = np.linspace(1, 3, 5000)
    p = rng.exponential(size=5000) * level
    p[::50] *= 1e4                                   # strong lines
    f = spectra.robust_floor(p, block=256)
    assert np.median(f / level) == pytest.approx(1.0, abs=0.08)


def test_time_stats_of_a_sine():
    t = np.arange(20000) / 20000
    s = spectra.time_stats(3.0 + 2.0 * np.sin(2 * np.pi * 50 * t))
    assert s['rms'] == pytest.approx(2 / math.sqrt(2), rel=1e-6)
    assert s['peak'] == pytest.approx(2.0, rel=1e-6)
    assert s['crest_factor'] == pytest.approx(math.sqrt(2), rel=1e-6)
    assert s['kurtosis'] == pytest.approx(1.5, rel=1e-4)        # sine: E[x⁴]/σ⁴ = 3/2


def test_amplitude_spectrum_reads_amplitude():
    fs = 20000.0
    t = np.arange(20000) / fs
    f0 = 40 * fs / 4096                                        # on a bin
    f, a = spectra.amplitude_spectrum(1.7 * np.cos(2 * np.pi * f0 * t), fs, nperseg=4096)
    assert f[np.argmax(a)] == pytest.approx(f0)
    assert a.max() == pytest.approx(1.7, rel=1e-3)


def test_angle_from_speed_and_resampling_of_a_chirp():
    fs = 10000.0
    n = 20000
    t = np.arange(n) / fs
    w = 2 * np.pi * (8.0 + 3.0 * t)                          # axle speed ramps 8 → 14 Hz
    theta_true = 2 * np.pi * (8.0 * t + 1.5 * t ** 2)
    ts = np.arange(0, 2.0001, 0.01)
    # the origin of the angle is arbitrary: compare increments
    for smooth in (True, False):
        theta = order_tracking.axle_angle_at(t, ts, 2 * np.pi * (8.0 + 3.0 * ts), smooth=smooth)
        assert np.max(np.abs((theta - theta[0]) - theta_true)) < 1e-6
        # with angle samples (cubic fit or Hermite through angle and speed)
        theta2 = order_tracking.axle_angle_at(t, ts, 2 * np.pi * (8.0 + 3.0 * ts),
                                              2 * np.pi * (8.0 * ts + 1.5 * ts ** 2), smooth=smooth)
        assert np.max(np.abs((theta2 - theta2[0]) - theta_true)) < 1e-6
    # torsional jitter on the speed and angle samples (aliased far above their rate) is smoothed out
    rng = np.random.default_rng(1)
    noisy_w = 2 * np.pi * (8.0 + 3.0 * ts) * (1 + 0.01 * rng.standard_normal(ts.size))
    noisy_a = 2 * np.pi * (8.0 * ts + 1.5 * ts ** 2) + 1e-3 * rng.standard_normal(ts.size)
    th_s = order_tracking.axle_angle_at(t, ts, noisy_w, noisy_a, smooth=True)
    th_h = order_tracking.axle_angle_at(t, ts, noisy_w, noisy_a, smooth=False)
    err = lambda th: np.std(np.diff(th - theta_true))  # noqa: E731
    assert err(th_s) < 0.1 * err(th_h)
    _ = w
    # order 63 line in time (a chirp) becomes one bin in the angle domain
    x = np.cos(63 * theta_true)
    n_rev = int(order_tracking.revolutions(theta_true))
    S = order_tracking.choose_samples_per_rev(fs, 14.0, n_rev)
    xr, _ = order_tracking.resample_to_angle(x, fs, theta_true, n_rev, S)
    X = np.abs(np.fft.rfft(xr)) * 2 / xr.size
    assert np.argmax(X) == 63 * n_rev
    assert X[63 * n_rev] == pytest.approx(1.0, abs=0.01)
