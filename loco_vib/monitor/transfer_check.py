"""The sensor check's gain judged across points by frequency (transmissibility): alone where the
per-bin rule has no reference for the window's speed, and as the confirmation of that rule's
octave-band findings where it has one.

A window set is the windows of the axle's points that end at the same grid time. Per pair of points
(i, j) and axis, Welch's auto-spectra P_ii, P_jj and cross-spectrum P_ij give the coherence
γ² = |P_ij|² / (P_ii P_jj) and the log transmissibility T_ij(f) = 10·log10(P_ii(f) / P_jj(f)) dB:
the square of the geometric mean of the H1 (P_ij/P_jj) and H2 (P_ii/P_ji) estimates of the transfer
from j to i. Where the coherence is near 1 one source (or one fixed mix of sources) drives both
points at that frequency, and T_ij(f) is the ratio of the two points' transfer functions from it: a
property of the structure at that frequency, not of the speed that put excitation there. A
sensitivity error g on point i adds 20·log10 g to T_ij at every frequency for every j, and changes no
coherence (a scale is linear).

The rule (``TransferGainCheck``) learns the reference T_ij(f) and γ²(f) (medians) over the first
``reference_windows`` window sets with a speed (the same learning period as the per-bin reference),
and judges a later set on the (axis, frequency) cells coherent (γ² ≥ ``cross_gain_min_coherence``)
in both the reference and the window: per pair the median shift d_ij of T_ij against the reference
over those cells (``pair_shifts``; a pair needs ``cross_gain_min_cells`` of them). Point i is a gain
finding (``gain_verdicts``, ``one_point_moved``) when the median of its pairs' shifts, oriented
towards it, lies beyond ±``cross_gain_db``, every one of its pairs lies within
±CROSS_GAIN_PAIR_FRACTION of that median, the median |shift| of the pairs without it is at most
CROSS_GAIN_OTHERS_FRACTION of it (a gain on one point moves only its own pairs, all alike), and at
least ``cross_gain_min_agreement`` of its cells lie within ±CROSS_GAIN_CELL_TOLERANCE_DB of their
pair's shift. Only points whose per-bin rule had no reference for the window's speed
(``SensorCheck.unreferenced``) are reported this way; where the per-bin rule has a reference its
octave-band candidates are judged by the same conditions on the candidate's axis, the shift on the
octave factor's side and within ±CROSS_GAIN_CONFIRM_FRACTION of its dB in place of the
±``cross_gain_db`` (``gain_confirmations``). Why half: a pure gain carried the factor within
−0.13 … +0.67 dB (median +0.01 dB) on a healthy 3200 rpm bag (a factor 0.5 and 1.45 on
one point's samples, ``bench/bench_gain_evidence.py``), while on the false candidates of
rough_track_section (the octaves ×1.43–1.47 after a change of track) the transmissibility on that
axis had moved by −0.05 and +0.01 dB. Why every pair: on
outer_race_spall_growth (bench_scores, seed 11) the growing spall on bearing_left moved
bearing_right's pairs at 2400 rpm by −3.0 … −6.5 dB to bearing_left and wheel_left but −0.2 …
−0.6 dB to wheel_right (median −3.0 … −3.8 dB, the other pairs 1.0 … 1.9 dB): a gain ×0.65–0.71 to
the former rule in 15 windows; its largest pair deviation was 0.80–0.95 of the median, against at
most 0.30 for a gain 0.5 on bearing_left over acceleration_run (1.91 dB of 6.3; the healthy drift of
the pairs, which a gain does not change): 0.5 lies between (the same half as the other pairs').
The numbers behind the other limits (bench_sensors ``transfer``,
``transfer-drive``; README, "The sensor check away from one operating point"): a healthy point's
shift was at most 2.02 dB over acceleration_run (learnt at 3–79 rpm, judged up to 4500 rpm and
back) and 0.46 dB on the ramps, against 6.02 dB for a gain 0.5 or 2; the one mechanical fault that
moved a point beyond 3 dB (an inner-race spall on a ramp, +4.08 dB) had 37 % of its cells within
±3 dB of their pair's shift, healthy window sets at least 53 %: ``cross_gain_min_agreement`` 0.5.
"""
from itertools import combinations

import numpy as np

TRANSFER_NPERSEG = 1024          # Welch segment (samples): 19.5 Hz at 20 kHz, 38 segments (50 % overlap) in 1 s
CROSS_GAIN_OTHERS_FRACTION = 0.5  # the pairs without the point may move by at most this share of its shift
CROSS_GAIN_CELL_TOLERANCE_DB = 3.0  # a cell agrees with its pair's shift within this (the gain rule's ±3 dB)
CROSS_GAIN_PAIR_FRACTION = 0.5    # each of the point's pairs within ± this share of its shift (module docstring)
CROSS_GAIN_CONFIRM_FRACTION = 0.5  # an octave-band candidate's transmissibility within ± this share of its factor


def transfer_spectra(windows, fs, nperseg=TRANSFER_NPERSEG, cells=None):
    """The transmissibility quantities of one window set: ``windows`` {point: (3, n) m/s²} of equal
    length, fs Hz. Returns (points sorted, pairs [(i, j)] indices into points with i < j, T (pairs, 3,
    F) dB = 10·log10(P_ii / P_jj), coherence (pairs, 3, F) in [0, 1], f (F,) Hz). The spectra are
    Welch's (Hann, ``nperseg`` samples, 50 % overlap, de-meaned segments: what scipy.signal.welch and
    csd average), from one transform per channel and one matrix product per axis and frequency for
    every pair (``welch.cross_spectral_matrix``; welch and csd would transform each channel once per
    pair it is in, 4 × the FFTs for 4 points); the scaling cancels in T and the coherence.
    ``cells`` (3, F) bool: compute the pairs' spectra only on those (axis, frequency) cells (the
    others: T nan, coherence 0), e.g. where a reference was coherent (``pair_shifts`` judges no
    other cell); None: every cell."""
    from loco_vib.monitor.welch import cross_spectral_matrix
    names = sorted(windows)
    x = np.array([np.asarray(windows[p], dtype=float) for p in names])         # (P, 3, n)
    seg = min(nperseg, x.shape[-1])
    n_f = seg // 2 + 1
    f = np.fft.rfftfreq(seg, 1.0 / fs)
    pairs = list(combinations(range(len(names)), 2))
    T, coherence = np.full((len(pairs), 3, n_f), np.nan), np.zeros((len(pairs), 3, n_f))
    if not pairs:
        return names, pairs, T, coherence, f
    first, second = [i for i, _ in pairs], [j for _, j in pairs]
    for axis in range(3):
        bins = slice(None) if cells is None else np.flatnonzero(cells[axis])
        if cells is not None and not bins.size:
            continue
        _, s = cross_spectral_matrix(x[:, axis], fs, seg, bins)                 # (bins, P, P)
        pxx = np.maximum(np.diagonal(s, axis1=-2, axis2=-1).real.T, 1e-300)     # (P, bins)
        pi, pj = pxx[first], pxx[second]
        T[:, axis, bins] = 10.0 * np.log10(pi / pj)
        coherence[:, axis, bins] = np.clip(np.abs(s[:, first, second].T) ** 2 / (pi * pj), 0.0, 1.0)
    return names, pairs, T, coherence, f


def transfer_reference(sets):
    """The reference of the learnt window sets ``sets`` [(points, pairs, T, coherence, f)] (from
    ``transfer_spectra``, the same points in each): {(p, q): (T (3, F) dB, coherence (3, F))}, the
    median over the sets of each cell, p < q by name."""
    out = {}
    names, pairs = sets[0][0], sets[0][1]
    for k, (i, j) in enumerate(pairs):
        out[(names[i], names[j])] = (np.median([s[2][k] for s in sets], axis=0),
                                     np.median([s[3][k] for s in sets], axis=0))
    return out


def coherent_cells(reference, min_coherence):
    """(3, F) bool: the (axis, frequency) cells on which at least one pair of ``reference``
    (``transfer_reference``) has a coherence ≥ min_coherence; ``pair_shifts`` judges no other cell."""
    return np.any([c >= min_coherence for _t, c in reference.values()], axis=0)


def pair_shifts(spectra, reference, min_coherence, min_cells, tolerance_db=CROSS_GAIN_CELL_TOLERANCE_DB, axis=None):
    """How each pair's transmissibility moved against the reference: ``spectra`` one window set's
    ``transfer_spectra``, ``reference`` a ``transfer_reference``. The judged cells of a pair are the
    (axis, frequency) cells with coherence ≥ min_coherence in the reference AND in the window (a
    scale changes no coherence; a source added at one point, e.g. a bearing's impacts, lowers it where
    that source dominates); ``axis`` 0–2: that axis's cells only (one channel of each point). Returns
    {(p, q): (shift dB, judged cells, agreeing cells)}: the median over the judged cells of T − T_ref,
    for pairs with at least min_cells of them, and how many cells lie within ±tolerance_db of it (a
    gain moves every cell alike; a new source only where it dominates)."""
    names, pairs, T, coherence, _ = spectra
    out = {}
    for k, (i, j) in enumerate(pairs):
        key = (names[i], names[j])
        if key not in reference:
            continue
        ref_t, ref_c = reference[key]
        cells = (ref_c >= min_coherence) & (coherence[k] >= min_coherence)
        if axis is not None:
            cells = cells & (np.arange(3) == axis)[:, None]
        n = int(np.count_nonzero(cells))
        if n >= min_cells:
            delta = (T[k] - ref_t)[cells]
            shift = float(np.median(delta))
            out[key] = (shift, n, int(np.count_nonzero(np.abs(delta - shift) <= tolerance_db)))
    return out


def point_shifts(shifts):
    """Per point, from ``pair_shifts``: the median of its judged pairs' shifts oriented towards it (a
    gain g on point p adds 20·log10 g to every (p, q) and subtracts it from every (q, p)), the median
    |shift| of the judged pairs without it, the share of its pairs' judged cells that agree with their
    pair's shift, the number of its pairs, and the largest deviation of one of its pairs' shifts from
    that median: {point: (own dB, others dB or nan, agreeing share, pairs, pair deviation dB)}, for
    points in at least 2 judged pairs."""
    points = sorted({p for k in shifts for p in k})
    out = {}
    for p in points:
        mine = [(d if k[0] == p else -d, n, a) for k, (d, n, a) in shifts.items() if p in k]
        others = [abs(d) for k, (d, _, _) in shifts.items() if p not in k]
        if len(mine) >= 2:
            own = float(np.median([d for d, _, _ in mine]))
            out[p] = (own, float(np.median(others)) if others else float('nan'),
                      sum(a for _, _, a in mine) / sum(n for _, n, _ in mine), len(mine),
                      max(abs(d - own) for d, _, _ in mine))
    return out


def one_point_moved(v, settings, expected_db=None):
    """Whether a ``point_shifts`` entry v is one point's sensitivity: its own shift beyond
    ±``cross_gain_db`` (or, given ``expected_db``, the octave-band rule's factor in dB: on that side and
    within ±CROSS_GAIN_CONFIRM_FRACTION of it), EVERY one of its pairs within ±CROSS_GAIN_PAIR_FRACTION
    of that shift and the pairs without it at most CROSS_GAIN_OTHERS_FRACTION of it (a sensitivity
    moves its own pairs alike and no other; a change of the structure or of the sources moves several
    points, so the point's pairs by different amounts and the other pairs too), and at least
    ``cross_gain_min_agreement`` of its cells within ±CROSS_GAIN_CELL_TOLERANCE_DB of their pair's
    shift (a gain moves every frequency alike, a spall's impacts only the cells they dominate)."""
    own, others, agreeing, _n, deviation = v
    if expected_db is None:
        sized = abs(own) > settings.cross_gain_db
    else:
        sized = own * expected_db > 0 and abs(own - expected_db) <= CROSS_GAIN_CONFIRM_FRACTION * abs(expected_db)
    return (sized and deviation <= CROSS_GAIN_PAIR_FRACTION * abs(own)
            and not others > CROSS_GAIN_OTHERS_FRACTION * abs(own) and agreeing >= settings.cross_gain_min_agreement)


def gain_verdicts(shifts, settings):
    """The points of one window set's ``pair_shifts`` that are a gain finding (``one_point_moved``),
    with their ``point_shifts`` entry."""
    return {p: v for p, v in point_shifts(shifts).items() if one_point_moved(v, settings)}


def gain_confirmations(spectra, reference, candidates, settings):
    """The octave-band rule's gain candidates judged by the transmissibility of the same window set:
    ``candidates`` {point: {axis: (factor, spread dB, bands, detail)}} (``SensorCheck.gain_candidates``),
    ``spectra`` the set's ``transfer_spectra``, ``reference`` a ``transfer_reference``. A candidate is
    a finding when that axis's pairs (``pair_shifts`` on that axis alone; on every axis where fewer than
    2 of its pairs hold ``cross_gain_min_cells`` coherent cells on it) moved with the factor
    (``one_point_moved`` with expected_db = 20·log10 factor): a sensitivity scales the channel's
    transmissibility to every other point by exactly its factor; a machine that vibrates more
    broadband (a rough track, a growing fault) moves the source, not the transfer functions, so the
    transmissibility at coherent frequencies stays, or moves several points. Returns {point: detail}:
    the confirmed candidate's detail with the transmissibility's, or, where no pair can be judged on
    any axis, the detail alone (the octave-band rule decides); rejected candidates are absent."""
    st = settings
    shifts = {}

    def judged(axis):
        if axis not in shifts:
            shifts[axis] = point_shifts(pair_shifts(spectra, reference, st.cross_gain_min_coherence,
                                                    st.cross_gain_min_cells, axis=axis))
        return shifts[axis]

    out = {}
    for p, cands in candidates.items():
        unjudged = None
        for axis, (factor, _spread, _bands, detail) in sorted(cands.items()):
            v, where = judged(axis).get(p), 'that axis'
            if v is None:
                v, where = judged(None).get(p), 'all axes'
            if v is None:
                unjudged = unjudged or f'{detail}; transmissibility not judged (too few coherent frequencies)'
            elif one_point_moved(v, st, 20.0 * np.log10(factor)):
                out[p] = (f'{detail}; transmissibility to {v[3]} other points {v[0]:+.1f} dB on {where}, '
                          f'every pair within ±{v[4]:.1f} dB of it')
                break
        else:
            if unjudged:
                out[p] = unjudged
    return out


class TransferGainCheck:
    """The cross-point gain rule by frequency (module docstring). Feed it, per grid time, the points'
    SensorChecks and their windows ending then; it learns over the first ``reference_windows`` window
    sets with a speed and ≥ 3 usable points, then returns {point: detail} for the points the per-bin
    rule could not judge (``unreferenced``) whose transmissibility to the others moved by one factor.
    A point is usable when its check computed levels for the window (none when a withholding finding
    — spikes, dropout, flatline, clipping — was raised, or gain is not checked)."""

    def __init__(self, settings, fs):
        self.settings = settings
        self.fs = fs
        self._learnt = []            # transfer_spectra of the learnt window sets
        self._reference = None
        self._reference_cells = None  # (3, F): the cells some pair's reference is coherent on
        self._reference_points = set()  # the points of the learnt sets

    @property
    def learning(self):
        return self._reference is None

    def check(self, checks, windows, rpm):
        """checks {point: SensorCheck}, windows {point: (3, n) m/s²} ending at the same grid time,
        rpm: the motor speed. Returns {point: detail} (empty while learning): the transmissibility
        rule's findings on the unreferenced points, and the octave-band candidates it confirmed
        (``gain_confirmations``). Once learnt, the points of the reference are ``gain_cross_checked``
        (their octave-band gain is a candidate for this check); a set it cannot judge (fewer than 3
        usable points, no speed) leaves the candidates to the octave-band rule alone."""
        st = self.settings
        usable = {p: windows[p] for p in sorted(checks) if checks[p].last_levels is not None and p in windows}
        candidates = {p: checks[p].gain_candidates for p in usable if checks[p].gain_candidates}
        if len(usable) < 3 or not st.reference_windows or not (rpm and np.isfinite(rpm) and rpm > 0):
            return {p: next(iter(c.values()))[3] for p, c in sorted(candidates.items())}
        if self.learning:
            spectra = transfer_spectra(usable, self.fs)
            if self._learnt and spectra[0] != self._learnt[0][0]:
                return {}            # another set of points than the first learnt one: not learnt from
            self._learnt.append(spectra)
            if len(self._learnt) >= st.reference_windows:
                self._reference, self._learnt = transfer_reference(self._learnt), []
                self._reference_cells = coherent_cells(self._reference, st.cross_gain_min_coherence)
                self._reference_points = set(spectra[0])
                for p, chk in checks.items():
                    chk.gain_cross_checked = p in self._reference_points
            return {}
        for p, chk in checks.items():
            chk.gain_cross_checked = p in self._reference_points
        if not candidates and not any(checks[p].unreferenced for p in usable):
            return {}
        spectra = transfer_spectra(usable, self.fs, cells=self._reference_cells)
        out = gain_confirmations(spectra, self._reference, candidates, st) if candidates else {}
        if not any(checks[p].unreferenced for p in usable):
            return out
        shifts = pair_shifts(spectra, self._reference, st.cross_gain_min_coherence, st.cross_gain_min_cells)
        for p, (own, others, agreeing, n, deviation) in gain_verdicts(shifts, st).items():
            if checks[p].unreferenced:
                out[p] = (f'transmissibility to {n} other points {own:+.1f} dB against the reference (median over '
                          f'their coherent frequencies, {100 * agreeing:.0f} % of them within '
                          f'±{CROSS_GAIN_CELL_TOLERANCE_DB:g} dB; every pair within ±{deviation:.1f} dB of it; the '
                          f'pairs without it {others:.1f} dB; no reference at this speed), ×{10 ** (own / 20):.2f}')
        return out
