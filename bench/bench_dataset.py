"""`loco-vib dataset` throughput: runs per hour with 1 and 2 Dask workers, against direct simulate calls.

The same N runs (seeds 0..N-1 of one short run) are made three ways in one process run:
  direct     simulate_bag() called N times in this process (what `loco-vib simulate` does per run)
  1 worker   run_sweep on a LocalCluster of 1 single-thread worker process
  2 workers  run_sweep on a LocalCluster of 2
Each sweep's wall time includes starting its cluster (reported separately). Per-run overhead of the
dataset machinery = (1-worker wall - cluster start - direct wall) / N; it is split into the time inside
the task (the run's own wall_s in the manifest: simulate, hashing, run.json; a fresh worker's first run
also loads numba's cache) and the rest (scheduling, result transfer, manifest writes). The machine has 2 cores shared
with other jobs, so the 2-worker ratio is bounded by 2 and lowered by whatever else runs; with
Linux's autogroup scheduling (kernel.sched_autogroup_enabled = 1) a session's processes share one
CPU weight, so a second worker gets no more CPU while other sessions keep the cores busy. The bench
prints the cores the runs obtained (their CPU time over the sweep's wall time) to show which case it
measured.
Run: python -m bench.bench_dataset   (BENCH_DATASET_RUNS, BENCH_DATASET_DURATION_S to change the load)
"""
import json
import os
import shutil
import tempfile
import time

RUNS = int(os.environ.get('BENCH_DATASET_RUNS', '8'))
DURATION_S = float(os.environ.get('BENCH_DATASET_DURATION_S', '2.0'))


def _direct(tmp):
    from loco_vib.sim.offline_bag import simulate_bag
    from loco_vib.config import default_config_path, load_config
    cfg = load_config(default_config_path())
    simulate_bag(cfg, os.path.join(tmp, 'warm'), 0.1)          # numba / import warm-up, not timed
    t0, cpu0 = time.perf_counter(), time.process_time()
    for seed in range(RUNS):
        simulate_bag(cfg, os.path.join(tmp, f'direct{seed}'), DURATION_S, seed=seed,
                     start_time_ns=1_700_000_000_000_000_000)
    return time.perf_counter() - t0, (time.process_time() - cpu0) / RUNS


def _cluster_start(workers):
    from dask.distributed import Client
    from loco_vib.dataset.sweep import _client
    t0 = time.perf_counter()
    client, cluster = _client(workers, None)
    client.wait_for_workers(workers)
    elapsed = time.perf_counter() - t0
    client.close()
    cluster.close()
    return elapsed


def _sweep(tmp, workers):
    from loco_vib.dataset.spec import parse_spec
    from loco_vib.dataset.sweep import run_sweep
    spec = parse_spec({'base': {'duration_s': DURATION_S}, 'seeds': RUNS}, os.path.join(tmp, 'spec.yaml'))
    from loco_vib.dataset.manifest import read_manifest
    out = os.path.join(tmp, f'sweep{workers}')
    t0 = time.perf_counter()
    result = run_sweep(spec, out, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    assert result['done'] == RUNS and result['failed'] == 0, result
    rows = read_manifest(out)
    in_task = sorted(float(r['wall_s']) for r in rows)
    cpu = []
    for r in rows:
        with open(os.path.join(out, r['bag'], 'run.json')) as f:
            cpu.append(json.load(f)['cpu_s'])
    return wall, sum(in_task) / len(in_task), sorted(cpu)[len(cpu) // 2], sum(cpu) / wall


def run():
    tmp = tempfile.mkdtemp(prefix='bench_dataset_')
    load0 = os.getloadavg()[0]
    try:
        direct, direct_cpu = _direct(tmp)
        start1, start2 = _cluster_start(1), _cluster_start(2)
        one, task_mean1, task_cpu1, cores1 = _sweep(tmp, 1)
        two, task_mean2, task_cpu2, cores2 = _sweep(tmp, 2)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    per_hour = lambda wall: RUNS / wall * 3600.0   # noqa: E731
    results = [{
        'name': 'dataset', 'runs': RUNS, 'run_duration_s': DURATION_S,
        'direct_wall_s': direct, 'direct_runs_per_hour': per_hour(direct),
        'one_worker_wall_s': one, 'one_worker_runs_per_hour': per_hour(one), 'one_worker_cluster_start_s': start1,
        'two_worker_wall_s': two, 'two_worker_runs_per_hour': per_hour(two), 'two_worker_cluster_start_s': start2,
        'two_over_one_worker': one / two,
        'overhead_per_run_s': (one - start1 - direct) / RUNS,
        'overhead_per_run_fraction': (one - start1 - direct) / direct,
        'in_task_mean_s_1_worker': task_mean1, 'in_task_mean_s_2_workers': task_mean2,
        'direct_cpu_s_per_run': direct_cpu, 'in_task_cpu_s_median_1_worker': task_cpu1,
        'in_task_cpu_s_median_2_workers': task_cpu2,
        'cpu_overhead_per_run_s': task_cpu1 - direct_cpu,
        'cores_obtained_1_worker': cores1, 'cores_obtained_2_workers': cores2,
        'scheduling_per_run_s': (one - start1) / RUNS - task_mean1,
        'load_average_start': load0, 'load_average_end': os.getloadavg()[0],
    }]
    r = results[0]
    print(f"{RUNS} runs of {DURATION_S:g} s: direct simulate_bag {r['direct_runs_per_hour']:.0f} runs/h "
          f"({direct / RUNS:.2f} s/run)")
    print(f"  1 worker  {r['one_worker_runs_per_hour']:.0f} runs/h (wall {one:.1f} s incl. {start1:.1f} s cluster start)")
    print(f"  2 workers {r['two_worker_runs_per_hour']:.0f} runs/h (wall {two:.1f} s incl. {start2:.1f} s cluster start)"
          f"  -> {r['two_over_one_worker']:.2f}x the 1-worker rate")
    print(f"  dataset overhead per run vs direct: {r['overhead_per_run_s'] * 1000:.0f} ms "
          f"({100 * r['overhead_per_run_fraction']:.0f}% of a direct run)")
    print(f"  inside the task (simulate + hashing + run.json): wall mean {task_mean1:.2f} s (1 worker), "
          f"{task_mean2:.2f} s (2 workers); scheduling and manifest {r['scheduling_per_run_s'] * 1000:.0f} ms/run")
    print(f"  CPU per run (load-independent): direct {direct_cpu:.2f} s, in a worker {task_cpu1:.2f} s (median, "
          f"1 worker), {task_cpu2:.2f} s (2 workers) -> {r['cpu_overhead_per_run_s'] * 1000:.0f} ms more")
    print(f"  cores the runs obtained (their CPU / sweep wall): {cores1:.2f} with 1 worker, {cores2:.2f} with 2")
    print(f"  load average {load0:.1f} -> {r['load_average_end']:.1f} on {os.cpu_count()} cores (shared machine)")
    return results


if __name__ == '__main__':
    run()
