"""Spectra, local noise floors and time-domain statistics."""
import math

import numpy as np
from scipy import signal

LN2 = math.log(2.0)


def time_stats(x):
    """RMS, peak, crest factor and kurtosis (Gaussian = 3) of the de-meaned signal x (n,)."""
    x = np.asarray(x, dtype=float)
    d = x - x.mean()
    m2 = float(np.mean(d * d))
    rms = math.sqrt(m2)
    peak = float(np.max(np.abs(d))) if d.size else 0.0
    if m2 > 0:
        kurt = float(np.mean(d ** 4) / (m2 * m2))
        crest = peak / rms
    else:
        kurt = float('nan')
        crest = float('nan')
    return {'rms': rms, 'peak': peak, 'crest_factor': crest, 'kurtosis': kurt}


def robust_floor(power, exclude=None, block=256, min_valid=16):
    """Local noise floor (mean of an exponential variable) of a power spectrum, per bin.

    Median over blocks of ``block`` bins (50 % overlap) of the bins not in ``exclude``, divided by
    ln 2 (median of an exponential = ln 2 × its mean), linearly interpolated between block centres.
    Robust to the discrete lines it is meant to judge.
    """
    p = np.asarray(power, dtype=float)
    n = p.size
    block = int(max(8, min(block, n)))
    hop = max(1, block // 2)
    starts = np.arange(0, max(1, n - block + 1), hop)
    if starts[-1] + block < n:
        starts = np.append(starts, n - block)
    idx = starts[:, None] + np.arange(block)[None, :]
    vals = p[idx]
    if exclude is not None:
        vals = np.where(np.asarray(exclude)[idx], np.nan, vals)
        valid = np.sum(~np.isnan(vals), axis=1)
        med = np.nanmedian(vals, axis=1) if np.all(valid > 0) else _safe_nanmedian(vals)
        med = np.where(valid >= min_valid, med, np.nan)
    else:
        med = np.median(vals, axis=1)
    centres = starts + 0.5 * (block - 1)
    good = np.isfinite(med) & (med > 0)
    if not np.any(good):
        pos = p[p > 0]
        return np.full(n, (np.median(pos) / LN2) if pos.size else 1.0)
    return np.interp(np.arange(n), centres[good], med[good] / LN2)


def _safe_nanmedian(vals):
    out = np.full(vals.shape[0], np.nan)
    for i, row in enumerate(vals):
        row = row[~np.isnan(row)]
        if row.size:
            out[i] = np.median(row)
    return out


def amplitude_spectrum(x, sample_rate_hz, nperseg=None, max_points=None):
    """Welch-averaged amplitude spectrum (Hann, 50 % overlap): a sinusoid of amplitude A reads A.

    Returns (freq_hz, amplitude). ``max_points``: decimate by max-hold so peaks survive.
    """
    x = np.asarray(x, dtype=float)
    if nperseg is None:
        nperseg = min(x.size, max(256, 1 << int(math.floor(math.log2(max(x.size // 4, 1))))))
    f, pxx = signal.welch(x, fs=sample_rate_hz, window='hann', nperseg=nperseg, scaling='spectrum',
                          detrend='constant')
    amp = np.sqrt(2.0 * pxx)
    if max_points:
        f, amp = max_hold(f, amp, max_points)
    return f, amp


def max_hold(f, y, max_points):
    """Reduce (f, y) to at most max_points by keeping the maximum of each group (peaks survive)."""
    n = y.size
    if n <= max_points:
        return f, y
    g = int(math.ceil(n / max_points))
    m = (n // g) * g
    yy = y[:m].reshape(-1, g)
    k = np.argmax(yy, axis=1)
    rows = np.arange(yy.shape[0])
    return f[:m].reshape(-1, g)[rows, k], yy[rows, k]
