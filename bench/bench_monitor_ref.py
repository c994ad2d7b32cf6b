"""The whole monitor's CPU on a drive cycle against another revision's code, in the same run, and proof
that the verdicts did not change (`python -m bench bench_monitor_ref`).

For a change that makes the monitor cheaper (issue: the monitor at its 10 % of one core on drive cycles
with the sensor check on) and must leave every decision as it was. The revision BENCH_MONITOR_REF (default:
where this branch left main, ``git merge-base HEAD main``) is exported with ``git archive`` (loco_vib and
config) into a temporary directory (and BENCH_MONITOR_THIS, when given, instead of the work tree, e.g. HEAD while
the work tree is being edited). Child processes of this tree and of that one then run ``analyze_bag``
(the path of ``loco-vib analyze`` and of the node's session: bag reading and CDR decoding included) over
the same bags, alternately, BENCH_MONITOR_ROUNDS rounds (default 2), with the drive-cycle settings
(``baseline_windows`` 4, the learning period of bench_sensors' drive-cycle rows) and the sensor check on and
off. Each child reports its CPU time (``time.process_time``) in % of one core per second of data, and writes
every report summary (band states, statistics, thresholds, levels, messages) and every sensor status on the
update grid (state, findings and their detail lines) to a JSON file. The two trees' verdict streams are
then compared: every string, state, flag and count equal, every number within a relative 1e-9 (absolute
1e-12 near 0), NaN where NaN.

Bags: BENCH_MONITOR_BAGS (a directory holding ``accel_run`` and ``accel_faults``; those missing are simulated
there) or simulated here into a temporary directory: ``acceleration_run`` (180 s, healthy) and the same drive
cycle with sensor faults as scenario events
(bearing_left gain 0.5 from 40 s, wheel_right sign_flip from 70 s, bearing_right extra_noise 1 m/s² from
100 s, wheel_left spikes 20/s from 150 s), so the cross-point gain, polarity and noise rules find something
and their findings are compared too. Only the healthy bag is timed. Needs a git checkout; not in the
default list.
"""
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.bench_kernel_ref import _export, _load, ref_revision

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = 'config/scenarios/acceleration_run.yaml'
FAULTS = ((40, {'sensor.bearing_left.gain': 0.5}), (70, {'sensor.wheel_right.sign_flip': True}),
          (100, {'sensor.bearing_right.extra_noise_m_s2': 1.0}), (150, {'sensor.wheel_left.spike_rate_hz': 20.0}))
REL_TOL = 1e-9
ABS_TOL = 1e-12

CHILD = r'''
import json, sys, time
from loco_vib.monitor import MonitorSettings, SensorCheckSettings
from loco_vib.monitor.bag_analysis import analyze_bag
bag, enabled, out = sys.argv[1], sys.argv[2] == 'on', sys.argv[3]
settings = MonitorSettings(baseline_windows=4, sensor=SensorCheckSettings(enabled=enabled))
c0 = time.process_time()
res = analyze_bag(bag, settings=settings)
cpu = time.process_time() - c0
data_s = max(max(s['t_s'] for s in e['summaries']) for e in res.values() if e['summaries'])
with open(out, 'w') as f:
    json.dump({p: {'summaries': e['summaries'], 'sensor': [(t, s.to_dict()) for t, s in e['sensor']]}
               for p, e in sorted(res.items())}, f)
print(json.dumps({'cpu_s': cpu, 'data_s': data_s}))
'''


def _bags(tmp):
    """{name: bag directory}: BENCH_MONITOR_BAGS' or simulated into ``tmp`` (this tree's simulator)."""
    given = os.environ.get('BENCH_MONITOR_BAGS')
    base = Path(given) if given else tmp
    bags = {'accel_run': base / 'accel_run', 'accel_faults': base / 'accel_faults'}
    for name, path in bags.items():
        if path.exists():
            continue
        scenario = _faulted_scenario(tmp / 'accel_faults.yaml') if name == 'accel_faults' else ROOT / SCENARIO
        subprocess.run([sys.executable, '-m', 'loco_vib.cli', 'simulate', '--scenario', str(scenario),
                        '--out', str(path), '--quiet'], check=True, cwd=str(ROOT), env=_env(ROOT))
    return bags


def _faulted_scenario(path):
    """acceleration_run with the sensor faults FAULTS added as events, written to ``path``."""
    import yaml
    with open(ROOT / SCENARIO) as f:
        scenario = yaml.safe_load(f)
    scenario['name'] = 'acceleration_run_sensor_faults'
    scenario['events'] = sorted(scenario['events'] + [{'at_s': t, 'set': s} for t, s in FAULTS],
                                key=lambda e: e['at_s'])
    with open(path, 'w') as f:
        yaml.safe_dump(scenario, f)
    return path


def _env(tree):
    env = dict(os.environ, PYTHONPATH=str(tree))
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS', 'NUMBA_NUM_THREADS'):
        env[var] = '1'
    return env


def _child(tree, bag, check, out):
    """One analyze_bag run of ``tree``'s code: {'cpu_s', 'data_s'}; its verdict stream written to ``out``."""
    res = subprocess.run([sys.executable, '-c', CHILD, str(bag), check, str(out)], capture_output=True, text=True,
                         env=_env(tree), cwd=str(tree))
    if res.returncode:
        raise RuntimeError(f'benchmark child in {tree} failed: {res.stderr.strip().splitlines()[-3:]}')
    return json.loads(res.stdout.strip().splitlines()[-1])


def differences(a, b, where=''):
    """The places (paths, with both values) where two JSON values differ: strings, bools, ints and None
    exactly, floats within REL_TOL (ABS_TOL near 0), NaN only against NaN."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [(where, sorted(a.keys() ^ b.keys()), 'keys')]
        return [d for k in a for d in differences(a[k], b[k], f'{where}/{k}')]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [(where, len(a), len(b))]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f'{where}[{i}]')]
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
            return [] if a == b else [(where, a, b)]
        if math.isnan(a) or math.isnan(b):
            return [] if math.isnan(a) and math.isnan(b) else [(where, a, b)]
        return [] if math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL) else [(where, a, b)]
    return [] if a == b else [(where, a, b)]


def _compare(tmp, ref, bags):
    """{bag/check: [differences]} between the two trees' verdict streams of the last round."""
    out = {}
    for name in bags:
        for check in ('on', 'off'):
            with open(tmp / f'this_{name}_{check}.json') as f:
                mine = json.load(f)
            with open(tmp / f'ref_{name}_{check}.json') as f:
                theirs = json.load(f)
            out[f'{name}/{check}'] = differences(mine, theirs)
    return out


def _findings(tmp, name):
    """{finding: windows} of this tree's sensor statuses over bag ``name`` with the check on."""
    with open(tmp / f'this_{name}_on.json') as f:
        streams = json.load(f)
    count = {}
    for entry in streams.values():
        for _t, status in entry['sensor']:
            for fault in status['faults']:
                count[fault] = count.get(fault, 0) + 1
    return count


def run():
    ref = ref_revision('BENCH_MONITOR_REF')
    rounds = int(os.environ.get('BENCH_MONITOR_ROUNDS', '2'))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        this = os.environ.get('BENCH_MONITOR_THIS')
        trees = {'this': _export(this, tmp / 'this') if this else ROOT, 'ref': _export(ref, tmp / 'ref')}
        bags = _bags(tmp)
        pct = {(t, c): [] for t in trees for c in ('on', 'off')}
        loads = []
        for name, bag in bags.items():                     # the verdict streams (the faulted bag untimed)
            for check in ('on', 'off'):
                for tree, path in trees.items():
                    r = _child(path, bag, check, tmp / f'{tree}_{name}_{check}.json')
                    if name == 'accel_run':
                        pct[(tree, check)].append(100.0 * r['cpu_s'] / r['data_s'])
        for _ in range(rounds - 1):                        # further timed rounds, alternating
            for check in ('on', 'off'):
                for tree, path in trees.items():
                    loads.append(_load())
                    r = _child(path, bags['accel_run'], check, tmp / 'scratch.json')
                    pct[(tree, check)].append(100.0 * r['cpu_s'] / r['data_s'])
        loads.append(_load())
        diffs = _compare(tmp, ref, bags)
        findings = _findings(tmp, 'accel_faults')
    mean = {k: sum(v) / len(v) for k, v in pct.items()}
    for check in ('on', 'off'):
        runs = ', '.join(f'{v:.2f}' for v in pct[('this', check)])
        runs_ref = ', '.join(f'{v:.2f}' for v in pct[('ref', check)])
        print(f'   acceleration_run, sensor check {check}: {mean[("this", check)]:.2f} % of one core against '
              f'{ref} {mean[("ref", check)]:.2f} % (ratio {mean[("this", check)] / mean[("ref", check)]:.3f}; '
              f'runs {runs} against {runs_ref})')
    for key, d in diffs.items():
        print(f'   verdicts {key}: ' + ('identical' if not d else f'{len(d)} differences, first {d[:3]}'))
    print(f'   sensor findings on the faulted drive cycle (windows, all points): {findings}')
    print(f'   {rounds} rounds, load {min(loads):.1f}-{max(loads):.1f} on {os.cpu_count()} cores')
    return {'ref': ref, 'pct': {f'{t}/{c}': v for (t, c), v in pct.items()}, 'mean': {f'{t}/{c}': v for (t, c), v
            in mean.items()}, 'differences': {k: len(v) for k, v in diffs.items()}, 'findings': findings,
            'load': [min(loads), max(loads)]}


if __name__ == '__main__':
    run()
