"""Squared-envelope spectrum (SES) of a band of an order spectrum, and its random-phase noise floor.

Band selection by one-sided DFT bins (an ideal band-pass, shifted to DC; Randall 2015): for the
band bins X_j (j = 0..M-1) the squared-envelope spectrum is

    SES(k) = Σ_j X_{j+k} · conj(X_j)          k = 0..M-1   (α = k bins of the order spectrum)

computed with one zero-padded inverse FFT (analytic band signal y, e = |y|²) and one FFT of e.
SES(0) = Σ|X_j|² is the band power.

Noise floor. For stationary Gaussian noise the bins are independent with uniformly random
phases; conditional on the magnitudes, SES(k) is a sum of M-k terms with random phases, so
E|SES(k)|² = F(k) = Σ_j |X_{j+k}|²|X_j|² (the autocorrelation of the band's power spectrum) and
|SES(k)|²/F(k) is close to exponential with unit mean: z(k) = |SES(k)|²/F(k) is the per-bin
statistic, rescaled only where the data show a clear excess over the whole α range (a single
shock raises the whole SES; see ``normalized_ses``).
"""
import math

import numpy as np
from scipy import fft as sfft

LN2 = math.log(2.0)


def ses(band_bins, floor=None, oversample=1, clip=10.0):
    """(SES(k) complex for k = 0..M-1, F(k) for k = 0..M-1, analytic envelope e on the padded grid).

    floor: local noise power per bin (optional). The bin powers entering F are then clipped at
    ``clip`` × floor: for Gaussian noise this almost never acts (P(Exp(1) > 10) = 5e-5), so F stays
    the exact random-phase value; but strong discrete lines (a slip-free impact comb, which makes
    a handful of sharp lines) no longer "explain" their own SES line.
    oversample=2: SES and F at half-bin steps of α (index i ↔ α = i/2 bins; the DTFT of the
    de-meaned squared envelope), so a line between two bins is not lost to scalloping."""
    X = np.asarray(band_bins)
    M = X.size
    n2 = sfft.next_fast_len(2 * M)
    y = sfft.ifft(X, n=n2)
    e = (y.real * y.real + y.imag * y.imag)
    S = sfft.rfft(e)[:M] * n2
    p = X.real * X.real + X.imag * X.imag
    if floor is not None:
        p = np.minimum(p, clip * np.asarray(floor, dtype=float))
    Pp = sfft.rfft(p, n=n2)
    F = sfft.irfft(Pp.real * Pp.real + Pp.imag * Pp.imag, n=n2)[:M]
    if oversample == 2:
        S2 = sfft.rfft(e - e.mean(), n=2 * n2)[:2 * M] * n2
        S2[0] = S[0]
        S2[::2] = S
        F2 = np.interp(np.arange(2 * M) / 2.0, np.arange(M), F)
        return S2, F2, e
    return S, F, e


# The shock guard estimates the scale of r from its lower quartile: for Exp(1) the 25 % quantile is
# ln(4/3); a single shock lifts every bin, whereas a dense fault comb (cage-rate harmonics can
# occupy half of the bins) leaves the lower quartile alone. Relative standard error 2.0/√n for
# independent bins, widened ×1.25 because the bins of one SES share the band's magnitudes (Monte Carlo).
_GUARD_Q = 0.25
_GUARD_X = math.log(4.0 / 3.0)
_SE_FACTOR = 2.0 * 1.25


def median_scale(r):
    """Robust scale of an ~Exp(1) sample (lower quartile / ln(4/3)) and its relative standard error."""
    r = np.asarray(r, dtype=float)
    r = r[np.isfinite(r)]
    if r.size < 8:
        return 1.0, float('inf')
    return float(np.quantile(r, _GUARD_Q)) / _GUARD_X, _SE_FACTOR / math.sqrt(r.size)


def normalized_ses(S, F, k_lo, k_hi, local_block=128, n_sigma=4.0):
    """z(k) = |SES(k)|² / (c(k)·F(k)) for k in [k_lo, k_hi] (others NaN), and the global scale c.

    Under H0, |SES(k)|²/F(k) is Exp(1) exactly in expectation, so c = 1 and the test needs no
    estimated floor (an estimated floor would inflate the false-alarm rate in the far tail). Only
    when the robust (median) scale of the ratio, globally or over a block of ``local_block`` bins,
    exceeds 1 by more than ``n_sigma`` standard errors — a shock, strong non-stationarity — is the
    ratio rescaled by that estimate there (conservative).
    """
    M = S.size
    k_hi = min(k_hi, M - 1)
    z = np.full(M, np.nan)
    if k_hi <= k_lo:
        return z, 1.0
    ks = np.arange(k_lo, k_hi + 1)
    Fk = np.maximum(F[ks], 1e-300)
    r = (S[ks].real ** 2 + S[ks].imag ** 2) / Fk
    # the median of r is ln 2 only where many terms make SES(k) Gaussian: estimate the scale there
    cg, se = median_scale(r[ks <= M // 2])
    c = cg if cg > 1.0 + n_sigma * se else 1.0
    cl = np.full(r.size, c)
    n_loc = int(np.sum(ks <= M // 2))
    if n_loc >= 2 * local_block:
        nb = n_loc // local_block
        lm = np.quantile(r[:nb * local_block].reshape(nb, local_block), _GUARD_Q, axis=1) / _GUARD_X
        se_l = _SE_FACTOR / math.sqrt(local_block)
        centres = (np.arange(nb) + 0.5) * local_block
        lv = np.interp(np.arange(r.size), centres, lm)
        cl = np.where(lv > max(c, 1.0) * (1.0 + n_sigma * se_l), lv, c)
    z[ks] = r / cl
    return z, c


def modulation_index(S, F, k, c):
    """Squared-envelope modulation index at bin k after removing the expected noise contribution."""
    if S[0].real <= 0:
        return 0.0
    excess = max(float(S[k].real ** 2 + S[k].imag ** 2) - c * float(F[k]), 0.0)
    return 2.0 * math.sqrt(excess) / float(S[0].real)
