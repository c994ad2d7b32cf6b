"""The integrator's speed against another revision's code, in the same run (`python -m bench bench_kernel_ref`).

For a change to the kernel or the integrator (issue: the kernel split into named helpers, whose samples must
stay bit-identical and whose speed must not drop). The revision BENCH_KERNEL_REF (default: where this
branch left main, ``git merge-base HEAD main``, so main's later merges do not enter the ratio) is exported with ``git archive`` (loco_vib and config) into a temporary directory; child processes of this tree
and of that one then run alternately, BENCH_KERNEL_ROUNDS (default 4) rounds, each with its own numba cache
(compiled once before the rounds), so a change of machine load affects both alike. Each child measures CPU
real-time factors: the best 1000-sample block at 3200 rpm (float32 and float64 modal arithmetic) and of a
1500 rpm run with an outer-race spall and a wheel flat (fine steps), the best over blocks being robust to
load on a shared machine; and the whole of 1 s of a 300 -> 900 rpm ramp under 4500 N·m (re-basings
included). Needs a git checkout; not in the default list (on main itself the ratio is 1 by construction).
"""
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r'''
import json, time
from loco_vib.config import default_config_path, load_config
from loco_vib.sim.integrator import TransmissionSimulator
cfg = load_config(default_config_path())
res = {}
def best(name, blocks, s0, **kw):
    sim = TransmissionSimulator(cfg, seed=1, **kw)
    sim.apply_settings(sim.settings.updated(**s0)); sim.reset(); sim.step_block(1000)
    b = 1e9
    for _ in range(blocks):
        c0 = time.process_time(); sim.step_block(1000); b = min(b, time.process_time() - c0)
    res[name] = 0.05 / b
best('const3200_f32', 25, {'speed_rpm': 3200.0})
best('const3200_f64', 15, {'speed_rpm': 3200.0}, precision='float64')
best('faults1500', 20, {'speed_rpm': 1500.0, 'fault.bearing_left.outer_race_depth_mm': 0.1,
                        'fault.wheel_left.flat_length_mm': 40.0})
sim = TransmissionSimulator(cfg, seed=1)
sim.apply_settings(sim.settings.updated(speed_rpm=300.0, torque_nm=4500.0)); sim.reset(); sim.step_block(1000)
sim.apply_settings(sim.settings.updated(speed_rpm=900.0, speed_ramp_rpm_per_s=600.0))
c0 = time.process_time()
for _ in range(20):
    sim.step_block(1000)
res['ramp300_900'] = 1.0 / (time.process_time() - c0)
print(json.dumps(res))
'''


def _export(ref, into):
    """loco_vib and config of git revision ``ref`` into the directory ``into`` (created); returns it."""
    into.mkdir()
    archive = subprocess.run(['git', '-C', str(ROOT), 'archive', ref, 'loco_vib', 'config'], capture_output=True,
                             check=True).stdout
    subprocess.run(['tar', '-x', '-C', str(into)], input=archive, check=True)
    return into


def _child(tree, cache):
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache))
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS', 'NUMBA_NUM_THREADS'):
        env[var] = '1'
    out = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True, env=env, cwd=str(tree))
    if out.returncode:
        raise RuntimeError(f'benchmark child in {tree} failed: {out.stderr.strip().splitlines()[-1:]}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def _load():
    with open('/proc/loadavg') as f:
        return float(f.read().split()[0])


def ref_revision(variable):
    """The revision to compare with: the environment variable ``variable``, else where this branch left
    main (``git merge-base HEAD main``, so main's later merges do not enter the ratio)."""
    return os.environ.get(variable) or subprocess.run(
        ['git', '-C', str(ROOT), 'merge-base', 'HEAD', 'main'], capture_output=True, text=True,
        check=True).stdout.strip()[:12]


def run():
    ref = ref_revision('BENCH_KERNEL_REF')
    rounds = int(os.environ.get('BENCH_KERNEL_ROUNDS', '4'))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _export(ref, tmp / 'ref')
        trees = {'this tree': (ROOT, tmp / 'cache_this'), ref: (tmp / 'ref', tmp / 'cache_ref')}
        for tree, cache in trees.values():
            _child(tree, cache)                        # compile into the cache
        runs = {name: [] for name in trees}
        loads = []
        for _ in range(rounds):
            for name, (tree, cache) in trees.items():
                loads.append(_load())
                runs[name].append(_child(tree, cache))
    keys = list(runs['this tree'][0])
    mean = {name: {k: sum(r[k] for r in rs) / len(rs) for k in keys} for name, rs in runs.items()}
    ratio = {k: mean['this tree'][k] / mean[ref][k] for k in keys}
    for k in keys:
        mine = [r[k] for r in runs['this tree']]
        theirs = [r[k] for r in runs[ref]]
        print(f'   {k}: CPU real-time factor {mean["this tree"][k]:.3f} against {ref} {mean[ref][k]:.3f} '
              f'(ratio {ratio[k]:.3f}; runs {min(mine):.2f}-{max(mine):.2f} against {min(theirs):.2f}-{max(theirs):.2f})')
    print(f'   {rounds} alternating rounds, load {min(loads):.1f}-{max(loads):.1f} on {os.cpu_count()} cores')
    return {'ref': ref, 'mean': mean, 'ratio': ratio, 'runs': runs, 'load': [min(loads), max(loads)]}


if __name__ == '__main__':
    run()
