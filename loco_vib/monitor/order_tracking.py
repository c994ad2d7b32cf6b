"""Computed order tracking: shaft angle from speed (or angle) samples, and angular resampling.

The axle angle θ(t) is built at every acceleration sample time, either from measured angle samples
(cubic Hermite through angle and speed when both are given) or by integrating the speed
(trapezoid on the linearly interpolated speed). The window is then resampled at a fixed number of
samples per axle revolution (``samples_per_rev``) with windowed-sinc interpolation, over a
whole number of revolutions ending at the newest sample, so shaft-synchronous lines fall exactly on
DFT bins (Fyfe & Munck 1997; Randall & Antoni 2011 step 1).
"""
import math

import numpy as np
from scipy import fft as sfft


def _as_sorted_samples(t, *arrays):
    t = np.asarray(t, dtype=float).ravel()
    arrays = [None if a is None else np.asarray(a, dtype=float).ravel() for a in arrays]
    for a in arrays:
        if a is not None and a.shape != t.shape:
            raise ValueError(f'speed samples: {a.shape[0]} values for {t.shape[0]} times')
    if t.size == 0:
        raise ValueError('speed samples: no samples')
    if not np.all(np.isfinite(t)):
        raise ValueError('speed samples: non-finite time stamps')
    order = np.argsort(t, kind='stable')
    t = t[order]
    arrays = [None if a is None else a[order] for a in arrays]
    keep = np.ones(t.size, bool)
    keep[1:] = np.diff(t) > 0
    return (t[keep],) + tuple(None if a is None else a[keep] for a in arrays)


def axle_angle_at(t, speed_t, axle_rad_s, axle_angle_rad=None, smooth=True, margin_s=0.5):
    """Axle angle (rad, unwrapped, arbitrary origin) at the sample times ``t``.

    speed_t: times of the speed samples (same clock as ``t``); axle_rad_s: axle speed samples;
    axle_angle_rad: optional measured (unwrapped or wrapped) angle samples.

    smooth=True (default): the angle over the window is a least-squares cubic in time through the
    angle samples within ``margin_s`` of the window (or the integral of a quadratic fitted to the
    speed samples). Shaft speed and angle samples taken from a vibrating drivetrain carry torsional
    vibration far above their sampling rate; interpolating them literally puts that aliased jitter
    into the resampling (a 3 kHz line is phase-modulated by 275× the angle error). A train's speed
    changes smoothly over a window, so the low-order fit is the better angle. With fewer samples than
    the fit needs: cubic Hermite through angle and speed, else the trapezoid integral of the linearly
    interpolated speed (speed held constant outside the samples).
    """
    t = np.asarray(t, dtype=float)
    ts, w, ang = _as_sorted_samples(speed_t, axle_rad_s, axle_angle_rad)
    if not np.all(np.isfinite(w)):
        raise ValueError('speed samples: non-finite axle speed')
    have_ang = ang is not None and ts.size >= 2 and np.all(np.isfinite(ang))
    if have_ang:
        ang = np.unwrap(ang)
        dang = np.diff(ang)
        dpred = 0.5 * (w[1:] + w[:-1]) * np.diff(ts)
        if not np.allclose(dang, dpred, rtol=0.05, atol=1e-3 + 0.05 * np.abs(dpred).max()):
            have_ang = False            # the angle does not advance like the speed says: trust the speed
    if smooth:
        sel = (ts >= t[0] - margin_s) & (ts <= t[-1] + margin_s)
        tc = 0.5 * (t[0] + t[-1])
        scale = max(0.5 * (t[-1] - t[0]) + margin_s, 1e-6)
        if have_ang and np.count_nonzero(sel) >= 8:
            u = (ts[sel] - tc) / scale
            deg = 3 if np.count_nonzero(sel) >= 12 else 2
            c = np.polynomial.polynomial.polyfit(u, ang[sel], deg)
            return np.polynomial.polynomial.polyval((t - tc) / scale, c)
        if np.count_nonzero(sel) >= 6:
            u = (ts[sel] - tc) / scale
            c = np.polynomial.polynomial.polyfit(u, w[sel], 2)
            ci = np.polynomial.polynomial.polyint(c) * scale
            return np.polynomial.polynomial.polyval((t - tc) / scale, ci)
    if have_ang and ts[0] <= t[0] and ts[-1] >= t[-1]:
        from scipy.interpolate import CubicHermiteSpline
        return CubicHermiteSpline(ts, ang, w)(t)
    wt = np.interp(t, ts, w)
    theta = np.empty_like(wt)
    theta[0] = 0.0
    np.cumsum(0.5 * (wt[1:] + wt[:-1]) * np.diff(t), out=theta[1:])
    return theta


_SMOOTH_CACHE = {}


def _is_smooth(n):
    for p in (2, 3, 5):
        while n % p == 0:
            n //= p
    return n == 1


def choose_samples_per_rev(sample_rate_hz, axle_hz_max, n_revs, multiple=1):
    """Samples per revolution so the resampled rate is >= the sample rate at the fastest speed in the
    window (no aliasing), a multiple of ``multiple`` and 5-smooth, so the FFT length n_revs·S has no
    prime factors beyond those of n_revs."""
    s_min = int(math.ceil(sample_rate_hz / axle_hz_max))
    s_min += (-s_min) % multiple
    key = (s_min, multiple)
    s = _SMOOTH_CACHE.get(key)
    if s is None:
        s = s_min
        while not _is_smooth(s):        # 5-smooth numbers are dense: a few % above s_min at most
            s += multiple
        _SMOOTH_CACHE[key] = s
    return s


_LANCZOS_A = 6
_PHASES = 1024
_TABLE = None


def _lanczos_table():
    global _TABLE
    if _TABLE is None:
        u = np.arange(_PHASES + 1) / _PHASES
        pos = np.arange(-_LANCZOS_A + 1, _LANCZOS_A + 1)[None, :] - u[:, None]
        w = np.sinc(pos) * np.sinc(pos / _LANCZOS_A)
        _TABLE = np.ascontiguousarray((w / w.sum(axis=1, keepdims=True)).T)     # (2a, phases+1)
    return _TABLE


def _lanczos(x, idx):
    """Windowed-sinc (Lanczos, a = 6, 12 taps, 1024-phase table) interpolation of uniformly sampled
    x (n,) at fractional indices idx. Flat to 0.4·fs: the interpolation-induced modulation of the
    noise variance (which would show up in envelope spectra) stays below 3 % there, against 24 % at
    0.3·fs for cubic convolution."""
    n = x.shape[0]
    table = _lanczos_table()
    i = np.floor(idx).astype(np.intp)
    ph = np.rint((idx - i) * _PHASES).astype(np.intp)
    a = _LANCZOS_A
    # pad so every tap index is valid (edge samples repeated)
    xp = np.concatenate((np.full(a, x[0]), x, np.full(a + 1, x[-1])))
    i = np.clip(i, -a, n) + a
    out = np.zeros(idx.shape[0])
    for k in range(2 * a):
        out += table[k][ph] * xp[i + (k - a + 1)]
    return out


def _keys_cubic(x, idx):
    """Cubic convolution (Keys, a = -0.5) interpolation of uniformly sampled x (n,) or (n, c) at
    fractional indices idx."""
    n = x.shape[0]
    i = np.floor(idx).astype(np.intp)
    u = idx - i
    u2 = u * u
    u3 = u2 * u
    w0 = -0.5 * u3 + u2 - 0.5 * u
    w1 = 1.5 * u3 - 2.5 * u2 + 1.0
    w2 = -1.5 * u3 + 2.0 * u2 + 0.5 * u
    w3 = 0.5 * u3 - 0.5 * u2
    im1 = np.clip(i - 1, 0, n - 1)
    i0 = np.clip(i, 0, n - 1)
    i1 = np.clip(i + 1, 0, n - 1)
    i2 = np.clip(i + 2, 0, n - 1)
    if x.ndim == 2:
        w0, w1, w2, w3 = (w[:, None] for w in (w0, w1, w2, w3))
    return w0 * x[im1] + w1 * x[i0] + w2 * x[i1] + w3 * x[i2]


def resample_to_angle(x, sample_rate_hz, theta, n_revs, samples_per_rev):
    """Resample x (uniform in time, (n,) or (n, c)) at uniform axle angle.

    theta: axle angle at each sample (rad, increasing). Returns (xr, t_r): xr of length
    n_revs·samples_per_rev covering the last n_revs revolutions of the window, and the times of the
    resampled points relative to the first input sample (s).
    """
    theta = np.asarray(theta, dtype=float)
    L = n_revs * samples_per_rev
    dtheta = 2 * math.pi / samples_per_rev
    th_end = theta[-1]
    th = th_end - dtheta * np.arange(L, 0, -1) + 0.5 * dtheta
    if th[0] < theta[0]:
        raise ValueError('window holds fewer shaft revolutions than requested')
    # theta is sampled at uniform time: fractional sample index of each angle
    idx = np.interp(th, theta, np.arange(theta.size, dtype=float))
    x = np.asarray(x, dtype=float)
    xr = _lanczos(x, idx) if x.ndim == 1 else _keys_cubic(x, idx)
    return xr, idx / sample_rate_hz


def revolutions(theta):
    return (theta[-1] - theta[0]) / (2 * math.pi)


def fast_len(n):
    return sfft.next_fast_len(int(n), real=True)
