"""The cross-point rules' spectra (``loco_vib.monitor.welch``) against scipy.signal's own estimators
(stft, csd, coherence: the independent definitions), and the restricted computations of the
transfer and polarity rules (only the cells a reference can judge) against the full ones."""
import numpy as np
import pytest
from scipy import signal

from loco_vib.monitor.polarity import coherent_phasors, point_agreement
from loco_vib.monitor.transfer_check import transfer_spectra
from loco_vib.monitor.welch import cross_spectral_matrix, segment_spectra

FS = 20000.0
N = 20000


def _channels(seed, c=6, n=N):
    """c channels sharing one filtered source (coherent below 2 kHz) plus their own noise, with DC."""
    rng = np.random.default_rng(seed)
    src = signal.sosfilt(signal.butter(4, 2000.0, fs=FS, output='sos'), rng.standard_normal(n))
    mix = np.array([np.convolve(src, rng.standard_normal(8), 'same') for _ in range(c)])
    return mix + 0.05 * rng.standard_normal((c, n)) + rng.uniform(-3, 3, (c, 1))


@pytest.mark.parametrize('nperseg', [256, 1024, 2048])
def test_segment_spectra_are_scipys_stft(nperseg):
    x = _channels(1).reshape(2, 3, N)
    f, z = segment_spectra(x, FS, nperseg)
    ff, _, zz = signal.stft(x, FS, window='hann', nperseg=nperseg, noverlap=nperseg // 2, detrend='constant',
                            boundary=None, padded=False)
    np.testing.assert_array_equal(f, ff)
    assert z.shape == np.swapaxes(zz, -1, -2).shape
    np.testing.assert_allclose(z, np.swapaxes(zz, -1, -2), rtol=1e-12, atol=1e-12 * np.abs(zz).max())


def test_cross_spectral_matrix_is_scipys_csd_and_coherence():
    x = _channels(2)
    nperseg = 1024
    f, s = cross_spectral_matrix(x, FS, nperseg)
    for c, d in ((0, 1), (2, 5), (4, 4)):
        ff, pcd = signal.csd(x[c], x[d], FS, window='hann', nperseg=nperseg, noverlap=nperseg // 2)
        np.testing.assert_allclose(f, ff)
        ratio = s[1:-1, c, d] / pcd[1:-1]          # one constant factor (csd doubles all but DC and Nyquist)
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
        _, coh = signal.coherence(x[c], x[d], FS, window='hann', nperseg=nperseg, noverlap=nperseg // 2)
        g2 = np.abs(s[:, c, d]) ** 2 / (s[:, c, c].real * s[:, d, d].real)
        np.testing.assert_allclose(g2, coh, rtol=1e-9, atol=1e-12)
    bins = np.array([3, 40, 41, 400])
    fb, sb = cross_spectral_matrix(x, FS, nperseg, bins, chunk=2)
    np.testing.assert_array_equal(fb, f[bins])
    np.testing.assert_allclose(sb, s[bins], rtol=1e-13, atol=1e-13 * np.abs(s).max())


def test_transfer_spectra_on_given_cells_equal_the_full_ones_there():
    x = _channels(3, c=12)
    windows = {p: x[3 * i:3 * i + 3] for i, p in enumerate('abcd')}
    names, pairs, T, coherence, f = transfer_spectra(windows, FS)
    cells = np.zeros((3, f.size), bool)
    cells[0, 10:60] = cells[2, [5, 300, 512]] = True
    names2, pairs2, T2, c2, f2 = transfer_spectra(windows, FS, cells=cells)
    assert (names2, pairs2) == (names, pairs) and np.array_equal(f2, f)
    np.testing.assert_allclose(T2[:, cells], T[:, cells], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c2[:, cells], coherence[:, cells], rtol=1e-12, atol=1e-12)
    assert np.all(np.isnan(T2[:, ~cells])) and np.all(c2[:, ~cells] == 0)
    assert np.count_nonzero(coherence[:, cells] >= 0.9) > 0      # coherent cells among those computed


def test_polarity_phasors_where_judged_equal_the_dense_ones_and_agree_alike():
    x = _channels(4, c=12)
    band = (20.0, 5000.0)
    dense, f = coherent_phasors(x, FS, band, 0.8)
    rng = np.random.default_rng(5)
    judged = rng.random(dense.shape) < 0.2
    sparse, f2 = coherent_phasors(x, FS, band, 0.8, judged=judged)
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_allclose(sparse[judged], dense[judged], rtol=1e-13, atol=1e-13)
    assert np.all(sparse[~judged] == 0) and np.count_nonzero(sparse) > 100
    ref = np.where(judged, dense, 0)
    agreement, bins = point_agreement(sparse, ref, 4)
    for i, q in ((0, 1), (5, 3), (11, 0)):
        u, r = dense[i, 3 * q:3 * q + 3], ref[i, 3 * q:3 * q + 3]
        both = (u != 0) & (r != 0)
        assert bins[i, q] == np.count_nonzero(both)
        assert agreement[i, q] == pytest.approx(np.mean(np.real(u[both] * np.conj(r[both]))), rel=1e-12)
