"""Spectral kurtosis of DFT bands, a constrained (fast-kurtogram-like) band selector, and the
calibrated impulsiveness test used for the bearing-resonance band.

For the analytic band signal y of a band of M order-spectrum bins (ideal filter, zero-padded so
the squared envelope e = |y|² is represented exactly),

    SK = <e²>/<e>² − 2 = 2·Σ_{k≥1} |SES(k)|² / SES(0)² − 1      (Antoni 2006; 0 for Gaussian noise)

Band selection follows the fast kurtogram idea (Antoni 2007): a dyadic/half-dyadic set of
bandwidths, each tiled with 50 %-overlapping bands, pick the (centre, bandwidth) of largest SK —
constrained to a plausible search range and a minimum bandwidth that keeps the fault harmonics.

Calibration: for a Gaussian band signal the delta method gives Var(SK) = 4·∫|ρ(τ)|⁴dτ / T
(ρ the normalised autocorrelation of the analytic band signal; = 8/(3M) for a flat band of M
bins). In bins: SK has mean 2Σ_{k≥1}F(k)/P² − 1 and variance 4[F(0)²/4 + 2Σ_{k≥1}F(k)²]/P⁴
(F the autocorrelation of the band's power spectrum, P the band power). SK is right-skewed with a
skewness of about 6 standard deviations (Monte Carlo over flat and peaked bands of 100–800 bins);
the threshold is the quantile of the shifted Gamma law with these three moments. Checked: the
false-alarm rate is within a factor 1.6 of the set value from 0.05 down to 1e-3.
"""
import math
from functools import lru_cache

import numpy as np
from scipy import fft as sfft
from scipy import stats

from loco_vib.monitor.envelope import ses


def band_sk(band_bins):
    """Spectral kurtosis of one band (see module doc)."""
    X = np.asarray(band_bins)
    n2 = sfft.next_fast_len(2 * X.size)
    y = sfft.ifft(X, n=n2)
    e = y.real ** 2 + y.imag ** 2
    m1 = e.mean()
    if m1 <= 0:
        return 0.0
    return float(np.mean(e * e) / (m1 * m1) - 2.0)


def batched_sk(X, starts, width, padded=False):
    """SK of the bands X[s:s+width] for every s in starts (one batched FFT).

    padded=False uses the critically sampled band signal (the usual filter-bank estimator, half
    the cost) — enough to rank bands."""
    starts = np.asarray(starts, dtype=np.intp)
    if starts.size == 0:
        return np.empty(0)
    idx = starts[:, None] + np.arange(width)[None, :]
    B = X[idx]
    n2 = sfft.next_fast_len(2 * width if padded else width)
    y = sfft.ifft(B, n=n2, axis=1)
    e = y.real ** 2 + y.imag ** 2
    m1 = e.mean(axis=1)
    m2 = np.mean(e * e, axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        sk = np.where(m1 > 0, m2 / (m1 * m1) - 2.0, 0.0)
    return sk


def quantized_bandwidth(bw_hz, base_hz=100.0):
    """Round a bandwidth up to base·2^(n/2) so the candidate grid stays put while the speed drifts."""
    n = math.ceil(2 * math.log2(max(bw_hz, base_hz) / base_hz) - 1e-9)
    return base_hz * 2 ** (n / 2)


@lru_cache(maxsize=256)
def candidate_grid(lo_hz, hi_hz, min_bandwidth_hz, levels=(1.0, 2 ** 0.5, 2.0, 2 ** 1.5, 4.0), overlap=0.5):
    """Candidate bands ((lo, hi), ...) in Hz: bandwidths min_bandwidth × levels, stepped by
    (1 − overlap)·B on a grid anchored at 0 Hz (so grids of different windows share their bands).
    Cached: the bandwidth is quantised (``quantized_bandwidth``), so a drive cycle asks for a few grids."""
    out = []
    for lev in levels:
        bw = min_bandwidth_hz * lev
        step = bw * (1 - overlap)
        k0 = int(math.ceil(lo_hz / step - 1e-9))
        k = k0
        while k * step + bw <= hi_hz + 1e-9:
            out.append((round(k * step, 6), round(k * step + bw, 6)))
            k += 1
    return tuple(out)


def sk_map(X, hz_per_bin, grid):
    """Spectral kurtosis of every candidate band of ``grid`` (Hz, a sequence of (lo, hi)) on the order
    spectrum X: {(lo, hi): sk}. The bands' bins: start round(lo / hz_per_bin), width
    round((hi − lo) / hz_per_bin); bands narrower than 8 bins or outside 1..X.size are left out."""
    edges = np.asarray(grid, dtype=float).reshape(-1, 2)
    j0 = np.rint(edges[:, 0] / hz_per_bin).astype(np.intp)
    w = np.rint((edges[:, 1] - edges[:, 0]) / hz_per_bin).astype(np.intp)
    ok = (j0 >= 1) & (w >= 8) & (j0 + w <= X.size)
    out = {}
    for width in dict.fromkeys(w[ok].tolist()):          # the widths in the grid's order
        sel = np.flatnonzero(ok & (w == width))
        sk = batched_sk(X, j0[sel], width)
        for i, v in zip(sel.tolist(), sk.tolist()):
            out[grid[i]] = v
    return out


def select_band(X, lo_bin, hi_bin, min_width_bins, levels=(1.0, 1.5, 2.0, 3.0, 4.0), overlap=0.5):
    """Best band (start_bin, width_bins, sk) in X[lo_bin:hi_bin] by maximum spectral kurtosis.

    Bandwidths min_width_bins × levels (those fitting in the range), bands stepped by
    (1 − overlap) × width. Returns None if even the narrowest band does not fit. (Used for one-off
    analyses; the streaming monitor selects from a lagged average of ``sk_map`` instead, so the band
    choice is independent of the data it is tested on.)
    """
    lo_bin = max(int(lo_bin), 1)
    hi_bin = min(int(hi_bin), X.size)
    best = None
    for lev in levels:
        w = int(round(min_width_bins * lev))
        if w < 8 or lo_bin + w > hi_bin:
            continue
        step = max(1, int(round(w * (1 - overlap))))
        starts = np.arange(lo_bin, hi_bin - w + 1, step)
        if starts[-1] != hi_bin - w:
            starts = np.append(starts, hi_bin - w)
        sk = batched_sk(X, starts, w)
        i = int(np.argmax(sk))
        if best is None or sk[i] > best[2]:
            best = (int(starts[i]), w, float(sk[i]))
    return best


def sk_test(band_bins, false_alarm_probability):
    """Impulsiveness test of one band: (sk, sk_threshold).

    Threshold from the moment-matched Gamma law of Q = Σ_k |SES(k)|² under random phases.
    """
    S, F, _ = ses(band_bins)
    P = float(S[0].real)
    if P <= 0 or S.size < 8:
        return 0.0, float('inf')
    Q = float(np.sum(S[1:].real ** 2 + S[1:].imag ** 2))
    Fs = F[1:]
    # mean of SK given the magnitudes (random phases), and its variance: Var(SK) = 4·∫|ρ(τ)|⁴dτ / T
    # for a Gaussian band signal (delta method), i.e. in bins 4·[F(0)²/4 + 2·Σ_{k≥1}F(k)²]/P⁴
    # (the k = 0 term from F(0)/2 since E|X|⁴ = 2·E²|X|²)
    mean = 2.0 * float(np.sum(Fs)) / (P * P) - 1.0
    sd = 2.0 * math.sqrt(0.25 * float(F[0]) ** 2 + 2.0 * float(np.sum(Fs * Fs))) / (P * P)
    # the SK estimator is right-skewed: skewness ≈ SK_SKEW_PER_SD·sd (Monte Carlo, flat and peaked
    # bands of 100–800 bins); tail from the shifted Gamma law with these three moments
    skew = SK_SKEW_PER_SD * sd
    a = 4.0 / (skew * skew)
    theta = sd / math.sqrt(a)
    thr = mean - a * theta + theta * gamma_isf(false_alarm_probability, a)
    sk = 2.0 * Q / (P * P) - 1.0
    return sk, thr


SK_SKEW_PER_SD = 6.0


@lru_cache(maxsize=64)
def _norm_isf(p):
    return float(stats.norm.isf(p))


def gamma_isf(p, shape):
    """Upper p-quantile of Gamma(shape, 1): Wilson–Hilferty for large shapes, exact otherwise."""
    if shape < 50:
        return float(stats.gamma.isf(p, shape))
    z = _norm_isf(p)
    c = 1.0 / (9.0 * shape)
    return shape * (1.0 - c + z * math.sqrt(c)) ** 3


def sk_null_mean(M):
    """Expected SK of M flat random-phase bins (a small negative bias, −1/M)."""
    return -1.0 / M if M > 0 else 0.0


