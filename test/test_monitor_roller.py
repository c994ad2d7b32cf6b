"""A roller spall told from an inner-race spall (loco_vib.monitor: WindowAnalyzer._roller_or_inner,
LongRecordEvidence.roller_explains_inner, PointMonitor._judge_roller). A roller spall strikes the two races in
turn, so its comb holds every BSF multiple, and 3×BSF lies 0.6 % from BPFI on the default bearing: the
inner race's comb fires on it. The roller's own envelope lines (2×BSF harmonics away from BPFI harmonics,
± FTF) decide. Tested: the lines kept against the kinematics, the record's decision on noise with either
bearing's lines, and bench_scores' roller and inner-race runs on the simulator (the roller one fails on
the code before: the inner race was detected there and the roller explained by it)."""
import numpy as np
import pytest

from loco_vib.monitor import MonitorSettings, PointMonitor
from loco_vib.monitor.long_record import LongRecordEvidence
from loco_vib.monitor.pipeline import WindowAnalyzer
from loco_vib.monitor.session import catalogue_for

N_SES = 10            # SES bins per axle order (10 axle revolutions in a 1 s window at 3200 rpm)
K_MAX = 506           # SES bins of the resonance band's envelope at 3200 rpm


def analyzer(settings=None):
    """The monitor's analyzer of bearing_left with the default machine config's bearing."""
    return WindowAnalyzer(catalogue_for(None, 'bearing_left'), settings)


def test_the_roller_s_own_lines_leave_out_the_bpfi_harmonics():
    an = analyzer()
    b = an.inputs.bearing
    bsf, bpfi, ftf = b.bsf_order, b.bpfi_order, b.ftf_order
    # the coincidences the rule rests on, from the kinematics: 3×BSF and 6×BSF within 0.6 % of BPFI and 2×BPFI
    assert abs(3 * bsf / bpfi - 1) < 0.007 and abs(6 * bsf / (2 * bpfi) - 1) < 0.007
    terms = an.roller_own_terms(40.0)
    carriers = sorted({t.h * 2 * bsf for t in terms})
    assert carriers == pytest.approx([2 * bsf, 4 * bsf, 8 * bsf, 10 * bsf])       # not 6, 12×BSF
    assert sorted({round(t.shift, 9) for t in terms}) == pytest.approx([-ftf, 0.0, ftf])


def _record(lines, power, n=4, seed=3):
    """A LongRecordEvidence holding n windows of normalised SES (Exp(1) noise) with ``lines`` (orders) of mean
    normalised power ``power``."""
    settings = MonitorSettings()
    ev = LongRecordEvidence(analyzer(settings), settings)
    rng = np.random.default_rng(seed)
    for i in range(n):
        z = rng.exponential(size=K_MAX + 1)
        for o in lines:
            z[int(round(o * N_SES))] = rng.exponential(power)
        z[0] = np.nan
        assert ev.add(float(i), i + 0.99, 11.85, z, N_SES)
    return ev


def test_the_record_gives_the_inner_race_s_comb_to_a_roller_only_on_the_roller_s_own_lines():
    b = analyzer().inputs.bearing
    bsf, bpfi, ftf = b.bsf_order, b.bpfi_order, b.ftf_order
    roller = [h * bsf + s for h in (2, 4, 8, 10) for s in (-ftf, 0.0, ftf)]
    # the inner race's own lines, and the BSF multiples it shares with a roller (3, 6, 9×BSF)
    inner = [h * bpfi + s for h in (1, 2, 3) for s in (-1.0, 0.0, 1.0)] + [1.0, 2.0] + [h * bsf for h in (3, 6, 9)]
    assert _record(roller, 6.0).roller_explains_inner()
    assert not _record(inner, 6.0).roller_explains_inner()
    assert not _record((), 1.0).roller_explains_inner()             # noise: no evidence
    # an envelope detection of the inner race in the record keeps it, whatever the roller's lines
    ev = _record(roller, 6.0)
    ev._envelope_t['bearing_inner_race'] = 3.99
    assert not ev.roller_explains_inner()


# -- bench_scores' runs on the simulator ---------------------------------------------------------

ONSET_S = 4.0


def _detections_after_onset(tmp_path, seed, fault, monkeypatch):
    """Simulate bench_scores' constant-speed run (12 s, 3200 rpm, ``fault`` on bearing_left from 4 s) and return,
    for bearing_left's windows ending 2 s or more after the onset, (inner race detected, roller detected) as the
    streaming monitor judged them (the reference monitor's settings, no baseline)."""
    from loco_vib.cli import main as cli_main
    from loco_vib.monitor import analyze_bag
    from loco_vib.score.reference import reference_settings
    argv = ['simulate', '--duration', '12', '--seed', str(seed), '--quiet', '--out', str(tmp_path / 'run'),
            '--start-time-ns', '1700000000000000000', '--fault', f'{fault}@bearing_left:0.1@{ONSET_S:g}']
    assert cli_main(argv) == 0
    seen, apply = [], PointMonitor._apply_states

    def spy(self, bands, rpm):
        if self._last_update_t >= ONSET_S + 2.0:
            seen.append((bands['bearing_inner_race'].detected, bands['bearing_roller'].detected))
        return apply(self, bands, rpm)
    monkeypatch.setattr(PointMonitor, '_apply_states', spy)
    analyze_bag(str(tmp_path / 'run'), points=['bearing_left'], settings=reference_settings())
    monkeypatch.undo()
    return np.array(seen, dtype=bool)


@pytest.mark.slow
def test_a_roller_spall_is_the_roller_and_an_inner_race_spall_the_inner_race(tmp_path, monkeypatch):
    """bench_scores' roller run (default seed 24) and inner-race run (seed 23). Before: on the roller run the
    inner race was detected in all 12 windows from 2 s after the onset (its comb on 3h×BSF) and the roller in
    none (explained by the inner race); now 0 and 12. The inner-race run: the inner race in 12 of 12, before
    and after (the roller's comb in 9 of them, cross-talk judged against the baseline, as before)."""
    roller = _detections_after_onset(tmp_path / 'roller', 24, 'roller', monkeypatch)
    inner = _detections_after_onset(tmp_path / 'inner', 23, 'inner_race', monkeypatch)
    assert roller.shape[0] >= 10 and inner.shape[0] >= 10
    assert roller[:, 1].mean() >= 0.8 and roller[:, 0].mean() <= 0.2, roller
    assert inner[:, 0].mean() >= 0.5, inner
