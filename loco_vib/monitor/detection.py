"""Calibrated detection statistics, persistence (k of n windows) and band states.

All per-bin statistics are normalised powers z = |X|²/floor, exponential with unit mean under the
null hypothesis (noise only). Several lines of a band are combined:

* search windows (slip tolerance) → the maximum of z over the n_h bins of each window; the band
  statistic is S = Σ_h max_h. Its null law is the convolution of the laws of the maxima
  (CDF (1 − e^{−x})^{n_h}), computed numerically; the threshold T solves P(S > T) = P_fa, so the
  per-band, per-window false-alarm probability is P_fa whatever the number of bins searched.
* exact lines (shaft-locked, no slip) → S = Σ z ~ Gamma(n, 1).
* coherent comb against the surrounding bins → F-test.
"""
import math
from collections import deque
from functools import lru_cache

import numpy as np
from scipy import stats

STATES = ('ok', 'warn', 'alarm')


@lru_cache(maxsize=4096)
def _max_sum_threshold(ns, pfa):
    ns = tuple(int(n) for n in ns if n > 0)
    if not ns:
        return float('inf')
    if len(ns) == 1:
        n = ns[0]
        # P(max > T) = 1 - (1 - e^-T)^n = pfa
        return float(-math.log(-math.expm1(math.log1p(-pfa) / n)))
    # grid wide enough for the tail: the sum of maxima is below H·(ln n_max + 30)
    xmax = len(ns) * (math.log(max(ns)) + 2.0) - math.log(pfa) + 25.0
    dx = 0.01
    x = np.arange(0.0, xmax, dx)
    pdf = None
    for n in ns:
        # pdf of the maximum of n exponentials, as probability masses on the grid
        cdf = -np.expm1(n * np.log(-np.expm1(-np.maximum(x, 1e-300))))
        cdf = np.where(x > 0, 1.0 - cdf, 0.0)
        mass = np.diff(np.concatenate(([0.0], cdf)))
        mass = np.clip(mass, 0.0, None)
        if pdf is None:
            pdf = mass
        else:
            m = pdf.size + mass.size - 1
            nf = 1 << (m - 1).bit_length()
            pdf = np.fft.irfft(np.fft.rfft(pdf, nf) * np.fft.rfft(mass, nf), nf)[:x.size]
            pdf = np.clip(pdf, 0.0, None)
    sf = 1.0 - np.cumsum(pdf)
    sf = np.maximum(sf, 0.0)
    i = int(np.searchsorted(-sf, -pfa))
    if i >= x.size:
        return float(x[-1])
    if i == 0:
        return float(x[0])
    # linear interpolation of the survival function between grid points
    s0, s1 = sf[i - 1], sf[i]
    frac = (s0 - pfa) / (s0 - s1) if s0 > s1 else 0.0
    return float(x[i - 1] + frac * dx)


def max_sum_threshold(ns, pfa):
    """Threshold for S = Σ_h max over n_h iid Exp(1) bins such that P(S > T) = pfa."""
    return _max_sum_threshold(tuple(sorted(int(n) for n in ns)), float(pfa))


@lru_cache(maxsize=4096)
def gamma_threshold(n, pfa):
    """Threshold for the sum of n iid Exp(1): Gamma(n, 1) survival = pfa."""
    return float(stats.gamma.isf(pfa, n))


@lru_cache(maxsize=4096)
def f_threshold(n_num, n_den, pfa):
    """Threshold on mean(num)/mean(den) for n_num and n_den iid exponentials (F(2n_num, 2n_den))."""
    return float(stats.f.isf(pfa, 2 * int(n_num), 2 * int(n_den)))


@lru_cache(maxsize=4096)
def trimmed_f_threshold(n_num, n_den, pfa):
    """Threshold on mean(num without its largest value)/mean(den), n_num and n_den iid exponentials.

    By Rényi's representation the sum of the n − 1 smallest of n iid Exp(1) is Σ_{i=1}^{n−1}
    w_i X_i, w_i = (n − i)/(n − i + 1), X_i iid Exp(1); it is matched by a Gamma law of its mean
    μ = Σ w_i and variance Σ w_i² (shape k = μ²/Σ w_i²), so (sum/μ)/mean(den) ≈ F(2k, 2n_den)."""
    n = int(n_num)
    if n < 2:
        raise ValueError(f'trimmed_f_threshold needs n_num >= 2, got {n_num!r}')
    w = (n - np.arange(1, n)) / (n - np.arange(1, n) + 1.0)
    mu, k = float(w.sum()), float(w.sum() ** 2 / (w * w).sum())
    return float(mu / (n - 1) * stats.f.isf(pfa, 2 * k, 2 * int(n_den)))


def merge_windows(windows):
    """Merge overlapping integer bin windows [(lo, hi), ...] (inclusive); keeps the order of lows."""
    ws = sorted((int(a), int(b)) for a, b in windows if b >= a)
    out = []
    for a, b in ws:
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


class Persistence:
    """k-of-n persistence on a per-window raw severity (0 ok, 1 warn, 2 alarm)."""

    def __init__(self, k=3, n=5):
        if not (1 <= k <= n):
            raise ValueError(f'persistence needs 1 <= k <= n, got k={k}, n={n}')
        self.k, self.n = int(k), int(n)
        self.history = deque(maxlen=self.n)

    def push(self, severity):
        self.history.append(int(severity))
        return self.state

    @property
    def severity(self):
        h = list(self.history)
        if sum(1 for s in h if s >= 2) >= self.k:
            return 2
        if sum(1 for s in h if s >= 1) >= self.k:
            return 1
        return 0

    @property
    def state(self):
        return STATES[self.severity]

    def reset(self):
        self.history.clear()
