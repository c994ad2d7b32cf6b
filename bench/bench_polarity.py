"""The sensor check's ``polarity`` rule, before (the vertical correlations judged within ±0.5 % of a
reference speed, ``bench.polarity_correlation``, e2ad42c) and after (the cross-spectral phase at
coherent frequencies, ``loco_vib.monitor.polarity``), on the same FE records, chain seeds and bags.

``python -m bench.bench_polarity operating [SEED,SEED]``: per operating point of ``bench_sensors``
(constant speeds, the two ramps, the ramp from 30 rpm that starts acceleration_run) one 9 s FE record
through the chain and the monitor session (reference over the first 4 windows, as the bench's other
rows): healthy windows with a sensor finding (all points, the whole record), ``sign_flip`` on
bearing_left from 4 s (P_detect, median delay, the share of the windows wholly after the onset
with a ``polarity`` finding there, ``polarity`` on another point), and the windows wholly after
the onset of each mechanical fault with a ``polarity`` finding (4 points).

``python -m bench.bench_polarity cost``: CPU per judged window set of each rule, interleaved.

``python -m bench.bench_polarity drive BAG[@ONSET_S[@POINT]] …``: ``loco-vib simulate --scenario``
bags through ``analyze_bag`` with 4 baseline windows: per point the windows with a ``polarity``
finding before and after the onset and the first one after it.

Seeds: tune on other seeds than the reported ones (the README's numbers are seeds 100, 101 and the
scenario's seed 1; the limits were set on seeds 300, 301 and scenario seed 2).
"""
import contextlib
from unittest import mock

import numpy as np

from bench import bench_sensors as bs

OPS = bs.OPERATING_POINTS + [bs.CROSS_POINT_OPS[-1]]


def _before():
    """The former rule patched into the session (the "before")."""
    from bench.polarity_correlation import PolarityCheck
    from loco_vib.monitor import session
    return mock.patch.object(session, 'PolarityCheck', PolarityCheck)


RULES = {'before (e2ad42c)': _before, 'after': None}


@contextlib.contextmanager
def recording_agreements():
    """While active, every window set the session's (new) polarity rule judges is recorded: yields a
    list that fills with (grid time s, {(point, axis): the rule's decisive number, the largest
    agreement over the other points with ≥ POLARITY_MIN_BINS coherent bins, nan if fewer than 2})."""
    from loco_vib.monitor import session
    from loco_vib.monitor.polarity import POLARITY_MIN_BINS
    rec = []
    orig = session.MonitorSession._cross_point_checks

    def recording(self):
        before = getattr(self._polarity, 'last_agreement', None)
        orig(self)
        now = getattr(self._polarity, 'last_agreement', None)
        if now is not None and now is not before and now:
            dec = {}
            for key, per in now.items():
                judged = [a for a, n in per.values() if n >= POLARITY_MIN_BINS]
                dec[key] = max(judged) if len(judged) >= 2 else float('nan')
            rec.append((self._cross_point_k * self.settings.update_period_s, dec))
    with mock.patch.object(session.MonitorSession, '_cross_point_checks', recording):
        yield rec


def agreement_extremes(rec, onset_s=None, point=None, axes=(1, 2)):
    """From ``recording_agreements``: the smallest decisive number of every healthy (point, axis)
    (all of them without an onset; with one, all but ``point``'s ``axes`` after it) and the largest
    of ``point``'s ``axes`` in the sets wholly after the onset: (healthy min, flipped max, judged sets)."""
    healthy, flipped = [], []
    for t, dec in rec:
        for (p, a), v in dec.items():
            if not np.isfinite(v):
                continue
            if onset_s is not None and p == point and a in axes:
                if t - 1.0 >= onset_s:
                    flipped.append(v)
                elif t <= onset_s:
                    healthy.append(v)
            else:
                healthy.append(v)
    return (min(healthy) if healthy else None), (max(flipped) if flipped else None), len(rec)


def _count(rows, onset_s, point=None):
    """Windows lying wholly after onset_s (or all, onset None) and those with a polarity finding (on
    ``point``, or any point) / any sensor finding: (n, polarity, any)."""
    n = pol = anyf = 0
    for p, rs in rows.items():
        if point is not None and p != point:
            continue
        for t, st, bands in rs:
            if bands is None or (onset_s is not None and t - 1.0 < onset_s):
                continue
            n += 1
            pol += 'polarity' in st.faults
            anyf += bool(st.faults)
    return n, pol, anyf


def _flip_row(cfg, sim, blocks, seeds):
    """sign_flip on POINT from ONSET_S: P_detect, median delay, share of the windows wholly after the
    onset with polarity on POINT, windows with polarity elsewhere (of how many)."""
    faulty = bs._sensor_fault(sim.settings, 'sign_flip', True)
    delays, shares, wrong, wrong_n, ext = [], [], 0, 0, []
    for seed in seeds:
        with recording_agreements() as rec:
            rows = bs._trial(cfg, sim, blocks, sim.settings, faulty, seed, True, sim.points)
        ext.append(agreement_extremes(rec, bs.ONSET_S, bs.POINT))
        first = next((t for t, st, _ in rows[bs.POINT] if t >= bs.ONSET_S and 'polarity' in st.faults), None)
        if first is not None:
            delays.append(first - bs.ONSET_S)
        n, pol, _ = _count(rows, bs.ONSET_S, bs.POINT)
        shares.append(pol / max(n, 1))
        for p, rs in rows.items():
            if p != bs.POINT:
                m, q, _ = _count({p: rs}, None)
                wrong_n += m
                wrong += q
    return {'p_detect': len(delays) / len(seeds), 'delay_s_median': float(np.median(delays)) if delays else None,
            'share_after_onset': float(np.mean(shares)), 'wrong_point': wrong, 'wrong_point_windows': wrong_n,
            'agreement_healthy_min': _nanmin([e[0] for e in ext]), 'agreement_flipped_max': _nanmax([e[1] for e in ext])}


def _nanmin(v):
    v = [x for x in v if x is not None]
    return min(v) if v else None


def _nanmax(v):
    v = [x for x in v if x is not None]
    return max(v) if v else None


def _fmt(v):
    return 'n/a' if v is None else f'{v:+.2f}'


def run_operating(ops=None, seeds=(100, 101), rules=None, mech_seeds=None):
    """Per operating point and rule: healthy findings, the sign_flip row, mechanical polarity findings
    (chain seeds ``mech_seeds``, default ``seeds``; bench_sensors' mechanical rows use 200, 201, ...)."""
    rules = RULES if rules is None else rules
    out = {}
    for op in ops or OPS:
        cfg, sim, blocks, healthy = bs._record(op=op)
        mech = {m: bs._record(m, op) for m in bs.OP_MECHANICAL}
        rpm = bs._motor_rpm(blocks)
        out[op[0]] = {}
        for name, factory in rules.items():
            with factory() if factory else contextlib.nullcontext():
                hn = hp = ha = 0
                findings, agree = {}, []
                for seed in seeds:
                    with recording_agreements() as rec:
                        rows = bs._trial(cfg, sim, blocks, healthy, healthy, seed, True, sim.points)
                    agree.append(agreement_extremes(rec)[0])
                    n, pol, anyf = _count(rows, None)
                    hn, hp, ha = hn + n, hp + pol, ha + anyf
                    for rs in rows.values():
                        for _, st, bands in rs:
                            for f in st.faults if bands is not None else ():
                                findings[f] = findings.get(f, 0) + 1
                flip = _flip_row(cfg, sim, blocks, seeds)
                mrow = {}
                for (parameter, value), (mcfg, msim, mblocks, mhealthy) in mech.items():
                    mn = mp = 0
                    where = {}
                    for seed in mech_seeds or seeds:
                        with recording_agreements() as rec:
                            rows = bs._trial(mcfg, msim, mblocks, mhealthy, mhealthy, seed, True, msim.points)
                        agree.append(agreement_extremes(rec)[0])
                        n, pol, _ = _count(rows, bs.ONSET_S)
                        mn, mp = mn + n, mp + pol
                        for p, rs in rows.items():
                            k = _count({p: rs}, bs.ONSET_S)[1]
                            if k:
                                where[p] = where.get(p, 0) + k
                    mrow[parameter.split('.')[-1]] = (mp, mn, where)
            res = {'healthy': (ha, hp, hn, findings), 'sign_flip': flip, 'mechanical': mrow,
                   'agreement_healthy_min': _nanmin(agree)}
            out[op[0]][name] = res
            print(f'== {op[0]} ({rpm[0]:.0f} -> {rpm[-1]:.0f} rpm) [{name}], seeds {seeds}: healthy windows with a '
                  f'finding {ha}/{hn} (polarity {hp}) {findings}; sign_flip P_d {flip["p_detect"]:.2f}, delay '
                  f'{flip["delay_s_median"]}, windows after the onset with polarity on {bs.POINT} '
                  f'{flip["share_after_onset"]:.2f}, polarity elsewhere {flip["wrong_point"]}/'
                  f'{flip["wrong_point_windows"]}; mechanical polarity windows ' + '; '.join(
                      f'{k} {v[0]}/{v[1]} {v[2] or ""}' for k, v in mrow.items()) + f'; agreement (new rule\'s '
                  f'decisive number): healthy and mechanical min {_fmt(res["agreement_healthy_min"])}, in the sign_flip '
                  f'trials healthy axes min {_fmt(flip["agreement_healthy_min"])}, flipped axes max '
                  f'{_fmt(flip["agreement_flipped_max"])}', flush=True)
    return out


def run_drive(bags, rules=None, baseline_windows=bs.DRIVE_CYCLE_BASELINE_WINDOWS):
    """bags: [(path, onset s or None, faulty point or None)] through analyze_bag; per bag and rule, per
    point (windows, polarity before the onset, after it, first after it)."""
    from loco_vib.monitor import MonitorSettings
    from loco_vib.monitor.bag_analysis import analyze_bag
    rules = RULES if rules is None else rules
    out = {}
    for bag, onset, point in bags:
        out[bag] = {}
        for name, factory in rules.items():
            with factory() if factory else contextlib.nullcontext(), recording_agreements() as rec:
                res = analyze_bag(bag, settings=MonitorSettings(baseline_windows=baseline_windows))
            hmin, fmax, judged = agreement_extremes(rec, onset, point)
            rr = {}
            for p, entry in res.items():
                sens = entry['sensor']
                after = [t for t, st in sens if onset is not None and t - 1.0 >= onset]
                pol_after = [t for t, st in sens if 'polarity' in st.faults and onset is not None and t - 1.0 >= onset]
                pol_else = [t for t, st in sens if 'polarity' in st.faults and not (onset is not None and t - 1.0 >= onset)]
                other = {}
                for _, st in sens:
                    for f in st.faults:
                        other[f] = other.get(f, 0) + 1
                rr[p] = {'windows': len(sens), 'after_onset': len(after), 'polarity_after': len(pol_after),
                         'polarity_else': len(pol_else), 'first_after': pol_after[0] if pol_after else None,
                         'findings': other}
            rr['_agreement'] = (hmin, fmax, judged)
            out[bag][name] = rr
            print(f'== {bag} [{name}] (onset {onset} on {point}): new rule judged {judged} window sets, agreement '
                  f'healthy min {_fmt(hmin)}, flipped max {_fmt(fmax)}; ' + '; '.join(
                f'{p}: polarity {v["polarity_after"]}/{v["after_onset"]} after the onset (first {v["first_after"]}), '
                f'{v["polarity_else"]} before/elsewhere of {v["windows"]}, all findings {v["findings"]}'
                for p, v in rr.items() if not p.startswith('_')), flush=True)
    return out


def run_cost(repeats=40):
    """CPU per judged window set (4 points × 3 axes, 1 s at 20 kHz) of the two rules, interleaved in
    the same run: (before s, after s)."""
    import time

    from bench.polarity_correlation import PolarityCheck as Before
    from loco_vib.monitor.polarity import PolarityCheck as After
    from loco_vib.monitor.sensor_check import SensorCheckSettings
    rng = np.random.default_rng(1)
    st = SensorCheckSettings(reference_windows=1)
    common = rng.standard_normal(int(bs.FS))
    sets = [{p: rng.standard_normal((3, int(bs.FS))) * 0.2 + common for p in ('a', 'b', 'c', 'd')}
            for _ in range(4)]
    checks = {'before': Before(st, bs.FS), 'after': After(st, bs.FS)}
    for c in checks.values():
        c.check(sets[0], 3200.0)                  # learnt
    cpu = {k: 0.0 for k in checks}
    for i in range(repeats):
        for k, c in checks.items():
            t0 = time.process_time()
            c.check(sets[i % 4], 3200.0)
            cpu[k] += time.process_time() - t0
    print(f'polarity CPU per window set: before {cpu["before"] / repeats * 1e3:.1f} ms, after '
          f'{cpu["after"] / repeats * 1e3:.1f} ms (x{cpu["after"] / cpu["before"]:.2f})', flush=True)
    return cpu['before'] / repeats, cpu['after'] / repeats


def run():
    """``python -m bench bench_polarity``: the CPU of the two rules (the record and bag runs take an
    hour on the shared machine: run them by their own commands)."""
    before, after = run_cost()
    return {'cpu_s_per_window_set_before': before, 'cpu_s_per_window_set_after': after}


if __name__ == '__main__':
    import sys
    if sys.argv[1:2] == ['operating']:
        seeds = tuple(int(s) for s in sys.argv[2].split(',')) if len(sys.argv) > 2 else (100, 101)
        names = sys.argv[3].split(';') if len(sys.argv) > 3 else None
        run_operating([op for op in OPS if names is None or op[0] in names], seeds)
    elif sys.argv[1:2] == ['cost']:
        run_cost()
    elif sys.argv[1:2] == ['drive']:
        parts = [b.split('@') for b in sys.argv[2:]]
        run_drive([(x[0], float(x[1]) if len(x) > 1 else None, x[2] if len(x) > 2 else None) for x in parts])
