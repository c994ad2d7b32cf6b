"""The sensor check's ``polarity`` rule: a sensor mounted upside down, judged across points by the
phase of the cross-spectra at frequencies where two points' axes are coherent.

Why cross-spectral phase, not a correlation: a sign flip leaves every single-channel statistic
unchanged, so only the relation between channels shows it, and it shows it at every frequency (the
cross-spectrum of a negated axis with any other channel turns by 180°). The broadband correlation
of two points (the former rule: vertical axes 20–2000 Hz, ``bench_sensors``) is a sum over
frequencies weighted by where the power sits, and the power moves with speed: a mesh line
sweeping across a mode turned the machine's own correlations within 1.7 % of speed, so that rule
could only be judged within ±0.5 % of a reference speed (missing every ramp). The phase of the
cross-spectrum at one frequency is, for the excitation the bins are coherent on, the phase of the
ratio of two transfer functions at that frequency: a property of the structure, not of the speed
(README "polarity by cross-spectral phase": against a reference learnt at any operating point,
including the first seconds of a ramp from 30 rpm, a healthy point kept an agreement of at least
+0.55 with the other points, a flipped one at most −0.62). A sign cannot be judged without a
reference: negating a channel leaves every product of correlations around a closed loop of
channels unchanged.

The rule, per point p and axis a (axial, lateral, vertical) of p: over the bins of
``polarity_band_hz`` where the window's coherence γ² between (p, a) and an axis of another point q
is ≥ ``polarity_coherence`` and the reference holds a phase there, the agreement
mean cos(φ_window − φ_reference); axis a is turned when the agreement is below
``polarity_agreement`` (−0.15) against EVERY other point with at least POLARITY_MIN_BINS such bins
(at least 2 of them, so ≥ 3 points). The limit (``bench.bench_polarity``, tuning seeds): the rule's
decisive number (an axis's largest agreement over the other points) was at least +0.26 on a healthy
axis (acceleration_run with another point flipped; +0.32 healthy; ≥ +0.61 on the FE records) and at
most −0.56 on a flipped one; −0.15 is midway. A point with a turned axis is a ``polarity`` finding naming the
axes: a triaxial accelerometer mounted upside down is rotated by 180° about a horizontal axis,
which negates two of its axes and keeps the third (the simulator's ``sign_flip``: about the axle,
lateral and vertical negated, axial kept); a single negated axis (a swapped wire) is found the
same way. Another point's flipped axes move the agreement of its pairs only, so the healthy points
keep theirs against the others and are not reported.

The reference: over the first ``reference_windows`` window sets with a motor speed (the learning
period of the other reference rules), per channel pair and frequency bin, the mean unit phasor of
the windows coherent there, kept where a majority of the reference windows were coherent and the
phases agree (mean phasor length ≥ POLARITY_CONSISTENCY). Not keyed on speed: the phase is the
structure's.
"""
import numpy as np

AXIS_NAMES = ('axial', 'lateral', 'vertical')
POLARITY_MIN_BINS = 5          # coherent bins a point pair needs to be judged
POLARITY_CONSISTENCY = 0.8     # reference bins kept where the learnt phases agree (mean phasor length, 1 = equal)
POLARITY_MIN_SEGMENTS = 8      # Welch segments per window: with fewer, γ² ≥ 0.8 happens by chance


def segment_length(fs, n):
    """Welch segment length (samples, a power of two) for a window of n samples at fs Hz: about
    0.1 s (≈ 10 Hz bins), shortened until the window holds ≥ POLARITY_MIN_SEGMENTS half-overlapping
    segments. Why: with K independent segments two unrelated channels reach γ² ≥ 0.8 with
    probability ≈ 0.2^(K−1) per bin (1e-12 at the 18 of a 1-s window at 20 kHz)."""
    nfft = 2 ** int(round(np.log2(fs / 10.0)))
    while nfft > 16 and (n - nfft) // (nfft // 2) + 1 < POLARITY_MIN_SEGMENTS:
        nfft //= 2
    return nfft


def coherent_phasors(x, fs, band_hz, coherence, judged=None):
    """x (C, n) channels (m/s²) at fs Hz → (C, C, nf) unit cross-spectral phasors S_cd/|S_cd| over the
    bins of band_hz (at most 0.45·fs), 0 where the coherence |S_cd|²/(S_cc·S_dd) is below
    ``coherence``; and the bins' frequencies (nf,) Hz. The estimate is scipy.signal.csd's (Welch,
    segment length ``segment_length``) from ``welch.cross_spectral_matrix``: one transform per channel
    instead of two per pair (66 pairs for 4 points × 3 axes) and one matrix product per bin
    (test_sensor_check_polarity checks it against scipy.signal.csd and coherence). ``judged`` (C, C,
    nf) bool: the phasors only there, 0 elsewhere (the entries a reference holds: ``point_agreement``
    reads no other); None: everywhere."""
    from loco_vib.monitor import welch
    x = np.asarray(x, dtype=float)
    nperseg = segment_length(fs, x.shape[1])
    f = np.fft.rfftfreq(nperseg, 1.0 / fs)
    keep = np.flatnonzero((f >= band_hz[0]) & (f <= min(band_hz[1], 0.45 * fs)))
    band = slice(keep[0], keep[-1] + 1) if keep.size else slice(0, 0)
    f, s = welch.cross_spectral_matrix(x, fs, nperseg, band)                  # (nf, C, C): csd(x_c, x_d)
    auto = np.diagonal(s, axis1=-2, axis2=-1).real                            # (nf, C)
    mag = np.abs(s)
    g2 = mag ** 2 / np.maximum(auto[:, :, None] * auto[:, None, :], 1e-300)
    if judged is not None:
        g2[~np.moveaxis(judged, -1, 0)] = -1.0                                # below any coherence limit
    return np.moveaxis(np.where(g2 >= coherence, s / np.maximum(mag, 1e-300), 0), 0, -1), f


def reference_phasors(phasors):
    """The reference of a list of ``coherent_phasors`` (each (C, C, nf)): per channel pair and bin the
    mean unit phasor of the windows coherent there, normalised to length 1 where more than half the
    windows were coherent and that mean's length is ≥ POLARITY_CONSISTENCY; 0 elsewhere."""
    p = np.asarray(phasors)
    count = np.count_nonzero(p, axis=0)
    mean = p.sum(axis=0) / np.maximum(count, 1)
    length = np.abs(mean)
    ok = (count > len(p) / 2) & (length >= POLARITY_CONSISTENCY)
    return np.where(ok, mean / np.maximum(length, 1e-300), 0)


def point_agreement(now, ref, points):
    """Agreement of every channel with each point's axes, for ``points`` points of 3 axes each (now and
    ref (3·points, 3·points, nf) from ``coherent_phasors`` / ``reference_phasors``): (agreement, bins),
    each (3·points, points): mean cos(φ_now − φ_ref) over the bins coherent in both (where either
    phasor is 0 the product is 0, so summing all bins sums the coherent ones), and their number;
    agreement nan without any."""
    c = 3 * points
    both = ((now != 0) & (ref != 0)).reshape(c, points, -1).sum(axis=-1)
    total = np.real(now * np.conj(ref)).reshape(c, points, -1).sum(axis=-1)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(both > 0, total / both, np.nan), both


class PolarityCheck:
    """The cross-point polarity rule (module docstring). Feed it the windows of all points that end at
    the same grid time; it learns the reference over the first ``reference_windows`` sets with a
    motor speed, then returns {point: detail} for points with a turned axis."""

    def __init__(self, settings, fs):
        self.settings = settings
        self.fs = fs
        self._learnt = []            # coherent_phasors of the reference window sets
        self._names = None
        self._reference = None
        self.last_agreement = {}     # {(point, axis): {other point: (agreement, bins)}} of the latest judged set

    def _phasors(self, windows, judged=None):
        x = np.concatenate([np.asarray(windows[p], dtype=float) for p in self._names])
        return coherent_phasors(x, self.fs, self.settings.polarity_band_hz, self.settings.polarity_coherence,
                                judged)[0]

    def check(self, windows, rpm):
        """windows: point -> (3, n) m/s² ending at the same time; rpm: motor speed (learning needs one).
        Returns {point: detail} (empty while learning, with fewer than 3 points, or for points other
        than the learnt ones)."""
        st = self.settings
        if len(windows) < 3 or not st.reference_windows:
            return {}
        if self._reference is None:
            if not (rpm and np.isfinite(rpm) and rpm > 0):
                return {}
            names = sorted(windows)
            if self._names not in (None, names):
                self._learnt = []
            self._names = names
            self._learnt.append(self._phasors(windows))
            if len(self._learnt) >= st.reference_windows:
                self._reference = reference_phasors(self._learnt)
                self._learnt = []
            return {}
        if sorted(windows) != self._names:
            return {}
        return self._judge(self._phasors(windows, judged=self._reference != 0))

    def _judge(self, now):
        st = self.settings
        names = self._names
        agreement, bins = point_agreement(now, self._reference, len(names))
        self.last_agreement = {(p, a): {q: (float(agreement[3 * ip + a, iq]), int(bins[3 * ip + a, iq]))
                                        for iq, q in enumerate(names) if iq != ip}
                               for ip, p in enumerate(names) for a in range(3)}
        out = {}
        for ip, p in enumerate(names):
            turned = []
            for a in range(3):
                judged = [s for s, n in self.last_agreement[(p, a)].values() if n >= POLARITY_MIN_BINS]
                if len(judged) >= 2 and max(judged) < st.polarity_agreement:
                    turned.append((a, max(judged)))
            if turned:
                axes = ' and '.join(AXIS_NAMES[a] for a, _ in turned)
                worst = max(s for _, s in turned)
                out[p] = (f'{axes} turned sign against the {len(names) - 1} other points (cross-spectral phase '
                          f'agreement at most {worst:+.2f} at the coherent frequencies; healthy +1)')
        return out
