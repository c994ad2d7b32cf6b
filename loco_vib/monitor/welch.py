"""Welch's segment spectra, once per channel, for the cross-point rules that need cross-spectra of
many channel pairs (``transfer_check``: the transmissibility of each pair of points; ``polarity``: the
cross-spectral phase of every pair of axes). scipy.signal.welch and csd would transform each channel
once per pair it is in; these are the same segments (what they average), transformed once, and the
cross-spectral matrix of all channels is one batched matrix product over the segments.

Why not scipy.signal.stft itself: it gives the same numbers (bit for bit in a probe; test_monitor_welch checks them to 1e-12)
at 2.5 times the CPU for a window set of 4 points × 3 axes × 1 s at 20 kHz (5.1 against 2.0 ms, load
3-5), its detrend and window passes each allocating a new copy of every segment; here the segments are
views of the input (numpy's sliding_window_view), de-meaned into one array that is windowed in place and
transformed by scipy.fft.rfft over it.
"""
from functools import lru_cache

import numpy as np
from scipy import fft as sfft
from scipy import signal


@lru_cache(maxsize=8)
def _hann(nperseg):
    """(periodic Hann window (nperseg,), stft's scale 1/Σw): scipy.signal.stft's window='hann'."""
    win = signal.get_window('hann', nperseg)
    win.setflags(write=False)
    return win, float(np.sqrt(1.0 / win.sum() ** 2))


def segment_spectra(x, fs, nperseg):
    """x (..., n) m/s² at fs Hz → (f (F,) Hz, z (..., K, F) complex, m/s²): the short-time spectra of
    Welch's segments (periodic Hann, ``nperseg`` samples, 50 % overlap, each segment's mean removed, no
    padding; K = (n − nperseg) // (nperseg // 2) + 1 segments, F = nperseg // 2 + 1 bins), scaled as
    scipy.signal.stft scales them (its z, with the segment and frequency axes swapped). Their products
    averaged over K are welch's and csd's spectra up to one constant factor (which cancels in a
    coherence, a transmissibility and a phase)."""
    x = np.asarray(x, dtype=float)
    win, scale = _hann(nperseg)
    seg = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=-1)[..., ::nperseg - nperseg // 2, :]
    seg = seg - seg.mean(axis=-1, keepdims=True)        # the one copy: (..., K, nperseg)
    seg *= win
    z = sfft.rfft(seg, axis=-1, overwrite_x=True)
    z *= scale
    return sfft.rfftfreq(nperseg, 1.0 / fs), z


def cross_spectral_matrix(x, fs, nperseg, bins=slice(None), chunk=4):
    """The Welch cross-spectra of every pair of channels x (C, n) m/s² at fs Hz (``segment_spectra``'s
    segments): (f (nb,) Hz, S (nb, C, C) complex) at the frequency bins ``bins`` (a slice or indices
    into the nperseg // 2 + 1 bins), S[f, c, d] = mean over the segments of conj(z_c)·z_d:
    scipy.signal.csd(x_c, x_d)'s estimate up to ``segment_spectra``'s constant factor (S[f, c, c] the
    auto-spectra, real). One batched matrix product per bin (C × K by K × C) instead of a product per
    channel pair. The channels are transformed ``chunk`` at a time: a window set's segments at once
    (3.7 MB for 12 channels of 1 s at 20 kHz) cost twice the CPU in fresh memory."""
    x = np.asarray(x, dtype=float)
    zf = None
    for c0 in range(0, x.shape[0], chunk):
        f, z = segment_spectra(x[c0:c0 + chunk], fs, nperseg)                    # (c, K, F)
        band = z[..., bins]
        if zf is None:
            zf = np.empty((band.shape[-1], x.shape[0], band.shape[-2]), dtype=complex)   # (nb, C, K)
        zf[:, c0:c0 + chunk] = np.moveaxis(band, -1, 0)
    s = np.matmul(zf.conj(), np.swapaxes(zf, -1, -2))
    s /= zf.shape[-1]
    return f[bins], s
