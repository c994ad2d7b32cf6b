"""Long-record evidence for a second bearing fault beside an outer-race spall.

Next to a strong outer-race spall the slip-free comb test raises the inner-race and roller bands
too: the spall's own cage harmonics k·FTF, spread by the cage-phase jitter over the rotor's bending
modes, fill their comb windows (README, Known limits, *Cross-talk between bearing bands*). In one
1 s window nothing tells that from a genuine second spall in the same box. Over several windows
the second spall's own envelope lines add up: averaged over non-overlapping windows, the
normalised squared-envelope powers at BPFI, 2×BPFI and their ±1-order sidebands stand well above
their null mean in an outer + inner compound and not beside the outer race alone.

``LongRecordEvidence`` keeps the normalised SES z (``WindowAnalyzer.analyze``'s ``ses_z``) of the
last N non-overlapping windows at a near-constant speed. A bearing's lines slip together: the
evidence for band B tries each common slip factor ρ on a grid over 1 ± the slip tolerance
(``WindowAnalyzer.common_slip_lines``: every line's h × fault order scaled by ρ, its sideband
shift exact), and for the inner race adds the lines at exactly k × the axle rate, k = 1..
``long_record.shaft_lines``: the spall turns with the axle through the load zone, which modulates
its impacts at the shaft rate, slip or no slip. The bins an outer-race line reaches are left out
(``WindowAnalyzer.free_of``; around the BPFO harmonics measured in the windows held, else their
slip windows). For each of the n = 1..N most recent windows and each ρ, S = Σ over that set's L
bins of z averaged over the n windows; under the null n·S is Gamma(n·L, 1), threshold
``detection.gamma_threshold(n·L, P_fa / (N·m)) / n`` for the m slip factors and the N values of n
(Bonferroni). The evidence stands when one S is above its threshold: a strong second spall is
confirmed within a window or two, a weak one after more.

Measured on bench_scores' runs (bearing_left, windows from 1 s after the onset, averaged): the
lines at exactly 1 and 2 axle orders carry 2.8 and 2.1 times the floor in the outer + inner
compound (tuning seeds; 2.4 and 1.7 on the default ones), 5.2 and 4.5 with the inner race alone,
and 0.5–1.1 beside the outer race alone and on the healthy run: the outer race's cross-talk, cage
harmonics k·FTF spread by the jitter, carries no shaft-rate modulation. Its envelope lines
near BPFI are not at one slip with ±1-order sidebands either. Searched at one common slip instead
of each line's own slip window, the compound's inner-race lines stand where the sum of
independent maxima did not (its best S/T on the default seeds 0.99 → 1.3), while the cross-talk
stays at 0.7 at most. The roller's lines at one slip leave the cross-talk as it was (0.6–0.7), but
beside the outer race they give the outer + roller compound no more evidence than the outer race
alone: its envelope shows none of the roller spall's lines (README, Known limits).

In a window in which the outer race is flagged (warn or alarm, or at warn or above in this
window), an inner-race or roller detection by the comb test alone stands only with its own
evidence over the record: the averaged-SES test above, or an envelope detection of the band that
stood (after ``_explain_away``) in a window of the record. Otherwise it is explained away by the
outer race (``BandResult.explained_by``). Beside a flagged wheel polygon the same holds, explained by
the polygon: a severe polygon's bouncing contact rings the bending modes as the spall's impacts do. The cross-talk is comb-only: beside the outer-race spall
alone every inner-race and roller detection on bearing_left was (bench_scores, tuning seeds), while
a roller spall's first detections were envelope detections; those are kept, and gating its comb
detections without them put the roller's warn at 5.0 s instead of 2.0 s. Elsewhere the bands are
judged as before.

The record also tells a roller spall from an inner race (``roller_explains_inner``): a roller spall's comb
holds every BSF multiple and 3×BSF lies 0.6 % from BPFI, so the inner race's comb test fires on it; a
comb-only inner-race detection on lines of the roller's family is the roller's when the roller's own
envelope lines (2×BSF harmonics away from every BPFI harmonic, ± FTF) stand over the record and no
inner-race envelope detection stood in it (bench_scores' roller runs: found after 2.0 s, missed before).
"""
from collections import deque
from dataclasses import dataclass

import numpy as np

from loco_vib.monitor import detection
from loco_vib.sim.settings import SettingSpec, SpecLimits

LONG_RECORD_PREFIX = 'long_record.'
EXPLAINING_BAND = 'bearing_outer_race'
GATED_BANDS = ('bearing_inner_race', 'bearing_roller')
# the load zone's modulation rate of a band's impacts in axle orders, where it does not slip: an inner-race
# spall turns with the axle through the load zone, so its envelope carries lines at exactly k × the axle
# rate (a roller's is the cage rate, which slips, and the outer race's own cage harmonics lie there)
LOAD_ZONE_ORDER = {'bearing_inner_race': 1.0}


def _limit(field_name, default, description, unit='', lo=None, hi=None):
    return SettingSpec(LONG_RECORD_PREFIX + field_name, default, description, unit, lo, hi)


# The long-record test's limits: the monitor node's ``long_record.<field>`` parameters (start-up
# only) and the validation of LongRecordSettings, one table.
LONG_RECORD_SPECS = (
    _limit('windows', 8, 'non-overlapping windows whose envelope spectra are averaged to confirm an inner-race or '
           'roller detection beside an outer-race one (0 = off: such detections stand as in a 1 s window)', '',
           0, 64),
    _limit('speed_tolerance', 0.02, 'windows enter one average only while the axle speed stays within this '
           'fraction of the first one\'s', '1', 0.001, 0.2),
    _limit('shaft_lines', 2, 'axle-rate lines k x f_axle (k = 1..this) of the inner race\'s load-zone modulation '
           'added to its long-record evidence (0: its catalogue lines alone)', '', 0, 8),
)

_DEFAULT = {s.name[len(LONG_RECORD_PREFIX):]: s.default for s in LONG_RECORD_SPECS}


@dataclass(frozen=True)
class LongRecordSettings(SpecLimits):
    """The long-record test's limits, checked against LONG_RECORD_SPECS (SettingError naming
    ``long_record.<field>`` and the limit); defaults from the specs."""
    PREFIX = LONG_RECORD_PREFIX
    SPECS = LONG_RECORD_SPECS

    windows: int = _DEFAULT['windows']
    speed_tolerance: float = _DEFAULT['speed_tolerance']
    shaft_lines: int = _DEFAULT['shaft_lines']


@dataclass(frozen=True)
class Evidence:
    """The long-record test of one band: the best n (windows averaged), its statistic and threshold,
    and whether the band's own envelope detection stood in a window of the record."""
    windows: int
    statistic: float
    threshold: float
    envelope_detected: bool = False

    @property
    def stands(self):
        return self.envelope_detected or self.statistic > self.threshold


class LongRecordEvidence:
    """The normalised SES of the last ``settings.long_record.windows`` non-overlapping windows of one
    point at a near-constant speed, and the gate on the inner-race and roller detections.

    analyzer: the point's ``WindowAnalyzer`` (catalogue, slip tolerance, line families)."""

    def __init__(self, analyzer, settings):
        self.analyzer = analyzer
        self.settings = settings.long_record
        self.pfa = settings.false_alarm_probability
        # the windows held: (start time s, normalised SES, measured BPFO in axle orders or None)
        self._held = deque(maxlen=max(self.settings.windows, 1))
        self._key = None            # (bins per order, SES length) of the windows held
        self._axle_hz = None        # speed of the first window held
        self._last_end = None       # end time (s) of the last window taken
        self._envelope_t = {}       # band -> end time (s) of its last envelope detection that stood

    @property
    def spectra(self):
        """[normalised SES (bins 0..k_max)] of the windows held, oldest first."""
        return [z for _, z, _ in self._held]

    def reset(self):
        self._held.clear()
        self._envelope_t = {}
        self._key = self._axle_hz = self._last_end = None

    def add(self, t_start_s, t_end_s, axle_hz, ses_z, bins_per_order, outer_order=None):
        """Take one analysed window's normalised SES (bins 0..k_max) if it does not overlap the last
        window taken; a change of speed beyond the tolerance, of resolution or of SES length starts a
        new record. outer_order: the outer race's measured fundamental in this window (axle orders;
        None when not detected). Returns True if the window was taken."""
        if self.settings.windows == 0 or ses_z is None or not np.isfinite(axle_hz) or axle_hz <= 0:
            return False           # off (long_record.windows 0): nothing is judged, so nothing is kept
        key = (int(bins_per_order), int(np.size(ses_z)))
        if (key != self._key or abs(axle_hz / self._axle_hz - 1.0) > self.settings.speed_tolerance):
            self.reset()
            self._key, self._axle_hz = key, float(axle_hz)
        elif self._last_end is not None and t_start_s <= self._last_end:
            return False
        self._held.append((float(t_start_s), np.asarray(ses_z, dtype=float), outer_order))
        self._last_end = float(t_end_s)
        return True

    def evidence(self, name, terms=None):
        """The long-record test of bearing band ``name`` on the windows held (None: none held or no line
        of its own in the SES): the n of the best margin, S_n and its threshold at P_fa / N. ``terms``: the
        band's lines to test (``common_slip_lines``; default its catalogue terms)."""
        if not self._held:
            return None
        n_ses, size = self._key
        seen = self._envelope_t.get(name)
        envelope = seen is not None and seen >= self._held[0][0]
        measured = [o for _, _, o in self._held if o]
        free = self.analyzer.free_of(EXPLAINING_BAND, n_ses, size - 1,
                                     float(np.median(measured)) if measured else None)
        sets = self.analyzer.common_slip_lines(name, n_ses, size - 1, free, self._locked_lines(name), terms)
        if not sets:
            return None
        pfa = self.pfa / (self.settings.windows * len(sets))
        best = None
        total = np.zeros(size)
        for n, (_, z, _) in enumerate(reversed(self._held), start=1):
            total += np.nan_to_num(z)
            for k in sets:
                ev = Evidence(n, float(total[k].sum()) / n, detection.gamma_threshold(n * k.size, pfa) / n, envelope)
                if best is None or ev.statistic / ev.threshold > best.statistic / best.threshold:
                    best = ev
        return best

    def _locked_lines(self, name):
        """The band's load-zone lines that do not slip (axle orders): k × the axle rate, k = 1..shaft_lines,
        for the inner race, which turns with the axle through the load zone."""
        rate = LOAD_ZONE_ORDER.get(name)
        return () if rate is None else tuple(k * rate for k in range(1, self.settings.shaft_lines + 1))

    def roller_explains_inner(self):
        """Whether the record holds a roller spall's own evidence and none of an inner race's: the roller band's
        long-record test stands (its envelope detection stood in a window of the record, or its averaged SES
        lines at one common slip, ``evidence``) and no envelope detection of the inner race stood in the
        record. The roller's lines tested are those an inner race does not make (``roller_own_terms``: the
        2×BSF harmonics away from every BPFI harmonic, with their ± FTF sidebands). Asked by the streaming
        monitor when a window's inner-race detection is by its comb alone on lines of the roller's family
        (``WindowAnalyzer._roller_or_inner``): the comb cannot tell the two apart, the envelope at low orders
        can. False with the long record off or empty."""
        if self.settings.windows == 0 or not self._held:
            return False
        seen = self._envelope_t.get('bearing_inner_race')
        if seen is not None and seen >= self._held[0][0]:
            return False
        n_ses, size = self._key
        ev = self.evidence('bearing_roller', self.analyzer.roller_own_terms((size - 1) / n_ses))
        return ev is not None and ev.stands

    def judge(self, t_end_s, bands, comb_only, outer_active, by=EXPLAINING_BAND):
        """Explain away the comb-only inner-race and roller detections of this window (``comb_only``: the
        bands their comb test alone detected) that lack their own evidence over the record, when the
        outer race is flagged (``outer_active``), or another flagged impact source ``by`` rings the
        bending modes the same way (a bouncing wheel polygon). An envelope detection that stands beside the outer
        race is kept: its significant lines are not all the outer race's (``WindowAnalyzer._explain_away``),
        and it counts as the band's own evidence for the record's span. Returns {band: Evidence or
        None} of the bands judged."""
        for name in GATED_BANDS:
            if bands[name].detected and name not in comb_only:
                self._envelope_t[name] = float(t_end_s)
        if self.settings.windows == 0 or not outer_active:
            return {}
        out = {}
        for name in GATED_BANDS:
            br = bands[name]
            if not (br.detected and name in comb_only):
                continue
            ev = self.evidence(name)
            out[name] = ev
            if ev is None or not ev.stands:
                br.detected = False
                br.explained_by = by
        return out
