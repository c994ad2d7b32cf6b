"""Welch's segment spectra, once per channel, for the cross-point rules that need cross-spectra of
many channel pairs (``transfer_check``: the transmissibility of each pair of points; ``polarity``: the
cross-spectral phase of every pair of axes). scipy.signal.welch and csd would transform each channel
once per pair it is in; these are the same segments (what they average), transformed once."""
import numpy as np


def segment_spectra(x, fs, nperseg):
    """x (..., n) m/s² at fs Hz → (f (F,) Hz, z (..., F, K)): the short-time spectra of Welch's
    segments (periodic Hann, ``nperseg`` samples, 50 % overlap, each segment's mean removed, no
    padding; K = (n − nperseg) // (nperseg // 2) + 1), scipy.signal.stft's scaling. Their products
    averaged over K are welch's and csd's spectra up to one constant factor (which cancels in a
    coherence, a transmissibility and a phase)."""
    from scipy import signal
    f, _, z = signal.stft(np.asarray(x, dtype=float), fs, window='hann', nperseg=nperseg, noverlap=nperseg // 2,
                          detrend='constant', boundary=None, padded=False, axis=-1)
    return f, z
