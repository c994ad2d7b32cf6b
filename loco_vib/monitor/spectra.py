"""Spectra, local noise floors and time-domain statistics."""
import math

import numpy as np
from scipy import fft as sfft
from scipy import signal

LN2 = math.log(2.0)


def time_stats(x):
    """RMS, peak, crest factor and kurtosis (Gaussian = 3) of the de-meaned signal x (n,)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {'rms': float('nan'), 'peak': float('nan'), 'crest_factor': float('nan'), 'kurtosis': float('nan')}
    mu = x.mean()
    d = x - mu
    d2 = d * d
    m2 = float(d2.sum()) / d.size
    rms = math.sqrt(m2)
    peak = float(max(x.max() - mu, mu - x.min()))
    if m2 > 0:
        kurt = float(np.sum(d2 * d2)) / d.size / (m2 * m2)
        crest = peak / rms
    else:
        kurt = float('nan')
        crest = float('nan')
    return {'rms': rms, 'peak': peak, 'crest_factor': crest, 'kurtosis': kurt}


def robust_floor(power, exclude=None, block=256):
    """Local noise floor (mean of an exponential variable) of a power spectrum, per bin.

    Median over blocks of ``block`` valid bins (those not in ``exclude``; 50 % overlap), divided by
    ln 2 (median of an exponential = ln 2 × its mean), linearly interpolated between block centres.
    Robust to the discrete lines it is meant to judge.
    """
    p = np.asarray(power, dtype=float)
    n = p.size
    pos = np.arange(n) if exclude is None else np.flatnonzero(~np.asarray(exclude, bool))
    vals = p[pos]
    m = vals.size
    if m < 8:
        pos_ = p[p > 0]
        return np.full(n, (np.median(pos_) / LN2) if pos_.size else 1.0)
    block = int(max(8, min(block, m)))
    hop = max(1, block // 2)
    starts = np.arange(0, m - block + 1, hop)
    if starts[-1] + block < m:
        starts = np.append(starts, m - block)
    idx = starts[:, None] + np.arange(block)[None, :]
    med = np.median(vals[idx], axis=1)
    centres = 0.5 * (pos[starts] + pos[starts + block - 1])
    good = med > 0
    if not np.any(good):
        return np.full(n, 1.0)
    return np.interp(np.arange(n), centres[good], med[good] / _exp_median(block))


def _exp_median(n):
    """Expected sample median of n iid Exp(1) (order statistics: E X_(k) = H_n − H_{n−k}); → ln 2."""
    h = np.concatenate(([0.0], np.cumsum(1.0 / np.arange(1, n + 1))))
    if n % 2:
        k = (n + 1) // 2
        return float(h[n] - h[n - k])
    k = n // 2
    return float(h[n] - 0.5 * (h[n - k] + h[n - k - 1]))


_HANN = {}


def amplitude_spectrum(x, sample_rate_hz, nperseg=None, max_points=None):
    """Welch-averaged amplitude spectrum (Hann, 50 % overlap, power averaged): a sinusoid of
    amplitude A reads A. Returns (freq_hz, amplitude). ``max_points``: decimate by max-hold."""
    x = np.asarray(x, dtype=float)
    if nperseg is None:
        nperseg = min(x.size, max(256, 1 << int(math.floor(math.log2(max(x.size // 4, 1))))))
    nperseg = int(min(nperseg, x.size))
    w = _HANN.get(nperseg)
    if w is None:
        w = _HANN[nperseg] = signal.get_window('hann', nperseg)
    hop = nperseg // 2
    nseg = 1 + (x.size - nperseg) // hop
    idx = np.arange(nseg)[:, None] * hop + np.arange(nperseg)[None, :]
    seg = x[idx]
    seg = (seg - seg.mean(axis=1, keepdims=True)) * w
    F = sfft.rfft(seg, axis=1)
    pw = np.mean(F.real ** 2 + F.imag ** 2, axis=0)
    amp = 2.0 * np.sqrt(pw) / w.sum()
    f = np.arange(amp.size) * sample_rate_hz / nperseg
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
