"""The condition-monitoring pipeline: one window → per-band results; streaming per point.

Per window (Randall & Antoni 2011, with calibrated decisions):

1. statistics (RMS, peak, crest factor, kurtosis) of the analysed axis (de-meaned);
2. order tracking: resample the last whole number of axle revolutions at uniform axle angle, a
   multiple of the pinion/axle common period when that keeps ≥ 75 % of the data, so every
   shaft-synchronous line sits exactly on a DFT bin of the order spectrum X;
3. local noise floor of |X|² (block medians over non-synchronous bins) → normalised powers z;
4. gear bands on the order spectrum: mesh 1–3× (single-line test), sidebands m·GMF ± k·f for the
   pinion and the gear family (sum of line powers, Gamma law), wheel flat (coherent power on the
   integer axle orders against the surrounding non-synchronous bins, F law);
5. removal of the deterministic content: all bins at synchronous orders are zeroed (this is the
   DFT form of subtracting the time-synchronous average of both shafts), plus their neighbours
   where significantly above the floor (leakage of imperfectly tracked lines);
6. bearing resonance band: impulsiveness (spectral kurtosis) test of the residual there;
7. demodulation band: the best band of the spectral-kurtosis map averaged over earlier,
   non-overlapping windows (constrained search range and minimum bandwidth), or the configured
   band / the resonance band;
8. squared-envelope spectrum of that band, random-phase noise floor, and for every bearing band
   the sum over its lines (harmonics, sidebands) of the maximum normalised power within the slip
   tolerance, with the threshold giving the set false-alarm probability; detections whose lines
   all belong to the signal model of a more strongly detected band are "explained away"
   (cage comb, roller FTF modulation);
9. slip-free impact combs (deterministic simulations): the lines h × fault order across the
   demodulation band in the order spectrum, at 1/4 of the band's P_fa (3/4 for the SES test).

Streaming: ``PointMonitor`` buffers blocks and speed samples and turns window results into states
with k-of-n persistence, thresholds or a learned healthy baseline.
"""
import math
from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import fft as sfft

from loco_vib.monitor import detection, envelope, kurtogram, order_tracking, spectra
from loco_vib.monitor.bands import (BAND_NAMES, DETERMINISTIC_BANDS, ENVELOPE_BANDS, CatalogueInputs, band_specs,
                                    sideband_families, sideband_terms)

STATE_LEVEL = {'ok': 0, 'warn': 1, 'alarm': 2}
COMB_BANDS = ('bearing_outer_race', 'bearing_inner_race', 'bearing_roller')
COMB_SHARE = 0.25


def parse_demod_band(text):
    """'kurtogram' | 'resonance' | 'lo_hz,hi_hz' (text from a parameter or the command line) → the
    ``MonitorSettings.demod_band`` value. Raises ValueError naming the accepted forms."""
    if text in ('kurtogram', 'resonance'):
        return text
    try:
        return tuple(float(v) for v in text.split(','))
    except ValueError:
        raise ValueError(f"must be 'kurtogram', 'resonance' or 'lo_hz,hi_hz', got {text!r}") from None


@dataclass
class MonitorSettings:
    """Tunable parameters of the pipeline (SI; thresholds in m/s²)."""

    window_s: float = 1.0
    update_period_s: float = 0.5
    false_alarm_probability: float = 1e-3
    axis: int = 2                               # 0 axial, 1 lateral, 2 vertical
    slip_tolerance: float = 0.02                # ± fraction searched around bearing lines
    harmonics: int = 3
    demod_band: object = 'kurtogram'            # 'kurtogram' | 'resonance' | (lo_hz, hi_hz)
    demod_search_hz: tuple = (400.0, None)      # kurtogram search range (None: 0.4·fs, ≤ 12 kHz)
    min_demod_bandwidth_hz: float = 200.0
    flat_band_hz: tuple = (50.0, 4000.0)
    min_revs: float = 2.0                       # fewer axle revolutions per window: not evaluated
    removal_threshold: float = 10.0             # z above which neighbours of synchronous lines are removed
    persistence_k: int = 3
    persistence_n: int = 5
    alarm_margin_db: float = 3.0                # statistic/threshold margin for alarm (no thresholds/baseline)
    thresholds: dict = field(default_factory=dict)   # band -> (warn_level, alarm_level), m/s²
    baseline_windows: int = 0                   # learn a healthy baseline over the first N windows
    baseline_warn_ratio: float = 2.0            # level / baseline (+6 dB)
    baseline_alarm_ratio: float = 4.0           # (+12 dB)
    baseline_speed_step: float = 0.05           # speed bins of 5 % for the baseline
    max_plot_points: int = 2048

    def __post_init__(self):
        if not (0 < self.false_alarm_probability < 0.5):
            raise ValueError(f'false_alarm_probability must be in (0, 0.5), got {self.false_alarm_probability!r}')
        if not self.window_s > 0:
            raise ValueError(f'window_s must be > 0, got {self.window_s!r}')
        if not self.update_period_s > 0:
            raise ValueError(f'update_period_s must be > 0, got {self.update_period_s!r}')
        if self.axis not in (0, 1, 2):
            raise ValueError(f'axis must be 0, 1 or 2, got {self.axis!r}')
        if not (0 <= self.slip_tolerance < 0.2):
            raise ValueError(f'slip_tolerance must be in [0, 0.2), got {self.slip_tolerance!r}')
        if not (isinstance(self.demod_band, str) and self.demod_band in ('kurtogram', 'resonance')):
            try:
                lo, hi = (float(v) for v in self.demod_band)
            except (TypeError, ValueError):
                raise ValueError("demod_band must be 'kurtogram', 'resonance' or (lo_hz, hi_hz), got "
                                 f'{self.demod_band!r}') from None
            if not (0 < lo < hi):
                raise ValueError(f'demod_band needs 0 < lo < hi, got {self.demod_band!r}')
            self.demod_band = (lo, hi)
        for name, th in dict(self.thresholds).items():
            if name not in BAND_NAMES:
                raise ValueError(f'thresholds: unknown band {name!r}')
            warn, alarm = th
            if not (0 < warn <= alarm):
                raise ValueError(f'thresholds.{name}: need 0 < warn <= alarm, got {th!r}')
        detection.Persistence(self.persistence_k, self.persistence_n)


@dataclass
class BandResult:
    freq_hz: float
    level: float = float('nan')     # m/s² (see docs/monitor.md for the definition per band)
    snr_db: float = float('nan')
    detected: bool = False
    state: str = 'ok'
    statistic: float = float('nan')
    threshold: float = float('nan')
    evaluated: bool = False
    severity: int = 0               # raw severity of this window (0/1/2) before persistence
    explained_by: str = ''          # detection attributed to another band's signal model

    def to_dict(self):
        return asdict(self)


@dataclass
class PointReport:
    point: str
    t_s: float                      # time of the last sample of the window
    window_s: float
    evaluated: bool
    note: str
    speed_rpm: float                # motor (pinion) shaft
    axle_hz: float
    axis: int
    rms: float
    peak: float
    crest_factor: float
    kurtosis: float
    bands: dict
    level: str = 'ok'               # worst band state
    message: str = ''
    axes_rms: tuple = ()
    demod_band_hz: tuple = ()
    demod_sk: float = float('nan')
    learning: bool = False
    spectrum_hz: np.ndarray = None
    spectrum: np.ndarray = None     # amplitude, m/s²
    envelope_hz: np.ndarray = None
    envelope: np.ndarray = None     # squared-envelope spectrum, (m/s²)²
    order_spectrum: dict = None     # {'order', 'amplitude'} of the order-tracked window (optional)

    def flagged(self):
        return {n: b.state for n, b in self.bands.items() if b.state != 'ok'}

    def diagnostic_values(self):
        """The key/value list of the /diagnostics status (values as Python numbers/bools/strings):
        speed_rpm, rms, peak, crest_factor, kurtosis, then B.freq_hz, B.level, B.snr_db, B.detected,
        B.state for every band B."""
        v = {'speed_rpm': self.speed_rpm, 'rms': self.rms, 'peak': self.peak, 'crest_factor': self.crest_factor,
             'kurtosis': self.kurtosis}
        for name in BAND_NAMES:
            b = self.bands[name]
            v[f'{name}.freq_hz'] = b.freq_hz
            v[f'{name}.level'] = b.level
            v[f'{name}.snr_db'] = b.snr_db
            v[f'{name}.detected'] = bool(b.detected)
            v[f'{name}.state'] = b.state
        return v

    def summary(self):
        """JSON-friendly dict without the arrays."""
        d = {k: getattr(self, k) for k in ('point', 't_s', 'window_s', 'evaluated', 'note', 'speed_rpm', 'axle_hz',
                                           'axis', 'rms', 'peak', 'crest_factor', 'kurtosis', 'level', 'message',
                                           'demod_sk', 'learning')}
        d['axes_rms'] = list(self.axes_rms)
        d['demod_band_hz'] = list(self.demod_band_hz)
        d['bands'] = {n: b.to_dict() for n, b in self.bands.items()}
        return d


# ---------------------------------------------------------------------------------------------
# one window

def _window_bins(p, tol, slips):
    """Inclusive integer bin window around fractional position p (bins), tolerance as a fraction."""
    if slips and tol > 0:
        lo, hi = p * (1 - tol), p * (1 + tol)
    else:
        lo = hi = p
    a, b = int(math.floor(lo)), int(math.ceil(hi))
    if abs(lo - round(lo)) < 1e-6:
        a = int(round(lo))
    if abs(hi - round(hi)) < 1e-6:
        b = int(round(hi))
    return a, b


def _term_windows(terms, fundamental, n_rev, tol, k_min, k_max):
    """[(lo, hi, term)] bin windows for the terms (positions in bins of resolution 1/n_rev orders)."""
    out = []
    for term in terms:
        centre = term.h * fundamental * n_rev
        shift = term.shift * n_rev
        a, b = _window_bins(centre, tol, term.slips)
        a, b = int(math.floor(a + shift + 1e-9)), int(math.ceil(b + shift - 1e-9))
        if a < k_min or b > k_max:
            continue
        out.append((a, b, term))
    return out


def _sum_of_maxima(z, windows, pfa):
    """Statistic Σ max z over merged windows, its threshold, its null mean, and the argmax bins."""
    merged = detection.merge_windows([(a, b) for a, b, _ in windows])
    if not merged:
        return None
    stat = 0.0
    arg = []
    ns = []
    null_mean = 0.0
    for a, b in merged:
        seg = z[a:b + 1]
        i = int(np.argmax(seg))
        stat += float(seg[i])
        arg.append(a + i)
        n = b - a + 1
        ns.append(n)
        null_mean += sum(1.0 / j for j in range(1, n + 1))
    thr = detection.max_sum_threshold(ns, pfa)
    return stat, thr, null_mean, arg


def _snr_db(stat, null_mean):
    return 10.0 * math.log10(max(stat, 1e-12) / max(null_mean, 1e-12))


class WindowAnalyzer:
    """Stateless analysis of one window (arrays in, BandResults out)."""

    def __init__(self, inputs: CatalogueInputs = None, settings: MonitorSettings = None):
        self.inputs = inputs or CatalogueInputs()
        self.settings = settings or MonitorSettings()
        self.specs = band_specs(self.inputs, self.settings.harmonics)
        g = self.inputs.gear
        self._z1, self._z2 = g.pinion_teeth, g.gear_teeth
        self._den = g.common_period_revs
        self._sideband_specs = [(name, spacing, sideband_terms(g.mesh_order)) for name, spacing
                                in sideband_families(self.inputs)]
        # highest envelope order searched (for the demodulation bandwidth)
        self._alpha_max_order = max(t.order(self.specs[b].order) for b in ENVELOPE_BANDS
                                    for t in self.specs[b].terms)

    # -- helpers ------------------------------------------------------------------------------
    def _empty(self, axle_hz):
        out = {}
        for name in BAND_NAMES:
            f = self.inputs.bearing_resonance_hz if name == 'bearing_resonance' else self.specs[name].order * axle_hz
            out[name] = BandResult(freq_hz=float(f))
        return out

    def analyze(self, x, sample_rate_hz, theta, want_spectra=True, sk_prior=None):
        """x: (n,) samples of the analysed axis; theta: axle angle (rad) at each sample; sk_prior: an
        averaged SK map {(lo_hz, hi_hz): sk} of earlier windows (kurtogram mode).

        Returns dict(evaluated, note, axle_hz, bands, demod_band_hz, demod_sk, spectra...).
        """
        st = self.settings
        fs = float(sample_rate_hz)
        x = np.asarray(x, dtype=float)
        theta = np.asarray(theta, dtype=float)
        n = x.size
        res = {'stats': spectra.time_stats(x), 'evaluated': False, 'note': ''}
        revs = order_tracking.revolutions(theta)
        dur = n / fs
        axle_hz = revs / dur if dur > 0 else 0.0
        res['axle_hz'] = axle_hz
        res['bands'] = self._empty(axle_hz)
        res['demod_band_hz'] = ()
        res['demod_sk'] = float('nan')
        if want_spectra:
            f, a = spectra.amplitude_spectrum(x, fs, nperseg=min(n, 4096), max_points=st.max_plot_points)
            res['spectrum_hz'], res['spectrum'] = f, a
        if not np.all(np.diff(theta) > 0):
            res['note'] = 'shaft not turning forward in this window'
            return res
        if revs < st.min_revs:
            res['note'] = f'speed too low: {revs:.2f} axle revolutions in the window (< {st.min_revs:g})'
            return res
        inst_hz = np.diff(theta) * fs / (2 * math.pi)
        n_rev = int(math.floor(revs))
        nd = (int(math.floor(revs / self._den))) * self._den
        if nd >= 1 and nd >= 0.75 * revs:
            n_rev = nd
        S = order_tracking.choose_samples_per_rev(fs, float(inst_hz.max()), n_rev)
        xr, tr = order_tracking.resample_to_angle(x, fs, theta, n_rev, S)
        L_r = tr.size
        span = (tr[-1] - tr[0]) * L_r / (L_r - 1)
        axle_hz = n_rev / span
        res['axle_hz'] = axle_hz
        for name, b in res['bands'].items():
            if name != 'bearing_resonance':
                b.freq_hz = float(self.specs[name].order * axle_hz)
        xr = xr - xr.mean()
        L = xr.size
        X = sfft.rfft(xr)
        P = X.real * X.real + X.imag * X.imag
        nb = P.size
        hz_per_bin = axle_hz / n_rev
        pfa = st.false_alarm_probability

        # synchronous bins (multiples of 1/den orders)
        sync = np.zeros(nb, bool)
        step = n_rev / self._den
        pos = np.arange(0.0, nb, step)
        sync[np.floor(pos + 1e-9).astype(int).clip(0, nb - 1)] = True
        sync[np.ceil(pos - 1e-9).astype(int).clip(0, nb - 1)] = True
        exact_sync = abs(step - round(step)) < 1e-9
        sync_dil = sync.copy()
        sync_dil[1:] |= sync[:-1]
        sync_dil[:-1] |= sync[1:]
        floor = spectra.robust_floor(P, exclude=sync_dil, block=256)
        z = P / floor
        amp = 2.0 * np.sqrt(P) / L
        bands = res['bands']

        # 4a. mesh harmonics
        for name in DETERMINISTIC_BANDS:
            o = self.specs[name].order
            p = o * n_rev
            a, b = _window_bins(p, 0.0, False)
            if b >= nb - 1:
                continue
            seg = z[a:b + 1]
            i = a + int(np.argmax(seg))
            thr = detection.max_sum_threshold([b - a + 1], pfa)
            br = bands[name]
            br.evaluated = True
            br.statistic = float(z[i])
            br.threshold = thr
            br.detected = bool(z[i] > thr)
            br.level = float(2.0 * math.sqrt(max(P[i] - floor[i], 0.0)) / L)
            br.snr_db = _snr_db(z[i], 1.0)
            br.freq_hz = float(i * hz_per_bin)

        # 4b. wheel flat: coherent power on integer axle orders (F test against the other bins)
        self._wheel_flat(bands['wheel_flat'], z, P, floor, sync_dil, n_rev, axle_hz, L, nb, pfa)
        flat = bands['wheel_flat']
        # 4c. sidebands: pinion and gear families (Bonferroni over the two), F test against the
        # non-synchronous bins around the mesh harmonics. A detected wheel flat raises every integer
        # axle order, so the gear family is judged relative to that comb ("explained away").
        best = None
        gmf = self._z2
        for fam, spacing, terms in self._sideband_specs:
            wins = _term_windows(terms, spacing, n_rev, 0.0, 1, nb - 1)
            if len(wins) < 2:
                continue
            num = sorted({j for a_, b_, _t in wins for j in range(a_, b_ + 1)})
            num = np.asarray(num, dtype=int)
            ref = []
            kmax = max(abs(t.h) for t in terms) * spacing + 2.0
            for m in (1, 2, 3):
                j0_, j1_ = int((m * gmf - kmax) * n_rev), int(math.ceil((m * gmf + kmax) * n_rev))
                if j1_ >= nb - 1:
                    continue
                ref.append(np.arange(max(j0_, 1), j1_ + 1))
            if not ref:
                continue
            ref = np.concatenate(ref)
            ref = ref[~sync_dil[ref]]
            ref = np.setdiff1d(ref, num, assume_unique=False)
            if ref.size < 20:
                continue
            cref = float(z[ref].mean())
            stat = float(z[num].mean() / cref)
            if fam == 'gear' and flat.detected and flat.statistic > 1:
                stat /= flat.statistic
            thr = detection.f_threshold(num.size, ref.size, pfa / len(self._sideband_specs))
            excess = np.maximum(P[num] - cref * floor[num], 0.0)
            lvl = math.sqrt(2.0 * float(excess.sum())) / L
            cand = (stat / thr, spacing, stat, thr, lvl)
            if best is None or cand[0] > best[0]:
                best = cand
        if best is not None:
            _, spacing, stat, thr, lvl = best
            br = bands['gear_sidebands']
            br.evaluated = True
            br.statistic, br.threshold = stat, thr
            br.detected = bool(stat > thr)
            br.level = float(lvl)
            br.snr_db = 10 * math.log10(max(stat, 1e-12))
            br.freq_hz = float(spacing * axle_hz)

        # 5. remove deterministic content
        Xr = X.copy()
        if exact_sync:
            Xr[sync] = 0.0
        else:
            Xr[sync & (z > st.removal_threshold)] = 0.0
        # leakage of strong synchronous lines (imperfect speed signal): neighbours within
        # ±min(2, (spacing-1)/2) bins of a significant synchronous line, themselves significant and
        # weaker than that line. Lines of other origin (a slip-free bearing comb) are kept.
        reach = int(min(2, (step - 1) // 2))
        strong = np.flatnonzero(sync & (z > st.removal_threshold))
        for d in range(1, reach + 1):
            for sgn in (-1, 1):
                nbr = strong + sgn * d
                ok = (nbr > 0) & (nbr < nb)
                nbr, src = nbr[ok], strong[ok]
                leak = (z[nbr] > st.removal_threshold) & (P[nbr] < P[src]) & ~sync[nbr]
                Xr[nbr[leak]] = 0.0
        Xr[0] = 0.0

        # 6. bearing resonance band: impulsiveness
        fres = self.inputs.bearing_resonance_hz
        bw = self.inputs.resonance_bandwidth_hz
        j0 = int(round((fres - bw / 2) / hz_per_bin))
        j1 = int(round((fres + bw / 2) / hz_per_bin))
        j0, j1 = max(j0, 1), min(j1, nb - 1)
        br = bands['bearing_resonance']
        if j1 - j0 >= 16:
            sk, thr = kurtogram.sk_test(Xr[j0:j1], pfa)
            band_p = P[j0:j1] * (Xr[j0:j1] != 0)
            w = j1 - j0
            fl0, fl1 = max(1, j0 - w), min(nb - 1, j1 + w)
            flank = np.concatenate((P[fl0:j0], P[j1:fl1]))
            flank_mask = np.concatenate((~sync_dil[fl0:j0], ~sync_dil[j1:fl1]))
            flank = flank[flank_mask]
            br.evaluated = True
            br.statistic, br.threshold = float(sk), float(thr)
            br.detected = bool(sk > thr)
            br.level = float(math.sqrt(2.0 * float(band_p.sum())) / L)
            nz = band_p[band_p > 0]
            if flank.size and nz.size:
                br.snr_db = 10 * math.log10(max(float(nz.mean()), 1e-300) / max(float(np.median(flank) / spectra.LN2),
                                                                                 1e-300))
            br.freq_hz = float(fres)

        # 7. demodulation band. In kurtogram mode the band is the best of the SK map averaged over
        # earlier, non-overlapping windows (``sk_prior``), so its choice is independent of the data
        # it is tested on (choosing on the same data would bias the SES statistics upwards); the SK
        # map of this window is returned for that average. Without a prior: the resonance band.
        alpha_max_hz = self._alpha_max_order * axle_hz
        min_bw_hz = kurtogram.quantized_bandwidth(max(st.min_demod_bandwidth_hz, 1.5 * alpha_max_hz))
        res_band = (fres - max(bw, min_bw_hz) / 2, fres + max(bw, min_bw_hz) / 2)
        if st.demod_band == 'kurtogram':
            lo_hz, hi_hz = st.demod_search_hz
            hi_hz = min(0.4 * fs, 12000.0) if hi_hz is None else min(float(hi_hz), 0.45 * fs)
            grid = kurtogram.candidate_grid(float(lo_hz), hi_hz, min_bw_hz)
            res['sk_map'] = kurtogram.sk_map(Xr, hz_per_bin, grid)
            choice = None
            if sk_prior:
                scored = [(sk_prior[k], k) for k in res['sk_map'] if k in sk_prior]
                if scored:
                    choice = max(scored)[1]
            lo_hz, hi_hz = choice if choice is not None else res_band
        elif st.demod_band == 'resonance':
            lo_hz, hi_hz = res_band
        else:
            lo_hz, hi_hz = st.demod_band
        d0 = max(1, int(round(lo_hz / hz_per_bin)))
        d1 = min(nb - 1, int(round(hi_hz / hz_per_bin)))
        dw = d1 - d0
        if dw < 16:
            res['note'] = 'demodulation band too narrow at this speed'
            res['evaluated'] = True
            return res
        dsk = kurtogram.band_sk(Xr[d0:d0 + dw])
        res['demod_band_hz'] = (d0 * hz_per_bin, (d0 + dw) * hz_per_bin)
        res['demod_sk'] = float(dsk)

        # 8. squared-envelope spectrum and bearing bands
        env_lines = {}
        band = Xr[d0:d0 + dw]
        S_, F_, _e = envelope.ses(band)
        n_ses = n_rev
        k_max = int(0.75 * dw)
        zs, c = envelope.normalized_ses(S_, F_, 1, k_max)
        band_ms = 2.0 * float(S_[0].real) / (L * L)
        for name in ENVELOPE_BANDS:
            spec = self.specs[name]
            wins = _term_windows(spec.terms, spec.order, n_ses, st.slip_tolerance, 1, k_max)
            br = bands[name]
            if not wins:
                continue
            r = _sum_of_maxima(zs, wins, pfa * (1 - COMB_SHARE) if name in COMB_BANDS else pfa)
            if r is None:
                continue
            stat, thr, null_mean, arg = r
            br.evaluated = True
            br.statistic, br.threshold = stat, thr
            br.detected = bool(stat > thr)
            br.snr_db = _snr_db(stat, null_mean)
            env_lines[name] = (wins, arg)
            msq = sum(envelope.modulation_index(S_, F_, k, c) ** 2 for k in arg)
            br.level = float(math.sqrt(band_ms * 0.5 * msq))
            if br.detected:
                # measured fundamental from the strongest line with an h > 0 harmonic term
                best_k, best_z, best_t = None, -1.0, None
                for a, b, term in wins:
                    seg = zs[a:b + 1]
                    i = int(np.argmax(seg))
                    if seg[i] > best_z and term.h > 0:
                        best_k, best_z, best_t = a + i, float(seg[i]), term
                if best_t is not None:
                    o = (best_k / n_ses - best_t.shift) / best_t.h
                    br.freq_hz = float(o * axle_hz)
        self._explain_away(bands, env_lines, zs, n_ses, k_max, pfa)
        # 8b. slip-free impact combs. Impacts at a strictly periodic angle (no slip, as in a
        # deterministic simulation) make a handful of sharp lines at h × (fault order) across the
        # demodulation band; the random-phase SES floor is built from those same lines and cannot
        # see them. Test the lines themselves in the order spectrum (before the removal of the
        # synchronous content, synchronous bins excluded). The band's P_fa is split: 3/4 for the
        # SES test, 1/4 for the comb test (Bonferroni).
        zc = np.where(sync_dil, 0.0, z)
        comb_hits = {}
        for name in COMB_BANDS:
            br = bands[name]
            o = self.specs[name].order
            h0 = int(math.ceil(d0 / (o * n_rev)))
            h1 = int(math.floor((d0 + dw) / (o * n_rev)))
            wins = []
            for h in range(max(h0, 1), h1 + 1):
                a_ = int(math.floor(h * o * n_rev * (1 - st.slip_tolerance)))
                b_ = int(math.ceil(h * o * n_rev * (1 + st.slip_tolerance)))
                if a_ >= d0 and b_ < d0 + dw:
                    wins.append((a_, b_, None))
            if len(wins) < 2:
                continue
            merged = detection.merge_windows([(a_, b_) for a_, b_, _t in wins])
            stat_c, ns, arg_c, null_c = 0.0, [], [], 0.0
            for a_, b_ in merged:
                seg = zc[a_:b_ + 1]
                nv = int(np.count_nonzero(~sync_dil[a_:b_ + 1]))   # only the bins actually searched
                if nv == 0:
                    continue
                i = int(np.argmax(seg))
                stat_c += float(seg[i])
                arg_c.append(a_ + i)
                ns.append(nv)
                null_c += sum(1.0 / j for j in range(1, nv + 1))
            if len(ns) < 2:
                continue
            thr_c = detection.max_sum_threshold(ns, pfa * COMB_SHARE)
            if stat_c > thr_c:
                t1 = detection.max_sum_threshold([1], pfa)
                comb_hits[name] = (stat_c / thr_c, [j for j in arg_c if zc[j] > t1] or
                                   [arg_c[int(np.argmax(zc[arg_c]))]])
            if stat_c > thr_c and not br.detected:
                br.detected = True
                br.evaluated = True
                br.statistic, br.threshold = stat_c, thr_c
                br.snr_db = _snr_db(stat_c, null_c)
                excess = sum(max(P[j] - floor[j], 0.0) for j in arg_c)
                br.level = float(math.sqrt(2.0 * excess) / L)
                br.explained_by = ''
                br.freq_hz = float(o * axle_hz)
                br.severity = -1                 # marks a comb-only detection for the step below
        # a comb-only detection whose significant lines all belong to the line family (harmonics and
        # modulation sidebands) of a band detected by the envelope test, or of a stronger comb, is
        # explained by that band
        for nb_, (m_b, lines_b) in sorted(comb_hits.items(), key=lambda kv: kv[1][0]):
            if bands[nb_].severity != -1:
                continue
            for na in ENVELOPE_BANDS:
                if na == nb_ or not bands[na].detected:
                    continue
                if bands[na].severity == -1 and comb_hits.get(na, (0,))[0] < m_b:
                    continue
                fam = self._line_family(na, 0, n_rev, o_max=(d0 + dw) / n_rev)
                if fam.size and all(np.min(np.abs(fam - j / n_rev)) <= max(1.5 / n_rev, st.slip_tolerance * j / n_rev)
                                    for j in lines_b):
                    bands[nb_].detected = False
                    bands[nb_].explained_by = na
                    break
        for name in COMB_BANDS:
            if bands[name].severity == -1:
                bands[name].severity = 0
        res['evaluated'] = True
        if want_spectra:
            kk = np.arange(1, k_max + 1)
            env = band_ms * np.abs(S_[kk]) / max(float(S_[0].real), 1e-300)
            eh, ev = spectra.max_hold(kk * hz_per_bin, env, st.max_plot_points)
            res['envelope_hz'], res['envelope'] = eh, ev
            oo, aa = spectra.max_hold(np.arange(nb) / n_rev, amp, 4 * st.max_plot_points)
            res['order_spectrum'] = {'order': oo, 'amplitude': aa}
        return res

    def _line_family(self, name, k_max, n_rev, o_max=None):
        """Orders of all lines the signal model of bearing band ``name`` predicts up to k_max bins
        (or up to the order o_max): carrier harmonics and their modulation sidebands."""
        b = self.inputs.bearing
        o_max = k_max / n_rev if o_max is None else o_max
        if name == 'bearing_outer_race':
            carrier, mod = b.bpfo_order, None
        elif name == 'bearing_inner_race':
            carrier, mod = b.bpfi_order, 1.0                  # load zone at shaft rate
        elif name == 'bearing_roller':
            carrier, mod = 2 * b.bsf_order, b.ftf_order       # load zone at cage rate
        else:
            carrier, mod = b.ftf_order, None                  # cage: a comb of FTF harmonics
        lines = [h * carrier for h in range(1, int(o_max / carrier) + 2)]
        if name == 'bearing_roller':
            lines += [(h + 0.5) * carrier for h in range(0, int(o_max / carrier) + 1)]   # odd BSF
        if mod is not None:
            base = [0.0] + list(lines)
            lines = sorted({round(l + k * mod, 9) for l in base for k in range(-3, 4)} - {0.0})
            lines = [l for l in lines if l > 0]
        return np.asarray([l for l in lines if l <= o_max * 1.05])

    def _explain_away(self, bands, env_lines, zs, n_rev, k_max, pfa):
        """A detected bearing band whose significant lines all belong to the line family of a more
        strongly detected band is explained by it (e.g. a cage-rate comb covers BPFO = N·FTF and
        falls into every other window; a roller fault's FTF modulation shows as cage lines)."""
        det = [n for n in ENVELOPE_BANDS if bands[n].detected and n in env_lines]
        if len(det) < 2:
            return
        margin = {n: bands[n].statistic / bands[n].threshold for n in det}
        tol = self.settings.slip_tolerance
        for nb_ in sorted(det, key=lambda n: margin[n]):
            wins, arg = env_lines[nb_]
            merged = detection.merge_windows([(a, b) for a, b, _ in wins])
            sig = []
            for (a, b), k in zip(merged, arg):
                t1 = detection.max_sum_threshold([b - a + 1], pfa)
                if zs[k] > t1:
                    sig.append(k)
            if not sig:
                sig = [arg[int(np.argmax([zs[k] for k in arg]))]]
            for na in det:
                if na == nb_ or margin[na] < margin[nb_] or not bands[na].detected:
                    continue
                fam = self._line_family(na, k_max, n_rev)
                if fam.size == 0:
                    continue
                ok = True
                for k in sig:
                    o = k / n_rev
                    d = np.min(np.abs(fam - o))
                    if d > max(1.5 / n_rev, tol * o):
                        ok = False
                        break
                if ok:
                    bands[nb_].detected = False
                    bands[nb_].explained_by = na
                    break

    def _wheel_flat(self, br, z, P, floor, sync_dil, n_rev, axle_hz, L, nb, pfa):
        st = self.settings
        lo_hz, hi_hz = st.flat_band_hz
        k_lo = max(2, int(math.ceil(lo_hz / axle_hz)))
        k_hi = int(math.floor(hi_hz / axle_hz))
        k_hi = min(k_hi, (nb - 2) // n_rev)
        if k_hi - k_lo < 4 or n_rev < 3:
            return
        ks = np.arange(k_lo, k_hi + 1)
        gmf = self._z2
        near_mesh = np.abs(ks - gmf * np.round(ks / gmf)) <= 3
        pinion_line = (ks * self._z1) % self._z2 == 0
        ks = ks[~near_mesh & ~pinion_line]
        if ks.size < 4:
            return
        num_bins = ks * n_rev
        j0, j1 = k_lo * n_rev, k_hi * n_rev
        region = np.arange(j0, j1 + 1)
        # denominator: non-synchronous bins, not adjacent to an integer order
        dist = np.abs(region - n_rev * np.round(region / n_rev))
        den_mask = (~sync_dil[region]) & (dist >= 2)
        den_bins = region[den_mask]
        if den_bins.size < 50:
            return
        zn = z[num_bins]
        zd = z[den_bins]
        cden = float(zd.mean())
        stat = float(zn.mean() / cden)
        thr = detection.f_threshold(zn.size, zd.size, pfa)
        br.evaluated = True
        br.statistic, br.threshold = stat, thr
        br.detected = bool(stat > thr)
        br.snr_db = 10 * math.log10(max(stat, 1e-12))
        excess = np.maximum(P[num_bins] - cden * floor[num_bins], 0.0)
        br.level = float(math.sqrt(2.0 * float(excess.sum())) / L)
        br.freq_hz = float(axle_hz * self.inputs.wheel_impacts_per_rev)


# ---------------------------------------------------------------------------------------------
# streaming

def _speed_bin(rpm, step):
    return int(round(math.log(max(rpm, 1e-3)) / math.log1p(step)))


class Baseline:
    """Healthy baseline per speed bin: median band level and detection fraction."""

    def __init__(self, speed_step=0.05):
        self.speed_step = speed_step
        self._samples = {}      # bin -> band -> [(level, detected)]
        self.table = {}         # bin -> band -> {'level': median, 'present': bool, 'n': count}

    def add(self, rpm, bands):
        b = _speed_bin(rpm, self.speed_step)
        d = self._samples.setdefault(b, {})
        for name, r in bands.items():
            if r.evaluated and np.isfinite(r.level):
                d.setdefault(name, []).append((r.level, r.detected))

    def freeze(self):
        self.table = {}
        for b, d in self._samples.items():
            self.table[b] = {}
            for name, vals in d.items():
                lv = np.array([v[0] for v in vals])
                det = np.array([v[1] for v in vals])
                self.table[b][name] = {'level': float(np.median(lv)), 'present': bool(det.mean() >= 0.5),
                                       'n': int(lv.size)}

    def lookup(self, rpm, band, max_bins=2):
        if not self.table:
            return None
        b = _speed_bin(rpm, self.speed_step)
        for d in sorted(range(-max_bins, max_bins + 1), key=abs):
            e = self.table.get(b + d, {}).get(band)
            if e is not None:
                return e
        return None

    def to_dict(self):
        return {'speed_step': self.speed_step,
                'bins': {str(b): v for b, v in self.table.items()}}

    @classmethod
    def from_dict(cls, d):
        bl = cls(d.get('speed_step', 0.05))
        bl.table = {int(b): v for b, v in d.get('bins', {}).items()}
        return bl


def _level_severity(value, warn, alarm):
    if value >= alarm:
        return 2
    if value >= warn:
        return 1
    return 0


SPEED_STALL_S = 0.25     # s: accelerations this far ahead of the newest speed sample → go on without it


class PointMonitor:
    """Streaming monitor of one measurement point.

    push(block_t0_s, accel_n3, speeds=None): append a block of (n, 3) samples (axial, lateral,
    vertical, m/s²) starting at block_t0_s (s). ``speeds``: None, a dict of arrays
    {'t': times s, 'motor_shaft': rad/s, 'axle': rad/s, 'axle_angle': rad} (any subset of the speed
    keys), or a (motor_rad_s, axle_rad_s) tuple valid over the block (either may be None).
    push_speed(...) adds speed samples on their own (e.g. from a separate topic).
    update() → PointReport for the next window, or None if not enough data. Windows end on a fixed
    grid of data time (multiples of update_period_s), and every grid point with a buffered window is
    analysed in turn, so the sequence of windows depends only on the samples and their stamps: a live
    stream, its replay at any rate and an offline run over the bag give the same decisions.
    Malformed input raises ValueError.
    """

    def __init__(self, catalogue_inputs=None, sample_rate_hz=20000.0, window_s=1.0, update_period_s=0.5,
                 false_alarm_probability=1e-3, point='', settings=None, fixed_speed_rpm=None, **kwargs):
        if settings is None:
            settings = MonitorSettings(window_s=window_s, update_period_s=update_period_s,
                                       false_alarm_probability=false_alarm_probability, **kwargs)
        elif kwargs:
            raise ValueError('give either settings or keyword settings, not both')
        if not (sample_rate_hz and sample_rate_hz > 0 and math.isfinite(sample_rate_hz)):
            raise ValueError(f'sample_rate_hz must be a positive number, got {sample_rate_hz!r}')
        self.settings = settings
        self.inputs = catalogue_inputs or CatalogueInputs()
        self.point = point
        self.fs = float(sample_rate_hz)
        self.fixed_speed_rpm = fixed_speed_rpm
        self.analyzer = WindowAnalyzer(self.inputs, settings)
        self.n_window = int(round(settings.window_s * self.fs))
        if self.n_window < 64:
            raise ValueError(f'window of {self.n_window} samples is too short')
        self._blocks = deque()
        self._buffered = 0
        self._next_t = None
        self._t_newest = None
        self._last_update_t = None
        self._last_k = None                    # grid index of the last analysed window end
        self.n_period = int(round(settings.update_period_s * self.fs))
        self._sp_t = deque()
        self._sp_motor = deque()
        self._sp_axle = deque()
        self._sp_angle = deque()
        self.persistence = {b: detection.Persistence(settings.persistence_k, settings.persistence_n)
                            for b in BAND_NAMES}
        self.baseline = Baseline(settings.baseline_speed_step)
        self._baseline_count = 0
        self.learning = settings.baseline_windows > 0
        self.counters = {'blocks': 0, 'samples': 0, 'gaps': 0, 'restarts': 0, 'updates': 0}
        self._sk_avg = {}
        self._sk_pending = deque()
        self.sk_smoothing = 0.3

    # -- input --------------------------------------------------------------------------------
    def push(self, block_t0_s, accel_n3, speeds=None, sample_rate_hz=None):
        try:
            t0 = float(block_t0_s)
        except (TypeError, ValueError):
            raise ValueError(f'block start time must be a number, got {block_t0_s!r}') from None
        if not math.isfinite(t0):
            raise ValueError('block start time is not finite')
        if sample_rate_hz is not None and abs(float(sample_rate_hz) - self.fs) > 1e-6 * self.fs:
            raise ValueError(f'block sample rate {sample_rate_hz!r} Hz differs from the monitor rate {self.fs:g} Hz')
        a = np.asarray(accel_n3)
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f'acceleration block must have shape (n, 3), got {a.shape}')
        if a.shape[0] == 0:
            raise ValueError('empty acceleration block')
        if not np.issubdtype(a.dtype, np.number):
            raise ValueError(f'acceleration block must be numeric, got dtype {a.dtype}')
        a = a.astype(float)
        if not np.all(np.isfinite(a)):
            raise ValueError('acceleration block contains NaN or inf')
        dt = 1.0 / self.fs
        if self._next_t is not None:
            gap = t0 - self._next_t
            if gap < -1.0:          # the source restarted (e.g. a replay looped)
                self._clear_samples()
                self.counters['restarts'] += 1
            elif gap < -0.5 * dt:
                raise ValueError(f'block starts {(-gap) * 1e3:.3f} ms before the end of the previous block')
            elif gap > 1.5 * dt:
                self._clear_samples()
                self.counters['gaps'] += 1
        if speeds is not None:
            self._push_speeds(speeds, t0, t0 + (a.shape[0] - 1) * dt)
        self._blocks.append((t0, np.ascontiguousarray(a.T)))
        self._buffered += a.shape[0]
        self._next_t = t0 + a.shape[0] * dt
        self._t_newest = self._next_t - dt
        self.counters['blocks'] += 1
        self.counters['samples'] += a.shape[0]
        # keep a window plus one update period, so each grid point's window is still buffered
        keep = self.n_window + self.n_period
        while self._blocks and self._buffered - self._blocks[0][1].shape[1] >= keep:
            self._buffered -= self._blocks.popleft()[1].shape[1]

    def _clear_samples(self):
        self._blocks.clear()
        self._buffered = 0
        self._last_k = None

    def _push_speeds(self, speeds, t0, t1):
        if isinstance(speeds, dict):
            self.push_speed(speeds.get('t'), speeds.get('motor_shaft'), speeds.get('axle'), speeds.get('axle_angle'))
        elif isinstance(speeds, (tuple, list)) and len(speeds) == 2:
            m, ax = speeds
            self.push_speed([t0, t1], None if m is None else [m, m], None if ax is None else [ax, ax])
        else:
            raise ValueError('speeds must be None, a dict {t, motor_shaft, axle, axle_angle} or a '
                             '(motor_rad_s, axle_rad_s) tuple')

    def push_speed(self, t_s, motor_rad_s=None, axle_rad_s=None, axle_angle_rad=None):
        """Add shaft speed samples (rad/s) at times t_s (s, same clock as the blocks)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float)) if t_s is not None else None
        if t is None or t.size == 0:
            raise ValueError('speed samples need time stamps')
        if motor_rad_s is None and axle_rad_s is None:
            raise ValueError('speed samples need motor_shaft or axle speed')
        ratio = self.inputs.axle_per_motor

        def arr(v, name):
            if v is None:
                return None
            v = np.atleast_1d(np.asarray(v, dtype=float))
            if v.shape != t.shape:
                raise ValueError(f'speed samples: {name} has {v.size} values for {t.size} times')
            if not np.all(np.isfinite(v)):
                raise ValueError(f'speed samples: {name} is not finite')
            return v
        m = arr(motor_rad_s, 'motor_shaft')
        ax = arr(axle_rad_s, 'axle')
        ang = arr(axle_angle_rad, 'axle_angle')
        if not np.all(np.isfinite(t)):
            raise ValueError('speed samples: non-finite time stamps')
        if ax is None:
            ax = m * ratio
        if m is None:
            m = ax / ratio
        # the sense of rotation is irrelevant to the spectra (e.g. the axle turns opposite to the
        # pinion, with a negative speed ratio): work with the forward angle
        sgn = -1.0 if float(np.mean(ax)) < 0 else 1.0
        ax = sgn * ax
        if ang is not None:
            ang = sgn * ang
        m = np.abs(m)
        for i in range(t.size):
            self._sp_t.append(t[i])
            self._sp_motor.append(m[i])
            self._sp_axle.append(ax[i])
            self._sp_angle.append(np.nan if ang is None else ang[i])
        # keep ~window + 5 s of speed history
        if self._t_newest is not None:
            horizon = min(self._t_newest, t[-1]) - self.settings.window_s - 5.0
        else:
            horizon = t[-1] - self.settings.window_s - 5.0
        while len(self._sp_t) > 2 and self._sp_t[1] < horizon:
            for d in (self._sp_t, self._sp_motor, self._sp_axle, self._sp_angle):
                d.popleft()

    # -- output -------------------------------------------------------------------------------
    @property
    def window_full(self):
        return self._buffered >= self.n_window

    def _next_grid_index(self):
        """Grid index k of the next window end T = k·update_period (s), or None if none is buffered."""
        if not self.window_full:
            return None
        P, dt = self.settings.update_period_s, 1.0 / self.fs
        t_oldest = self._blocks[0][0]
        k_first = math.ceil((t_oldest + (self.n_window - 1) * dt) / P - 1e-6)   # first window inside the buffer
        k_last = math.floor((self._t_newest + 0.5 * dt) / P)
        k = k_first if self._last_k is None else max(self._last_k + 1, k_first)
        if k > k_last:
            return None
        # speeds arrive on their own topic: wait until they cover the window end (the order tracking
        # must not depend on which message came first), unless the speed stream has stalled
        if self._sp_t and self._sp_t[-1] < k * P - 0.5 * dt and self._t_newest - self._sp_t[-1] < SPEED_STALL_S:
            return None
        return k

    @property
    def ready(self):
        """A full window ending on a not yet analysed grid point is buffered."""
        return self._next_grid_index() is not None

    @property
    def newest_t(self):
        return self._t_newest

    def _window(self, k=None):
        """Samples (3, n_window) and their times for the window ending at grid point k (newest if None)."""
        allv = np.concatenate([b for _, b in self._blocks], axis=1)
        if k is None:
            t_end = self._t_newest
            end = allv.shape[1] - 1
        else:
            t_end = k * self.settings.update_period_s
            end = int(round((t_end - self._blocks[0][0]) * self.fs))
            t_end = self._blocks[0][0] + end / self.fs
        a = allv[:, end - self.n_window + 1:end + 1]
        t = t_end - (self.n_window - 1 - np.arange(self.n_window)) / self.fs
        return t, a

    def _theta(self, t):
        if self._sp_t:
            ts = np.fromiter(self._sp_t, float)
            ax = np.fromiter(self._sp_axle, float)
            ang = np.fromiter(self._sp_angle, float)
            if np.any(np.isnan(ang)):
                ang = None
            theta = order_tracking.axle_angle_at(t, ts, ax, ang)
            mot = float(np.mean(np.interp(t, ts, np.fromiter(self._sp_motor, float))))
            return theta, mot * 60 / (2 * math.pi), ''
        if self.fixed_speed_rpm is not None:
            w = self.fixed_speed_rpm * 2 * math.pi / 60 * self.inputs.axle_per_motor
            return w * (t - t[0]), float(self.fixed_speed_rpm), 'speed from the speed_rpm setting'
        return None, float('nan'), 'no shaft speed received'

    def update(self, want_spectra=True):
        """Analyse the newest window; None if the window is not full yet."""
        k = self._next_grid_index()
        if k is None:
            return None
        st = self.settings
        t, a = self._window(k)
        self._last_k = k
        self._last_update_t = t[-1]
        self.counters['updates'] += 1
        x = np.ascontiguousarray(a[st.axis])
        axes_rms = tuple(float(np.std(a[i])) for i in range(3))
        theta, rpm, note = self._theta(t)
        if theta is None:
            stats = spectra.time_stats(x)
            bands = self.analyzer._empty(float('nan'))
            res = {'evaluated': False, 'note': note, 'axle_hz': float('nan'), 'bands': bands, 'stats': stats,
                   'demod_band_hz': (), 'demod_sk': float('nan')}
        else:
            self._release_sk_maps(float(t[0]))
            res = self.analyzer.analyze(x, self.fs, theta, want_spectra=want_spectra, sk_prior=self._sk_avg)
            if res.get('sk_map'):
                self._sk_pending.append((float(t[-1]), res['sk_map']))
            if note and not res['note']:
                res['note'] = note
            if res['evaluated'] and np.isfinite(res['axle_hz']):
                rpm = res['axle_hz'] / self.inputs.axle_per_motor * 60.0
        bands = res['bands']
        if res['evaluated']:
            self._apply_states(bands, rpm)
        else:
            for name, b in bands.items():
                b.state = self.persistence[name].state
        worst = max((STATE_LEVEL[b.state] for b in bands.values()), default=0)
        level = ('ok', 'warn', 'alarm')[worst]
        flagged = [f'{n} {b.state}' for n, b in bands.items() if b.state != 'ok']
        if flagged:
            message = ', '.join(flagged)
        elif not res['evaluated']:
            message = res['note'] or 'not evaluated'
        else:
            message = 'ok'
        if self.learning:
            message += f' (learning baseline {self._baseline_count}/{st.baseline_windows})'
        s = res['stats']
        return PointReport(
            point=self.point, t_s=float(t[-1]), window_s=st.window_s, evaluated=res['evaluated'], note=res['note'],
            speed_rpm=float(rpm), axle_hz=float(res['axle_hz']), axis=st.axis, rms=s['rms'], peak=s['peak'],
            crest_factor=s['crest_factor'], kurtosis=s['kurtosis'], bands=bands, level=level, message=message,
            axes_rms=axes_rms, demod_band_hz=tuple(float(v) for v in res.get('demod_band_hz', ())),
            demod_sk=float(res.get('demod_sk', float('nan'))), learning=self.learning,
            spectrum_hz=res.get('spectrum_hz'), spectrum=res.get('spectrum'), envelope_hz=res.get('envelope_hz'),
            envelope=res.get('envelope'), order_spectrum=res.get('order_spectrum'))

    def _release_sk_maps(self, window_start):
        """Fold the SK maps of windows that ended before this window starts into the running average."""
        lam = self.sk_smoothing
        while self._sk_pending and self._sk_pending[0][0] < window_start:
            _, m = self._sk_pending.popleft()
            for k, v in m.items():
                old = self._sk_avg.get(k)
                self._sk_avg[k] = v if old is None else (1 - lam) * old + lam * v
        if len(self._sk_avg) > 5000:
            self._sk_avg.clear()

    def _apply_states(self, bands, rpm):
        st = self.settings
        if self.learning:
            self.baseline.add(rpm, bands)
            self._baseline_count += 1
            if self._baseline_count >= st.baseline_windows:
                self.baseline.freeze()
                self.learning = False
        for name, r in bands.items():
            if not r.evaluated:
                r.state = self.persistence[name].state
                continue
            sev = self._raw_severity(name, r, rpm)
            r.severity = sev
            r.state = self.persistence[name].push(sev)

    def _raw_severity(self, name, r, rpm):
        st = self.settings
        deterministic = name in DETERMINISTIC_BANDS
        if not deterministic and not r.detected:
            return 0
        th = st.thresholds.get(name)
        if th:
            return _level_severity(r.level, th[0], th[1])
        if self.learning:
            return 0
        base = self.baseline.lookup(rpm, name)
        # Against a baseline, a detected band is judged by its level over the healthy median, also when
        # the healthy run detected it only in a minority of windows: judged by the CFAR margin instead,
        # those bands alarmed about 120 times an hour on a healthy simulator run (bench_scores).
        if base is not None and base['level'] > 0:
            return _level_severity(r.level / base['level'], st.baseline_warn_ratio, st.baseline_alarm_ratio)
        if deterministic:
            return 0
        margin_db = 10 * math.log10(max(r.statistic, 1e-300) / max(r.threshold, 1e-300))
        return 2 if margin_db >= st.alarm_margin_db else 1

    # -- baseline I/O -------------------------------------------------------------------------
    def set_baseline(self, d):
        self.baseline = Baseline.from_dict(d)
        self.learning = False

    def reset_states(self):
        for p in self.persistence.values():
            p.reset()
