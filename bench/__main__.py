"""Run every benchmark and print its results: `python -m bench [name ...]`."""
import importlib
import json
import os
import sys
import time

for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS', 'NUMBA_NUM_THREADS'):
    os.environ.setdefault(var, '1')

MODULES = ['bench_integrator', 'bench_simulator_node', 'bench_multi_axle', 'bench_memory', 'bench_monitor', 'bench_bag',
           'bench_record', 'bench_scores', 'bench_soak', 'bench_scenario', 'bench_dataset', 'bench_sensors',
           'bench_rebasing']


def main(names):
    names = names or MODULES
    all_results = {}
    for name in names:
        try:
            mod = importlib.import_module(f'bench.{name}')
        except ModuleNotFoundError as exc:
            print(f'== {name}: not available ({exc})')
            continue
        print(f'== {name}')
        t0 = time.perf_counter()
        results = mod.run()
        all_results[name] = results
        print(f'   ({time.perf_counter() - t0:.1f} s)')
    out = os.environ.get('BENCH_JSON')
    if out:
        with open(out, 'w') as f:
            json.dump(all_results, f, indent=2, default=str)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
