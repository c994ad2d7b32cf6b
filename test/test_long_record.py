"""The long-record evidence for a second bearing fault beside an outer-race one (loco_vib.monitor.long_record):
its false-alarm rate on noise against the set P_fa (binomial bound), a genuine second signature found
over several windows that no single window shows, cross-talk at the outer race's lines and at the
cage harmonics left out, the axle-rate lines of an amplitude-modulated envelope against the closed
form, the outer + inner compound of bench_scores recovered (fails on the code before it), the gate in
the streaming monitor (a test that fails on the code before it), and its settings as parameters
with ranges (one table)."""
import dataclasses

import numpy as np
import pytest

from loco_vib.monitor import MonitorSettings, PointMonitor
from loco_vib.monitor.long_record import (LONG_RECORD_SPECS, EXPLAINING_BAND, LongRecordEvidence,
                                          LongRecordSettings)
from loco_vib.monitor import detection, envelope
from loco_vib.monitor.pipeline import WindowAnalyzer
from loco_vib.sim.settings import SettingError

N_SES = 10            # SES bins per axle order (10 axle revolutions in a 1 s window at 3200 rpm)
K_MAX = 506           # SES bins of the resonance band's envelope at 3200 rpm
AXLE_HZ = 3200 / 60 * 14 / 63


def evidence_of(settings):
    return LongRecordEvidence(WindowAnalyzer(settings=settings), settings)


def bin_of(order):
    return int(round(order * N_SES))


def inner_race_bins(analyzer):
    """Bins of BPFI, 2×BPFI and their ±1-order sidebands: the inner race's own lines."""
    f = analyzer.inputs.bearing.bpfi_order
    return [bin_of(h * f + s) for h in (1, 2) for s in (-1, 0, 1)]


def outer_race_bins(analyzer, k_max=K_MAX):
    f = analyzer.inputs.bearing.bpfo_order
    return [bin_of(h * f) for h in range(1, int(k_max / N_SES / f) + 1)]


def noise_windows(rng, n, lines=(), power=1.0):
    """n windows of normalised SES z (Exp(1) noise) with ``lines`` (bins) of mean normalised power
    ``power`` (a line of random phase in noise: z exponential with that mean)."""
    zs = rng.exponential(size=(n, K_MAX + 1))
    for k in lines:
        zs[:, k] = rng.exponential(power, size=n)
    zs[:, 0] = np.nan
    return zs


def fill(ev, zs, first=0):
    """Add the windows zs as consecutive non-overlapping 1 s windows, the first starting at ``first`` s."""
    for i, z in enumerate(zs, start=first):
        assert ev.add(float(i), i + 1.0 - 1e-3, AXLE_HZ, z, N_SES)


@pytest.mark.parametrize('band', ['bearing_inner_race', 'bearing_roller'])
def test_false_alarm_rate_on_noise_is_within_the_set_probability(band):
    """Noise only: over the scan of n = 1..N windows and of the common slips (Bonferroni) the evidence
    stands at most at P_fa, and not far below it (the Gamma threshold of each set is exact)."""
    pfa = 0.05
    settings = MonitorSettings(false_alarm_probability=pfa, long_record=LongRecordSettings(windows=8))
    rng = np.random.default_rng(3)
    trials, hits = 600, 0
    for _ in range(trials):
        ev = evidence_of(settings)
        fill(ev, noise_windows(rng, 8))
        hits += ev.evidence(band).stands
    # binomial: the rate is at most pfa (4 σ above it would fail); Bonferroni makes it lower
    assert pfa / 10 < hits / trials < pfa + 4 * np.sqrt(pfa * (1 - pfa) / trials)


def test_one_set_of_averaged_bins_has_the_gamma_law():
    """The threshold of one set of L bins averaged over n windows: n × the sum is Gamma(n·L, 1), so the
    rate above it matches P_fa in Monte Carlo (the per-set law the Bonferroni split rests on)."""
    rng = np.random.default_rng(13)
    n, L, pfa, trials = 6, 8, 0.01, 200_000
    s = rng.exponential(size=(trials, n, L)).mean(axis=1).sum(axis=1)
    rate = float(np.mean(s > detection.gamma_threshold(n * L, pfa) / n))
    assert abs(rate - pfa) < 4 * np.sqrt(pfa * (1 - pfa) / trials)


def test_a_second_signature_too_weak_for_one_window_stands_over_the_record():
    """Inner-race lines at 2.5× the floor: no single window shows them; 8 windows averaged do."""
    settings = MonitorSettings(long_record=LongRecordSettings(windows=8))
    rng = np.random.default_rng(5)
    one, eight = 0, 0
    for _ in range(40):
        ev = evidence_of(settings)
        zs = noise_windows(rng, 8, inner_race_bins(ev.analyzer), power=2.5)
        fill(ev, zs[:1])
        one += ev.evidence('bearing_inner_race').stands
        fill(ev, zs[1:], first=1)
        got = ev.evidence('bearing_inner_race')
        eight += got.stands
    assert one <= 6 and eight >= 36            # 40 records: one window finds at most 15 %, eight 90 %
    assert got.windows >= 4                      # found by the average, not by one window


def test_lines_of_the_outer_race_are_not_evidence_for_the_inner_race():
    """Beside an outer-race spall its harmonics are strong; 4×BPFO lies 1.2 % below 3×BPFI, inside its slip
    window. Left out, strong BPFO harmonics give no inner-race evidence; counted, they would."""
    settings = MonitorSettings(long_record=LongRecordSettings(windows=8))
    rng = np.random.default_rng(9)
    ev = evidence_of(settings)
    outer = outer_race_bins(ev.analyzer)
    fill(ev, noise_windows(rng, 8, outer, power=40.0))
    got = ev.evidence('bearing_inner_race')
    assert not got.stands
    # the same record with no bin left out
    sets = ev.analyzer.common_slip_lines('bearing_inner_race', N_SES, K_MAX, np.ones(K_MAX + 1, bool))
    mean = np.nan_to_num(np.array(ev.spectra)).mean(axis=0)
    assert max(mean[k].sum() / (detection.gamma_threshold(8 * k.size, 1e-3 / (8 * len(sets))) / 8)
               for k in sets) > 2


def cage_harmonic_bins(analyzer, k_max=K_MAX):
    """Bins of every cage harmonic k·FTF: the outer-race spall's pocket-play and jitter cross-talk."""
    f = analyzer.inputs.bearing.ftf_order
    return [bin_of(h * f) for h in range(1, int(k_max / N_SES / f) + 1)]


def inner_race_signature_bins(analyzer, slip):
    """The inner race's lines at one common slip: h × BPFI × slip (h = 1, 2) and their sidebands at exactly
    ±1 axle order, and the axle-rate lines 1 and 2 (which do not slip)."""
    f = analyzer.inputs.bearing.bpfi_order * slip
    return [bin_of(h * f + s) for h in (1, 2) for s in (-1, 0, 1)] + [bin_of(1.0), bin_of(2.0)]


def test_a_signature_at_one_slip_outweighs_a_cage_comb_of_the_same_power():
    """The same mean power (2.5× the floor) on every cage harmonic k·FTF (the outer race's cross-talk; 23·FTF
    is 0.24 % from BPFI, and a quarter of all bins is a cage harmonic) and on an inner-race signature
    slipped by 1.5 %. The signature's lines lie at one slip with exact ±1-order sidebands and axle-rate
    lines, the comb's only by chance (BPFI ± 1 are 20.6 and 25.3·FTF): over 8 windows every signature
    stands, and the comb's evidence is well below the signature's (median S/T 1.0 against 1.4)."""
    settings = MonitorSettings(long_record=LongRecordSettings(windows=8))
    rng = np.random.default_rng(21)
    signature, comb = [], []
    for _ in range(30):
        ev = evidence_of(settings)
        fill(ev, noise_windows(rng, 8, inner_race_signature_bins(ev.analyzer, 1.015), power=2.5))
        signature.append(ev.evidence('bearing_inner_race'))
        ev = evidence_of(settings)
        fill(ev, noise_windows(rng, 8, cage_harmonic_bins(ev.analyzer), power=2.5))
        comb.append(ev.evidence('bearing_inner_race'))
    assert all(e.stands for e in signature)
    margin = [np.median([e.statistic / e.threshold for e in es]) for es in (signature, comb)]
    assert margin[1] < 0.8 * margin[0]


def _modulated_band_ses(rng, m, n_rev=N_SES, size=2 ** 14):
    """The SES (S, F) of white noise whose amplitude is modulated at the axle rate, a(θ) = 1 + m·cos θ over
    n_rev axle revolutions, in a demodulation band of 2·K_MAX bins."""
    theta = 2 * np.pi * n_rev * np.arange(size) / size
    x = (1 + m * np.cos(theta)) * rng.standard_normal(size)
    S, F, _ = envelope.ses(np.fft.rfft(x)[size // 8:size // 8 + 2 * K_MAX])
    return S, F


def test_axle_rate_lines_of_a_load_zone_modulation_match_the_closed_form():
    """The load zone modulating a band's amplitude at the axle rate, a(θ) = 1 + m·cos θ: its squared
    envelope a² = 1 + m²/2 + 2m·cos θ + (m²/2)·cos 2θ has lines at axle orders 1 and 2 only, with
    modulation indices 2m/(1 + m²/2) and (m²/2)/(1 + m²/2). Through the monitor's SES they sit on bins
    n_ses and 2·n_ses with those indices (2|SES(k)|/SES(0), the complex SES averaged over 32 windows of
    the same phase; m = 1: 4/3 and 1/3, within 10 %), and none at order 3. A weak one (m = 0.1) makes
    the inner race's evidence stand with the axle-rate lines counted (long_record.shaft_lines 2) and
    not without them (0)."""
    rng = np.random.default_rng(4)
    mean_ses = np.mean([_modulated_band_ses(rng, 1.0)[0] for _ in range(32)], axis=0)
    index = 2 * np.abs(mean_ses[[N_SES, 2 * N_SES, 3 * N_SES]]) / mean_ses[0].real
    np.testing.assert_allclose(index[:2], [4 / 3, 1 / 3], rtol=0.1)
    assert index[2] < 0.05
    ev = {k: evidence_of(MonitorSettings(long_record=LongRecordSettings(windows=8, shaft_lines=k))) for k in (0, 2)}
    for i in range(8):
        S, F = _modulated_band_ses(rng, 0.1)
        z, _c = envelope.normalized_ses(S, F, 1, K_MAX)
        for e in ev.values():
            assert e.add(float(i), i + 0.999, AXLE_HZ, z[:K_MAX + 1], N_SES)
    assert ev[2].evidence('bearing_inner_race').stands and not ev[0].evidence('bearing_inner_race').stands


def test_the_measured_bpfo_places_the_mask():
    """With the outer race's measured fundamental the bins next to its harmonics are left out (1.5 bins of
    leakage and half a bin per harmonic number), not its whole slip window."""
    wa = WindowAnalyzer()
    f = wa.inputs.bearing.bpfo_order
    free = wa.free_of(EXPLAINING_BAND, N_SES, K_MAX, f)
    k = np.arange(K_MAX + 1)
    assert not free[np.abs(k - f * N_SES) < 2.0].any()
    assert free[np.abs(k - f * N_SES) > 2.5 + 1e-9][:60].all()
    slip = wa.free_of(EXPLAINING_BAND, N_SES, K_MAX)
    assert set(np.flatnonzero(slip)) < set(np.flatnonzero(free))       # the slip window leaves out more


def test_speed_change_and_overlap_start_or_skip():
    settings = MonitorSettings(long_record=LongRecordSettings(windows=8, speed_tolerance=0.02))
    ev = evidence_of(settings)
    z = np.ones(K_MAX + 1)
    assert ev.add(0.0, 1.0, AXLE_HZ, z, N_SES)
    assert not ev.add(0.5, 1.5, AXLE_HZ, z, N_SES)           # overlaps the window taken
    assert ev.add(1.0 + 5e-5, 2.0, AXLE_HZ * 1.01, z, N_SES)
    assert len(ev.spectra) == 2
    assert ev.add(2.0 + 5e-5, 3.0, AXLE_HZ * 1.05, z, N_SES)  # 5 % faster: a new record
    assert len(ev.spectra) == 1
    assert ev.add(3.0 + 5e-5, 4.0, AXLE_HZ * 1.05, z[:400], N_SES)   # another SES length: a new record
    assert len(ev.spectra) == 1


# -- the bench's compound on the simulator ----------------------------------------------------

ONSET_S = 4.0


def _evidence_after_onset(tmp_path, seed, faults, monkeypatch):
    """Simulate bench_scores' constant-speed run (12 s, 3200 rpm, ``faults`` on bearing_left from 4 s) and
    return the inner race's long-record S/T on bearing_left at every window from 1 s after the onset."""
    from loco_vib.cli import main as cli_main
    from loco_vib.monitor import analyze_bag
    from loco_vib.monitor.long_record import LongRecordEvidence
    from loco_vib.score.reference import reference_settings
    argv = ['simulate', '--duration', '12', '--seed', str(seed), '--quiet', '--out', str(tmp_path / 'run'),
            '--start-time-ns', '1700000000000000000']
    for fault in faults:
        argv += ['--fault', f'{fault}@bearing_left:0.1@{ONSET_S:g}']
    assert cli_main(argv) == 0
    margins, add = [], LongRecordEvidence.add

    def spy(self, t_start_s, *args):
        took = add(self, t_start_s, *args)
        if took and t_start_s >= ONSET_S + 1.0:
            ev = self.evidence('bearing_inner_race')
            margins.append(ev.statistic / ev.threshold)
        return took
    monkeypatch.setattr(LongRecordEvidence, 'add', spy)
    analyze_bag(str(tmp_path / 'run'), points=['bearing_left'], settings=reference_settings())
    return np.array(margins)


@pytest.mark.slow
def test_the_compounds_inner_race_stands_and_the_outer_races_cross_talk_does_not(tmp_path, monkeypatch):
    """bench_scores' outer + inner compound at its default seed (27): before the common slip and the axle-rate
    lines its inner-race evidence peaked at 0.99 of the threshold and the inner race was missed; now it
    stands. Beside the outer-race spall alone (seed 22) the cross-talk stays well below (measured 0.70)."""
    compound = _evidence_after_onset(tmp_path / 'compound', 27, ('outer_race', 'inner_race'), monkeypatch)
    monkeypatch.undo()
    outer = _evidence_after_onset(tmp_path / 'outer', 22, ('outer_race',), monkeypatch)
    assert compound.size >= 5 and outer.size >= 5
    assert compound.max() > 1.1 and np.median(compound) > 1.0
    assert outer.max() < 0.85


# -- the gate in the streaming monitor ---------------------------------------------------------

def _monitor(windows):
    settings = MonitorSettings(window_s=1.0, update_period_s=0.5, long_record=LongRecordSettings(windows=windows),
                               thresholds={EXPLAINING_BAND: (1.0, 2.0), 'bearing_inner_race': (1.0, 2.0)})
    return PointMonitor(sample_rate_hz=2000.0, settings=settings, fixed_speed_rpm=3200.0)


def _run(mon, inner_lines_power, comb_only=True, outer_level=5.0, n_windows=12, seed=1):
    """Windows whose analysis says: outer race detected at ``outer_level`` (its warn 1, alarm 2 m/s²), inner
    race detected by its comb (level 5: alarm), and an envelope spectrum of noise with the inner race's own
    lines at ``inner_lines_power`` (0: none). Returns the inner race's states."""
    rng = np.random.default_rng(seed)
    real = mon.analyzer.analyze

    def analyze(x, fs, theta, want_spectra=True, sk_prior=None):
        res = real(x, fs, theta, want_spectra=False, sk_prior=sk_prior)
        bands = res['bands']
        for name, level in ((EXPLAINING_BAND, outer_level), ('bearing_inner_race', 5.0)):
            b = bands[name]
            b.evaluated, b.detected, b.level, b.explained_by = True, True, level, ''
        lines = inner_race_bins(mon.analyzer) if inner_lines_power else ()
        res.update(evaluated=True, axle_hz=AXLE_HZ, ses_bins_per_order=N_SES,
                   ses_z=noise_windows(rng, 1, lines, inner_lines_power or 1.0)[0],
                   comb_only={'bearing_inner_race'} if comb_only else set())
        return res
    mon.analyzer.analyze = analyze
    states = []
    noise = np.random.default_rng(seed)
    t = 0.0
    while len(states) < n_windows:
        mon.push(t, noise.standard_normal((100, 3)))
        t += 0.05
        while mon.ready:
            r = mon.update(want_spectra=False)
            states.append((r.bands['bearing_inner_race'].state, r.bands['bearing_inner_race'].explained_by))
    return states


def test_comb_only_cross_talk_beside_an_outer_race_alarm_is_explained_away():
    """Fails on the code before the long-record test: there the inner race alarmed beside the outer race on
    its comb alone, as in bench_scores' outer-race run."""
    states = _run(_monitor(8), inner_lines_power=0)
    assert [s for s, _ in states] == ['ok'] * len(states)
    assert all(by == EXPLAINING_BAND for _, by in states[1:])


def test_a_second_spall_with_its_own_envelope_lines_is_kept():
    states = _run(_monitor(8), inner_lines_power=6.0)
    assert states[-1] == ('alarm', '')


def test_off_and_without_a_flagged_outer_race_the_comb_stands_as_before():
    assert _run(_monitor(0), inner_lines_power=0)[-1] == ('alarm', '')
    # the outer race detected but at its healthy level (below warn): not flagged, nothing explained
    assert _run(_monitor(8), inner_lines_power=0, outer_level=0.5)[-1] == ('alarm', '')
    # an envelope detection (not comb-only) beside the flagged outer race stands
    assert _run(_monitor(8), inner_lines_power=0, comb_only=False)[-1] == ('alarm', '')


# -- settings: one table --------------------------------------------------------------------

def test_settings_come_from_the_specs_and_are_refused_outside_their_range():
    fields = {f.name: f.default for f in dataclasses.fields(LongRecordSettings)}
    for spec in LONG_RECORD_SPECS:
        name = spec.name[len('long_record.'):]
        assert fields[name] == spec.default and spec.min <= spec.default <= spec.max
        assert spec.description
    with pytest.raises(SettingError, match=r'^long_record.windows: 65 is above the maximum 64$'):
        LongRecordSettings(windows=65)
    with pytest.raises(SettingError, match=r'^long_record.speed_tolerance: 0.5 is above the maximum 0.2$'):
        LongRecordSettings(speed_tolerance=0.5)
    with pytest.raises(SettingError, match=r'^long_record.shaft_lines: 9 is above the maximum 8$'):
        LongRecordSettings(shaft_lines=9)
    with pytest.raises(SettingError, match=r'^long_record.shaft_lines: -1 is below the minimum 0$'):
        LongRecordSettings(shaft_lines=-1)
    with pytest.raises(SettingError, match=r'^long_record.windows: must be an integer, got 2.5$'):
        LongRecordSettings(windows=2.5)
    assert LongRecordSettings.from_parameters({'long_record.windows': 3, 'other': 1}).windows == 3


def test_the_monitor_node_declares_the_specs():
    from loco_vib.ros.monitor_node import MONITOR_SPECS
    declared = {s.name: s for s in MONITOR_SPECS}
    for spec in LONG_RECORD_SPECS:
        d = declared[spec.name]
        assert (d.default, d.min, d.max, d.unit, d.read_only) == (spec.default, spec.min, spec.max, spec.unit, True)


@pytest.mark.ros
def test_monitor_node_takes_and_refuses_long_record_parameters():
    from rcl_interfaces.msg import ParameterType
    from ros_harness import RosGraph
    with RosGraph(domain_id=71) as g:
        node = g.start(['monitor', '--ros-args', '-p', 'long_record.windows:=4'])
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=node)
        got = g.get_parameters('/loco_vib_monitor', ['long_record.windows', 'long_record.speed_tolerance',
                                                     'long_record.shaft_lines'])
        assert got == {'long_record.windows': 4, 'long_record.speed_tolerance': 0.02, 'long_record.shaft_lines': 2}
        (d,) = g.describe_parameters('/loco_vib_monitor', ['long_record.windows'])
        (r,) = d.integer_range
        assert (d.type, d.read_only, r.from_value, r.to_value) == (ParameterType.PARAMETER_INTEGER, True, 0, 64)
        assert node.stop() == 0, node.stderr
        r = g.run(['monitor', '--ros-args', '-p', 'long_record.windows:=100'], timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in r.stderr, r.stderr
    assert lines[0].startswith('monitor: refused parameter: ') and 'long_record.windows' in lines[0], lines[0]
