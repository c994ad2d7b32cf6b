"""The condition-monitoring pipeline: one window → per-band results; streaming per point.

Per window (Randall & Antoni 2011, with calibrated decisions):

1. statistics (RMS, peak, crest factor, kurtosis) of the analysed axis (de-meaned);
2. order tracking: resample the last whole number of axle revolutions at uniform axle angle, a
   multiple of the pinion/axle common period when that keeps ≥ 75 % of the data, so every
   shaft-synchronous line sits exactly on a DFT bin of the order spectrum X;
3. local noise floor of |X|² (block medians over non-synchronous bins) → normalised powers z;
4. gear bands on the order spectrum: mesh 1–3× (single-line test), sidebands m·GMF ± k·f for the
   pinion and the gear family (sum of line powers, Gamma law), wheel flat (coherent power on the
   integer axle orders against the surrounding non-synchronous bins, F law; the strongest order is
   left out, as a flat raises every order alike and one line of other origin, such as an
   outer-race spall's pocket-play cage harmonic on an integer order, must not carry the test);
   wheel polygon (the strongest integer axle order of the searched range that peaks on its bin and
   stands 10 dB above its adjacent orders (a flat raises every order alike), max-of-M test, not evaluated
   without non-synchronous bins for its floor; after step 8 a line that belongs to a detected spall's
   signal model is explained by it);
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
   demodulation band in the order spectrum, at 1/4 of the band's P_fa (3/4 for the SES test); a
   comb detection is explained away by the same rule, by a band detected (envelope or comb) with
   at least its margin over the threshold; a comb-only inner-race detection on lines of the roller's
   family is flagged (``roller_or_inner``) for the streaming monitor to give to the roller on the
   roller's envelope lines over the record (the two combs cannot be told apart);
10. beside a detected polygon, the detections that are its lines (``polygon_explains``: sidebands that
   fail without the polygon's lines, bearing bands whose significant lines all lie within the slip
   tolerance of them; its fundamental the order or a bouncing contact's subharmonic), which the
   streaming monitor explains by the polygon when the polygon is flagged.

Streaming (``loco_vib.monitor.streaming.PointMonitor``) buffers blocks and speed samples, runs the
sensor check (``sensor_check``) and turns window results into states with k-of-n persistence,
thresholds or a learned healthy baseline. Settings and result types: ``report``.
"""
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import fft as sfft

from loco_vib.monitor import detection, envelope, kurtogram, order_tracking, spectra
from loco_vib.monitor.bands import (BAND_NAMES, DETERMINISTIC_BANDS, ENVELOPE_BANDS, CatalogueInputs, Term, band_specs,
                                    sideband_families, sideband_terms)
from loco_vib.monitor.report import BandResult, MonitorSettings

COMB_BANDS = ('bearing_outer_race', 'bearing_inner_race', 'bearing_roller')
COMB_SHARE = 0.25
# A polygon's line is order-tracked onto its integer-order bin, whose neighbours hold only the floor; a line of
# other origin near the order (a cage harmonic 0.08 orders off) peaks on a neighbour and leaks into it. A line
# within 0.2 bins of the bin has its neighbours at least 16 times weaker (sinc²); below 4 times: not on the order.
POLYGON_LEAK_RATIO = 4.0
# A polygon is one order; a comb of integer orders (a flat's impacts, before or after the flat band detects it:
# 11 polygon alarms beside braking_wheel_flat's flat while the flat band did not yet) follows the structure's
# response, smooth from one order to the next. A polygon's line stands this far (10 dB, assumed) above both
# adjacent integer orders.
POLYGON_COMB_RATIO = 10.0
# Non-synchronous bins among the searched orders the polygon test needs for its floor (the sidebands' test needs 20).
POLYGON_MIN_FLOOR_BINS = 20
# A severe polygon lifts the wheel off the rail on its crests and the contact bounces: it opens on every 2nd or 4th
# wave (period doubling), so the response holds the subharmonics N/2 and N/4 and their harmonics
# (wheel_polygon_growth at 2400 rpm, 47 µm: z 7840 at order 11 and 13948 at 16.5 beside the 22nd-order polygon).
# The divisors tried, in turn, on the polygon's order (_polygon_fundamental).
POLYGON_SUBHARMONICS = (2, 3)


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


@lru_cache(maxsize=4096)
def _harmonic(n):
    """The n-th harmonic number Σ_{j=1..n} 1/j: the null mean of the maximum of n Exp(1) bins."""
    return sum(1.0 / j for j in range(1, n + 1))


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
        null_mean += _harmonic(n)
    thr = detection.max_sum_threshold(ns, pfa)
    return stat, thr, null_mean, arg


@dataclass
class _OrderSpectrum:
    """The order-tracked window of one analysis (step 2-3): n_rev revolutions at axle_hz, its DFT X,
    power P, noise floor and normalised power z = P/floor, amplitude amp (m/s²), the synchronous
    bins (and dilated by ±1), bins nb, resampled length L, resolution hz_per_bin, the P_fa."""
    n_rev: int
    axle_hz: float
    X: np.ndarray
    P: np.ndarray
    z: np.ndarray
    floor: np.ndarray
    amp: np.ndarray
    sync: np.ndarray
    sync_dil: np.ndarray
    exact_sync: bool
    step: float
    nb: int
    L: int
    hz_per_bin: float
    pfa: float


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

        Returns dict(evaluated, note, axle_hz, bands, demod_band_hz, demod_sk, comb_only, roller_or_inner (an
        inner-race comb the roller may explain), polygon_explains (the bands a flagged polygon explains), spectra...).
        """
        st = self.settings
        fs = float(sample_rate_hz)
        x = np.asarray(x, dtype=float)
        theta = np.asarray(theta, dtype=float)
        revs = order_tracking.revolutions(theta)
        axle_hz = revs * fs / x.size if x.size else 0.0
        res = {'stats': spectra.time_stats(x), 'evaluated': False, 'note': '', 'axle_hz': axle_hz,
               'bands': self._empty(axle_hz), 'demod_band_hz': (), 'demod_sk': float('nan')}
        if want_spectra:
            res['spectrum_hz'], res['spectrum'] = spectra.amplitude_spectrum(
                x, fs, nperseg=min(x.size, 4096), max_points=st.max_plot_points)
        if not np.all(np.diff(theta) > 0):
            res['note'] = 'shaft not turning forward in this window'
            return res
        if revs < st.min_revs:
            res['note'] = f'speed too low: {revs:.2f} axle revolutions in the window (< {st.min_revs:g})'
            return res
        o = self._order_spectrum(x, fs, theta, revs)                   # steps 2-3
        res['axle_hz'] = o.axle_hz
        bands = res['bands']
        for name, b in bands.items():
            if name != 'bearing_resonance':
                b.freq_hz = float(self.specs[name].order * o.axle_hz)
        self._mesh_bands(o, bands)                                    # 4a
        polygon = self._wheel_polygon(bands['wheel_polygon'], o)      # 4b
        fund = self._polygon_fundamental(o, polygon)
        self._wheel_flat(bands['wheel_flat'], o.z, o.P, o.floor, o.sync_dil, o.n_rev, o.axle_hz, o.L, o.nb,
                         o.pfa, fund)
        explains = set()                                              # what a flagged polygon explains (10)
        self._sideband_band(o, bands, fund, explains)                 # 4c
        Xr = self._residual(o)                                        # 5
        self._resonance_band(o, Xr, bands)                            # 6
        d0, dw = self._demod_band(o, Xr, fs, res, sk_prior)           # 7
        res['evaluated'] = True
        if dw < 16:
            res['note'] = 'demodulation band too narrow at this speed'
            return res
        lines = {}                                                    # detected bearing bands' significant lines
        env, ses_margins = self._envelope_bands(o, Xr, d0, dw, bands, lines)    # 8
        res['ses_z'], res['ses_bins_per_order'] = env[3], o.n_rev     # for the long-record evidence
        res['comb_only'], res['roller_or_inner'] = self._impact_combs(o, d0, dw, bands, ses_margins, lines)   # 8b
        self._explain_polygon(o, bands)                               # 8c
        if bands['wheel_polygon'].detected:                           # 10
            explains |= {n for n, orders in lines.items() if bands[n].detected and self._on_polygon(orders, fund)}
        res['polygon_explains'] = tuple(sorted(explains)) if bands['wheel_polygon'].detected else ()
        if want_spectra:
            self._plot_spectra(o, env, res)
        return res

    def _order_spectrum(self, x, fs, theta, revs):
        """Steps 2-3: resample the window at uniform axle angle over a whole number of revolutions (a
        multiple of the common period when that keeps ≥ 75 % of the data), its DFT, the synchronous
        bins and the local noise floor. Returns an _OrderSpectrum."""
        st = self.settings
        inst_hz = np.diff(theta) * fs / (2 * math.pi)
        n_rev = int(math.floor(revs))
        nd = (int(math.floor(revs / self._den))) * self._den
        if nd >= 1 and nd >= 0.75 * revs:
            n_rev = nd
        S = order_tracking.choose_samples_per_rev(fs, float(inst_hz.max()), n_rev)
        xr, tr = order_tracking.resample_to_angle(x, fs, theta, n_rev, S)
        span = (tr[-1] - tr[0]) * tr.size / (tr.size - 1)
        axle_hz = n_rev / span
        xr = xr - xr.mean()
        X = sfft.rfft(xr)
        P = X.real * X.real + X.imag * X.imag
        nb = P.size
        # synchronous bins (multiples of 1/den orders)
        sync = np.zeros(nb, bool)
        step = n_rev / self._den
        pos = np.arange(0.0, nb, step)
        sync[np.floor(pos + 1e-9).astype(int).clip(0, nb - 1)] = True
        sync[np.ceil(pos - 1e-9).astype(int).clip(0, nb - 1)] = True
        sync_dil = sync.copy()
        sync_dil[1:] |= sync[:-1]
        sync_dil[:-1] |= sync[1:]
        floor = spectra.robust_floor(P, exclude=sync_dil, block=256)
        return _OrderSpectrum(n_rev=n_rev, axle_hz=axle_hz, X=X, P=P, z=P / floor, floor=floor,
                              amp=2.0 * np.sqrt(P) / xr.size, sync=sync, sync_dil=sync_dil,
                              exact_sync=abs(step - round(step)) < 1e-9, step=step, nb=nb, L=xr.size,
                              hz_per_bin=axle_hz / n_rev, pfa=st.false_alarm_probability)

    def _mesh_bands(self, o, bands):
        """4a: mesh harmonics, single-line test on the order spectrum."""
        for name in DETERMINISTIC_BANDS:
            a, b = _window_bins(self.specs[name].order * o.n_rev, 0.0, False)
            if b >= o.nb - 1:
                continue
            i = a + int(np.argmax(o.z[a:b + 1]))
            br = bands[name]
            br.evaluated = True
            br.statistic = float(o.z[i])
            br.threshold = detection.max_sum_threshold([b - a + 1], o.pfa)
            br.detected = bool(o.z[i] > br.threshold)
            br.level = float(2.0 * math.sqrt(max(o.P[i] - o.floor[i], 0.0)) / o.L)
            br.snr_db = _snr_db(o.z[i], 1.0)
            br.freq_hz = float(i * o.hz_per_bin)

    def _sideband_band(self, o, bands, polygon_fund=None, explains=None):
        """4c: sidebands, pinion and gear families (Bonferroni over the two), F test against the
        non-synchronous bins around the mesh harmonics. A detected wheel flat raises every integer
        axle order, so the gear family is judged relative to that comb ("explained away"). With a detected
        polygon (``polygon_fund``: its fundamental, _polygon_fundamental), a detection whose family fails
        its test without the sidebands that are the polygon's lines (m·z2 ± h·N: 63 + 3 = 66 = 3 × 22)
        goes into ``explains``, for the streaming monitor to explain by a flagged polygon."""
        flat = bands['wheel_flat']
        z, n_rev, nb = o.z, o.n_rev, o.nb
        best = None
        gmf = self._z2
        for fam, spacing, terms in self._sideband_specs:
            wins = _term_windows(terms, spacing, n_rev, 0.0, 1, nb - 1)
            if len(wins) < 2:
                continue
            num = np.asarray(sorted({j for a_, b_, _t in wins for j in range(a_, b_ + 1)}), dtype=int)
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
            ref = ref[~o.sync_dil[ref]]
            ref = np.setdiff1d(ref, num, assume_unique=False)
            if ref.size < 20:
                continue
            cref = float(z[ref].mean())
            stat = float(z[num].mean() / cref)
            if fam == 'gear' and flat.detected and flat.statistic > 1:
                stat /= flat.statistic
            thr = detection.f_threshold(num.size, ref.size, o.pfa / len(self._sideband_specs))
            rest_margin = 0.0                # the test without the sidebands that are a polygon's lines
            if polygon_fund is not None:
                rest = num[~self._polygon_family(num / n_rev, polygon_fund)]
                if rest.size:
                    stat_r = stat * float(z[rest].mean() / z[num].mean())      # the same flat scaling
                    rest_margin = stat_r / detection.f_threshold(rest.size, ref.size, o.pfa / len(self._sideband_specs))
            excess = np.maximum(o.P[num] - cref * o.floor[num], 0.0)
            lvl = math.sqrt(2.0 * float(excess.sum())) / o.L
            cand = (stat / thr, spacing, stat, thr, lvl, rest_margin)
            if best is None or cand[0] > best[0]:
                best = cand
        if best is not None:
            _, spacing, stat, thr, lvl, rest_margin = best
            br = bands['gear_sidebands']
            br.evaluated = True
            br.statistic, br.threshold = stat, thr
            br.detected = bool(stat > thr)
            br.level = float(lvl)
            br.snr_db = 10 * math.log10(max(stat, 1e-12))
            br.freq_hz = float(spacing * o.axle_hz)
            if br.detected and polygon_fund is not None and explains is not None and rest_margin <= 1.0:
                explains.add('gear_sidebands')

    def _residual(self, o):
        """5: the order spectrum without the deterministic content (synchronous bins zeroed), and the
        leakage of strong synchronous lines (imperfect speed signal): neighbours within
        ±min(2, (spacing-1)/2) bins of a significant synchronous line, themselves significant and
        weaker than that line. Lines of other origin (a slip-free bearing comb) are kept."""
        st = self.settings
        z, sync, nb = o.z, o.sync, o.nb
        Xr = o.X.copy()
        if o.exact_sync:
            Xr[sync] = 0.0
        else:
            Xr[sync & (z > st.removal_threshold)] = 0.0
        reach = int(min(2, (o.step - 1) // 2))
        strong = np.flatnonzero(sync & (z > st.removal_threshold))
        for d in range(1, reach + 1):
            for sgn in (-1, 1):
                nbr = strong + sgn * d
                ok = (nbr > 0) & (nbr < nb)
                nbr, src = nbr[ok], strong[ok]
                leak = (z[nbr] > st.removal_threshold) & (o.P[nbr] < o.P[src]) & ~sync[nbr]
                Xr[nbr[leak]] = 0.0
        Xr[0] = 0.0
        return Xr

    def _resonance_band(self, o, Xr, bands):
        """6: impulsiveness (spectral kurtosis test) of the residual in the bearing resonance band."""
        fres, bw = self.inputs.bearing_resonance_hz, self.inputs.resonance_bandwidth_hz
        P, nb = o.P, o.nb
        j0 = max(int(round((fres - bw / 2) / o.hz_per_bin)), 1)
        j1 = min(int(round((fres + bw / 2) / o.hz_per_bin)), nb - 1)
        br = bands['bearing_resonance']
        if j1 - j0 < 16:
            return
        sk, thr = kurtogram.sk_test(Xr[j0:j1], o.pfa)
        band_p = P[j0:j1] * (Xr[j0:j1] != 0)
        w = j1 - j0
        fl0, fl1 = max(1, j0 - w), min(nb - 1, j1 + w)
        flank = np.concatenate((P[fl0:j0], P[j1:fl1]))
        flank = flank[np.concatenate((~o.sync_dil[fl0:j0], ~o.sync_dil[j1:fl1]))]
        br.evaluated = True
        br.statistic, br.threshold = float(sk), float(thr)
        br.detected = bool(sk > thr)
        br.level = float(math.sqrt(2.0 * float(band_p.sum())) / o.L)
        nz = band_p[band_p > 0]
        if flank.size and nz.size:
            br.snr_db = 10 * math.log10(max(float(nz.mean()), 1e-300) /
                                        max(float(np.median(flank) / spectra.LN2), 1e-300))
        br.freq_hz = float(fres)

    def _demod_band(self, o, Xr, fs, res, sk_prior):
        """7: the demodulation band as bins (d0, width). In kurtogram mode the band is the best of the
        SK map averaged over earlier, non-overlapping windows (``sk_prior``), so its choice is
        independent of the data it is tested on (choosing on the same data would bias the SES
        statistics upwards); the SK map of this window goes to res['sk_map'] for that average.
        Without a prior: the resonance band. Sets res['demod_band_hz'] and res['demod_sk']."""
        st = self.settings
        fres, bw = self.inputs.bearing_resonance_hz, self.inputs.resonance_bandwidth_hz
        alpha_max_hz = self._alpha_max_order * o.axle_hz
        min_bw_hz = kurtogram.quantized_bandwidth(max(st.min_demod_bandwidth_hz, 1.5 * alpha_max_hz))
        res_band = (fres - max(bw, min_bw_hz) / 2, fres + max(bw, min_bw_hz) / 2)
        if st.demod_band == 'kurtogram':
            lo_hz, hi_hz = st.demod_search_hz
            hi_hz = min(0.4 * fs, 12000.0) if hi_hz is None else min(float(hi_hz), 0.45 * fs)
            grid = kurtogram.candidate_grid(float(lo_hz), hi_hz, min_bw_hz)
            res['sk_map'] = kurtogram.sk_map(Xr, o.hz_per_bin, grid)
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
        d0 = max(1, int(round(lo_hz / o.hz_per_bin)))
        d1 = min(o.nb - 1, int(round(hi_hz / o.hz_per_bin)))
        dw = d1 - d0
        if dw >= 16:
            res['demod_band_hz'] = (d0 * o.hz_per_bin, (d0 + dw) * o.hz_per_bin)
            res['demod_sk'] = float(kurtogram.band_sk(Xr[d0:d0 + dw]))
        return d0, dw

    def _envelope_bands(self, o, Xr, d0, dw, bands, lines=None):
        """8: squared-envelope spectrum of the demodulation band and every bearing band on it (sum of
        the maximum normalised powers within the slip tolerance of its lines), then "explained away".
        Returns the SES pieces the plots need, (S, band mean square, k_max, normalised SES z of
        bins 0..k_max: NaN outside 1..k_max), and the margins of the detections that stand; ``lines``
        gets {band: the orders of its significant SES lines} of every detected band."""
        st = self.settings
        pfa = o.pfa
        env_lines = {}
        S_, F_, _e = envelope.ses(Xr[d0:d0 + dw])
        n_ses = o.n_rev
        k_max = int(0.75 * dw)
        zs, c = envelope.normalized_ses(S_, F_, 1, k_max)
        band_ms = 2.0 * float(S_[0].real) / (o.L * o.L)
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
                self._measured_frequency(br, wins, zs, n_ses, o.axle_hz)
        margins = self._explain_away(bands, env_lines, zs, n_ses, k_max, pfa)
        if lines is not None:
            lines.update({n: [k / n_ses for k in self._significant(env_lines[n], zs, pfa)]
                          for n in env_lines if bands[n].detected})
        return (S_, band_ms, k_max, zs[:k_max + 1]), margins

    @staticmethod
    def _significant(env_line, zs, pfa):
        """The SES bins of a band's lines (``env_lines`` entry: windows, argmax bins) that stand alone at the
        single-window threshold; the strongest when none does."""
        wins, arg = env_line
        merged = detection.merge_windows([(a, b) for a, b, _ in wins])
        sig = [k for (a, b), k in zip(merged, arg) if zs[k] > detection.max_sum_threshold([b - a + 1], pfa)]
        return sig or [arg[int(np.argmax([zs[k] for k in arg]))]]

    @staticmethod
    def _measured_frequency(br, wins, zs, n_ses, axle_hz):
        """A detected band's fundamental from its strongest line with an h > 0 harmonic term."""
        best_k, best_z, best_t = None, -1.0, None
        for a, b, term in wins:
            seg = zs[a:b + 1]
            i = int(np.argmax(seg))
            if seg[i] > best_z and term.h > 0:
                best_k, best_z, best_t = a + i, float(seg[i]), term
        if best_t is not None:
            br.freq_hz = float((best_k / n_ses - best_t.shift) / best_t.h * axle_hz)

    def _impact_combs(self, o, d0, dw, bands, ses_margins, lines=None):
        """8b: slip-free impact combs. Impacts at a strictly periodic angle (no slip, as in a
        deterministic simulation) make a handful of sharp lines at h × (fault order) across the
        demodulation band; the random-phase SES floor is built from those same lines and cannot see
        them. Test the lines themselves in the order spectrum (before the removal of the synchronous
        content, synchronous bins excluded). The band's P_fa is split: 3/4 for the SES test, 1/4 for
        the comb test (Bonferroni). ``ses_margins``: {band: statistic / threshold} of the envelope
        detections that stand (``_explain_away``). Returns the bands detected by their comb alone (their
        significant lines, orders, go into ``lines``) and ``_roller_or_inner``'s finding."""
        comb_hits = {}
        zc = np.where(o.sync_dil, 0.0, o.z)          # the searched bins' z (synchronous bins excluded)
        for name in COMB_BANDS:
            hit = self._comb_test(o, zc, name, d0, dw, bands[name])
            if hit is not None:
                comb_hits[name] = hit
        self._explain_combs(o, d0, dw, bands, comb_hits, ses_margins)
        roller_comb = bands['bearing_roller'].severity == -1
        comb_only = set()
        for name in COMB_BANDS:
            if bands[name].severity == -1:
                bands[name].severity = 0
                if bands[name].detected:
                    comb_only.add(name)
                    if lines is not None:
                        lines[name] = [j / o.n_rev for j in comb_hits[name][1]]
        return comb_only, self._roller_or_inner(o, d0, dw, bands, comb_hits, comb_only, roller_comb)

    def _roller_or_inner(self, o, d0, dw, bands, comb_hits, comb_only, roller_comb):
        """Whether this window's inner-race detection may be a roller spall's (None, or {'roller_comb_only': whether
        the roller's detection is by its comb alone}), for the streaming monitor to decide on the roller's
        evidence over the record (``LongRecordEvidence.roller_explains_inner``). Flagged when the inner race is
        detected by its comb alone, its significant lines all lie within the slip tolerance of the roller's
        line family, and the roller is detected (envelope or comb) or its comb was explained by the inner race.
        A roller spall strikes the two races in turn, so its impacts repeat once a spin turn and its comb holds
        every BSF multiple, the odd ones too; 3×BSF lies 0.6 % from BPFI on the default bearing, and across the
        demodulation band (70-137 axle orders at 3200 rpm) both families, with their sidebands (± k axle
        orders, ± k·FTF), are denser than the slip tolerance: the order spectrum alone cannot tell them apart,
        and the inner race's comb (every third BSF multiple) was the stronger in the roller runs of bench_scores
        (margins 27-88 against 23-72), explaining the roller away."""
        inner, roller = bands['bearing_inner_race'], bands['bearing_roller']
        if 'bearing_inner_race' not in comb_only or 'bearing_inner_race' not in comb_hits:
            return None
        if not (roller.detected or (roller_comb and roller.explained_by == 'bearing_inner_race')):
            return None
        if not self._covered('bearing_roller', [j / o.n_rev for j in comb_hits['bearing_inner_race'][1]], o.n_rev,
                             (d0 + dw) / o.n_rev):
            return None
        return {'roller_comb_only': bool(roller_comb)}

    def _comb_test(self, o, zc, name, d0, dw, br):
        """The comb test of one bearing band on zc, the order spectrum's z with its synchronous bins
        (dilated) zeroed; (margin, significant line bins) when it fires."""
        st = self.settings
        pfa, n_rev, sync_dil = o.pfa, o.n_rev, o.sync_dil
        order = self.specs[name].order
        h0 = int(math.ceil(d0 / (order * n_rev)))
        h1 = int(math.floor((d0 + dw) / (order * n_rev)))
        wins = []
        for h in range(max(h0, 1), h1 + 1):
            a_ = int(math.floor(h * order * n_rev * (1 - st.slip_tolerance)))
            b_ = int(math.ceil(h * order * n_rev * (1 + st.slip_tolerance)))
            if a_ >= d0 and b_ < d0 + dw:
                wins.append((a_, b_))
        if len(wins) < 2:
            return None
        stat_c, ns, arg_c, null_c = 0.0, [], [], 0.0
        for a_, b_ in detection.merge_windows(wins):
            nv = int(np.count_nonzero(~sync_dil[a_:b_ + 1]))   # only the bins actually searched
            if nv == 0:
                continue
            i = int(np.argmax(zc[a_:b_ + 1]))
            stat_c += float(zc[a_ + i])
            arg_c.append(a_ + i)
            ns.append(nv)
            null_c += _harmonic(nv)
        if len(ns) < 2:
            return None
        thr_c = detection.max_sum_threshold(ns, pfa * COMB_SHARE)
        if not stat_c > thr_c:
            return None
        t1 = detection.max_sum_threshold([1], pfa)
        hit = (stat_c / thr_c, [j for j in arg_c if zc[j] > t1] or [arg_c[int(np.argmax(zc[arg_c]))]])
        if not br.detected:
            br.detected = True
            br.evaluated = True
            br.statistic, br.threshold = stat_c, thr_c
            br.snr_db = _snr_db(stat_c, null_c)
            excess = sum(max(o.P[j] - o.floor[j], 0.0) for j in arg_c)
            br.level = float(math.sqrt(2.0 * excess) / o.L)
            br.explained_by = ''
            br.freq_hz = float(order * o.axle_hz)
            br.severity = -1                 # marks a comb-only detection for _explain_combs
        return hit

    def _explain_combs(self, o, d0, dw, bands, comb_hits, ses_margins):
        """A comb-only detection whose significant lines all belong to the line family (harmonics and
        modulation sidebands) of a band detected with at least its margin over the threshold (by the
        envelope test or by a stronger comb) is explained by that band. Margins decide against an
        envelope detection too: a roller spall's comb (margin 5-9 on the simulator) was explained away
        by the cage envelope detection its own FTF modulation raised (margin 1-2), so the roller was
        missed while the cage alarmed (bench_scores, tuning seeds). Envelope detections are not
        explained by combs: on healthy simulator runs the inner-race and roller combs fire in most
        windows (margins 2-6, on lines near 8×BPFI at 3200 rpm, where two lightly damped bending modes
        sit), and an outer-race spall was then explained away by them (tried, not kept)."""
        n_rev = o.n_rev
        o_max = (d0 + dw) / n_rev
        margin = dict(ses_margins)
        margin.update({n: m for n, (m, _) in comb_hits.items() if bands[n].severity == -1})
        for nb_, (m_b, lines_b) in sorted(comb_hits.items(), key=lambda kv: kv[1][0]):
            if bands[nb_].severity != -1:
                continue
            for na, m_a in margin.items():
                if na == nb_ or not bands[na].detected or m_a < m_b:
                    continue
                if self._covered(na, [j / n_rev for j in lines_b], n_rev, o_max):
                    bands[nb_].detected = False
                    bands[nb_].explained_by = na
                    break

    def free_of(self, other, n_ses, k_max, other_order=None):
        """(k_max + 1,) bool over SES bins 0..k_max (``n_ses`` bins per axle order): True where no line of
        band ``other``'s family (``_line_family``) reaches: what is left holds lines only another band
        makes (beside an outer-race spall, 3×BPFI lies 1.7 % above 4×BPFO, and the roller's 2×BSF + FTF
        sideband 0.32 orders from BPFO). With ``other_order``, the measured fundamental of ``other``
        (axle orders), a line reaches 1.5 bins of leakage plus the measurement's half bin times its
        harmonic number; without, the slip tolerance and 1.5 bins."""
        tol = self.settings.slip_tolerance
        k = np.arange(k_max + 1)
        free = np.ones(k_max + 1, bool)
        for line in self._line_family(other, 0, n_ses, o_max=k_max / n_ses, measured_carrier=other_order):
            reach = 1.5 + 0.5 * line / other_order if other_order else tol * line * n_ses + 1.5
            free &= np.abs(k - line * n_ses) > reach
        return free

    def common_slip_lines(self, name, n_ses, k_max, free, locked=(), terms=None):
        """[bin indices]: one set per common slip of bearing band ``name``'s lines (``terms``, in units of its
        order; default its catalogue terms), on a grid of slip factors ρ over 1 ± the slip tolerance in steps
        that move its highest slipping line by one bin.
        A bearing's lines slip together: every term's h × order is scaled by the same ρ, its shift
        (sideband spacing) is not. ``locked``: lines that do not slip (axle orders), added to every set.
        Bins outside 1..k_max or not ``free`` ((k_max + 1,) bool) are left out; empty sets dropped."""
        spec = self.specs[name]
        terms = spec.terms if terms is None else terms
        carriers = [t.h * spec.order * n_ses for t in terms if t.slips and t.h > 0]
        tol = self.settings.slip_tolerance
        steps = int(math.ceil(tol * max(carriers, default=0.0)))
        out = []
        for rho in 1.0 + tol * np.linspace(-1.0, 1.0, 2 * steps + 1):
            pos = [(t.h * spec.order * (rho if t.slips else 1.0) + t.shift) * n_ses for t in terms]
            pos += [o * n_ses for o in locked]
            k = np.unique(np.rint(pos).astype(int))
            k = k[(k >= 1) & (k <= k_max)]
            k = k[free[k]]
            if k.size:
                out.append(k)
        return out

    def roller_own_terms(self, max_order):
        """The roller spall's envelope lines an inner-race spall does not make, as Terms of the roller band
        (units of 2×BSF): the 2×BSF harmonics up to ``max_order`` (axle orders) farther than the slip
        tolerance from every BPFI harmonic, each with its ± FTF sidebands (the load zone at the cage rate).
        On the default machine's axle bearing 6×BSF and 12×BSF are left out (0.6 % from 2×BPFI and 4×BPFI):
        2, 4, 8, 10×BSF."""
        b, tol = self.inputs.bearing, self.settings.slip_tolerance
        carrier, bpfi, ftf = 2 * b.bsf_order, b.bpfi_order, b.ftf_order
        out = []
        for h in range(1, int(max_order / carrier) + 1):
            x = h * carrier
            if abs(x - bpfi * max(round(x / bpfi), 1)) <= tol * x:
                continue
            out += [Term(h), Term(h, -ftf), Term(h, ftf)]
        return tuple(out)

    def _covered(self, name, orders, n_rev, o_max):
        """Every order of ``orders`` lies within max(1.5 bins, slip tolerance) of a line of band
        ``name``'s signal model (``_line_family`` up to o_max)."""
        fam = self._line_family(name, 0, n_rev, o_max=o_max)
        tol = self.settings.slip_tolerance
        return bool(fam.size) and all(float(np.min(np.abs(fam - x))) <= max(1.5 / n_rev, tol * x) for x in orders)

    def _plot_spectra(self, o, env, res):
        """The envelope spectrum and the order spectrum, max-hold decimated for plotting."""
        st = self.settings
        S_, band_ms, k_max, _z = env
        kk = np.arange(1, k_max + 1)
        ses = band_ms * np.abs(S_[kk]) / max(float(S_[0].real), 1e-300)
        res['envelope_hz'], res['envelope'] = spectra.max_hold(kk * o.hz_per_bin, ses, st.max_plot_points)
        oo, aa = spectra.max_hold(np.arange(o.nb) / o.n_rev, o.amp, 4 * st.max_plot_points)
        res['order_spectrum'] = {'order': oo, 'amplitude': aa}

    def _line_family(self, name, k_max, n_rev, o_max=None, measured_carrier=None):
        """Orders of all lines the signal model of bearing band ``name`` predicts up to k_max bins
        (or up to the order o_max): carrier harmonics and their modulation sidebands; with
        ``measured_carrier`` (axle orders) that carrier instead of the catalogue's."""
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
        carrier = measured_carrier or carrier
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
        falls into every other window; a roller fault's FTF modulation shows as cage lines).
        Returns {band: margin (statistic / threshold)} of the detections that stand."""
        det = [n for n in ENVELOPE_BANDS if bands[n].detected and n in env_lines]
        margin = {n: bands[n].statistic / bands[n].threshold for n in det}
        for nb_ in sorted(det, key=lambda n: margin[n]) if len(det) > 1 else ():
            sig = self._significant(env_lines[nb_], zs, pfa)
            for na in det:
                if na == nb_ or margin[na] < margin[nb_] or not bands[na].detected:
                    continue
                if self._covered(na, [k / n_rev for k in sig], n_rev, k_max / n_rev):
                    bands[nb_].detected = False
                    bands[nb_].explained_by = na
                    break
        return {n: m for n, m in margin.items() if bands[n].detected}

    def _wheel_polygon(self, br, o):
        """4b: a polygon of order N is one line at N axle orders (exactly on bin N·n_rev): the strongest of the
        searched orders that peak on their bin (POLYGON_LEAK_RATIO over both neighbouring bins) and stand alone
        (POLYGON_COMB_RATIO over both adjacent integer orders: not a flat's comb), against the local floor,
        max-of-M exponential law (conservative: under noise the two conditions only lower the rate).
        level: the line's amplitude (m/s²) over the floor; freq_hz: its frequency. Returns the detected order
        or None."""
        lo, hi = self.inputs.polygon_orders
        ks = np.arange(lo, min(hi, (o.nb - 2) // o.n_rev) + 1)
        # a pinion harmonic on an integer order (9, 18, 27, 36 axle orders with z2/z1 = 4.5) is the gear's
        # too: a cracked tooth raises it long before its sidebands are detected (tooth_crack_growth), so
        # a polygon of that order cannot be told from the gear and is not searched
        ks = ks[~self._pinion_orders(ks)]
        if ks.size < 2:
            return
        # the floor must be the noise's: with no non-synchronous bins among the searched orders (fewer than 8
        # axle revolutions, a 1 s window below 2160 motor rpm here: the 1/2-order synchronous grid ±1 bin covers
        # every bin) it is the median of the synchronous lines themselves, and a spall's slipping harmonic near an
        # integer order (4 × BPFO = 28.86 beside order 29 while coasting in outer_race_spall_growth) stood 10^6
        # over it; like the flat's and the sidebands' tests, the band is then not evaluated
        if np.count_nonzero(~o.sync_dil[(ks[0] - 1) * o.n_rev:(ks[-1] + 1) * o.n_rev + 1]) < POLYGON_MIN_FLOOR_BINS:
            return
        bins = ks * o.n_rev
        z_orders = o.z[bins]
        on_order = z_orders >= POLYGON_LEAK_RATIO * np.maximum(o.z[bins - 1], o.z[bins + 1])
        adjacent = np.maximum(o.z[bins - o.n_rev], o.z[np.minimum(bins + o.n_rev, o.nb - 1)])
        single = z_orders > POLYGON_COMB_RATIO * adjacent
        zk = np.where(on_order & single, z_orders, 0.0)
        # no order qualifies (healthy): the level is the strongest order's, so a baseline has a level to judge by
        i = int(np.argmax(zk)) if zk.max() > 0 else int(np.argmax(z_orders))
        j = int(ks[i] * o.n_rev)
        br.evaluated = True
        br.statistic = float(zk[i])
        br.threshold = detection.max_sum_threshold([ks.size], o.pfa)
        br.detected = bool(zk[i] > br.threshold)
        br.level = float(2.0 * math.sqrt(max(o.P[j] - o.floor[j], 0.0)) / o.L)
        br.snr_db = _snr_db(zk[i], 1.0)
        br.freq_hz = float(ks[i] * o.axle_hz)
        return int(ks[i]) if br.detected else None

    def _pinion_orders(self, ks):
        """Which integer axle orders ``ks`` are harmonics of the pinion's rotation (k·z2/z1 integer)."""
        return (ks * self._z1) % self._z2 == 0

    def _polygon_fundamental(self, o, polygon):
        """The fundamental (axle orders) of a detected polygon's lines: its order N, or a subharmonic when the
        contact bounces. From f = N: while a line at k·f/q (q = 2 or 3, k < 2q not a multiple of q, f/q at
        least 2 orders) stands as a polygon's line must (on its bin, alone among the integer orders, over the
        single-line threshold), f becomes f/q (22 → 11 → 5.5 in wheel_polygon_growth at 2400 rpm, also from a
        window whose strongest qualifying line was 33). None without a polygon."""
        if polygon is None:
            return None
        t1 = detection.max_sum_threshold([1], o.pfa)

        def stands(order):
            pos = order * o.n_rev
            j = int(round(pos))
            if abs(pos - j) > 1e-6 or j - o.n_rev < 1 or j + o.n_rev >= o.nb:
                return False
            zj = o.z[j]
            return bool(zj > t1 and zj >= POLYGON_LEAK_RATIO * max(o.z[j - 1], o.z[j + 1])
                        and zj > POLYGON_COMB_RATIO * max(o.z[j - o.n_rev], o.z[j + o.n_rev]))
        f = float(polygon)
        while True:
            for q in POLYGON_SUBHARMONICS:
                if f / q >= 2.0 and any(stands(k * f / q) for k in range(1, 2 * q) if k % q):
                    f /= q
                    break
            else:
                return f

    def _polygon_lines(self, fund, o_max):
        """The orders (array) of a polygon's lines up to o_max, their fundamental ``fund`` (_polygon_fundamental):
        h·fund and their intermodulation with the mesh, m·z2 ± h·fund."""
        h = np.arange(1, int(o_max / fund) + 2) * fund
        lines = np.concatenate([h] + [m * self._z2 + s * h for m in range(1, int(o_max) // self._z2 + 2)
                                      for s in (-1, 1)])
        return np.unique(lines[(lines > 0) & (lines <= o_max + 1e-6)])

    def _polygon_distance(self, orders, fund):
        """Distance (axle orders, array) of each of ``orders`` to the nearest line of the polygon family."""
        orders = np.asarray(orders, dtype=float)
        lines = self._polygon_lines(fund, float(orders.max()) + fund)
        return np.min(np.abs(orders[:, None] - lines[None, :]), axis=1)

    def _polygon_family(self, orders, fund):
        """Which ``orders`` (axle orders, array) are lines of the polygon family of fundamental ``fund`` (None: none)."""
        orders = np.asarray(orders, dtype=float)
        if fund is None or orders.size == 0:
            return np.zeros(orders.shape, bool)
        return self._polygon_distance(orders, fund) < 1e-6

    def _on_polygon(self, orders, fund):
        """Every order of ``orders`` (a bearing band's significant lines) lies within the slip tolerance (at least
        0.1 orders) of a line of the polygon family of fundamental ``fund``: a severe polygon's high harmonics
        are not sharp (the contact opens and recloses irregularly), and beside the rotor's bending modes they
        spread as far as a bearing line is searched for (wheel_polygon_growth at 2400 rpm: ±0.75 orders round
        99 and 110 axle orders, within 2 % of them)."""
        if fund is None or not len(orders):
            return False
        x = np.asarray(orders, dtype=float)
        return bool(np.all(self._polygon_distance(x, fund) <= np.maximum(0.1, self.settings.slip_tolerance * x)))

    def _explain_polygon(self, o, bands):
        """8c: a polygon line that is also a line of a detected spall's family (carrier as measured in this
        window) within 1.5 bins is explained by it (beside an outer-race spall at 3200 rpm: 4 × BPFO on
        order 29, and a roller spall's on 28). The pinion's harmonics, a cracked tooth's lines, are not
        searched at all (_wheel_polygon)."""
        br = bands['wheel_polygon']
        if not br.detected:
            return
        order = br.freq_hz / o.axle_hz
        for name in COMB_BANDS:
            spall = bands[name]
            if not spall.detected:
                continue
            fam = self._line_family(name, 0, o.n_rev, o_max=order + 1.0, measured_carrier=spall.freq_hz / o.axle_hz)
            if fam.size and float(np.min(np.abs(fam - order))) <= 1.5 / o.n_rev:
                br.detected, br.explained_by = False, name
                return

    def _wheel_flat(self, br, z, P, floor, sync_dil, n_rev, axle_hz, L, nb, pfa, polygon=None):
        """4b: the flat's comb test (see the module docstring). ``polygon``: a detected polygon's order; a flat
        detected with it is explained by it when the test fails without the polygon's lines (its harmonics and
        their intermodulation with the mesh, m·z2 ± h·N; a 10 µm 20th-order polygon carried the test)."""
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
        ks = ks[~near_mesh & ~self._pinion_orders(ks)]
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
        # A flat's impact is broadband: it raises every integer order alike. The strongest order is
        # left out, so that one line of other origin sitting on an integer order cannot carry the
        # test alone (beside an outer-race spall: the pocket-play cage harmonic 181·FTF, 0.03
        # orders from order 77, on the 914 Hz bending mode at 3200 rpm; README Known limits).
        zd = z[den_bins]
        cden = float(zd.mean())
        stat, thr, num_bins = self._trimmed_comb(z, num_bins, cden, zd.size, pfa)
        br.evaluated = True
        br.statistic, br.threshold = stat, thr
        br.detected = bool(stat > thr)
        br.snr_db = 10 * math.log10(max(stat, 1e-12))
        excess = np.maximum(P[num_bins] - cden * floor[num_bins], 0.0)
        br.level = float(math.sqrt(2.0 * float(excess.sum())) / L)
        br.freq_hz = float(axle_hz * self.inputs.wheel_impacts_per_rev)
        if br.detected and polygon is not None:
            rest = ks[~self._polygon_family(ks, polygon)]
            stat2, thr2, _ = self._trimmed_comb(z, rest * n_rev, cden, zd.size, pfa) if rest.size >= 4 else (0, 1, 0)
            if stat2 <= thr2:
                br.detected, br.explained_by = False, 'wheel_polygon'

    @staticmethod
    def _trimmed_comb(z, num_bins, cden, n_den, pfa):
        """(statistic, threshold, bins used) of the comb test over ``num_bins`` without its strongest bin, against
        the mean ``cden`` of n_den non-synchronous bins (trimmed F law)."""
        kept = np.delete(num_bins, int(np.argmax(z[num_bins])))
        return float(z[kept].mean() / cden), detection.trimmed_f_threshold(num_bins.size, n_den, pfa), kept
