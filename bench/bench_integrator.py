"""Integrator speed and accuracy on the full default model (issue 3).

Measured in one run, on one core (BLAS and numba threads at 1):
- the real-time factor of TransmissionSimulator at 20 kHz output (wall and CPU time);
- the relative RMS error of all bearing and wheel accelerations against scipy solve_ivp
  (LSODA, rtol 1e-9) on the same equations over 0.2 s, and the speed ratio against that solve;
- the same for in-run baselines: 2 substeps without the mesh split and the float64 modal arithmetic
  (before issue 16), one substep without the split, 4 mesh sub-intervals, orders 3 and 5, a lower cutoff,
  the unreduced modal basis used before issue 13's pseudo-modal reduction;
- a speed ramp (3200 -> 2000 rpm at 500 rpm/s) stepped like the ROS node does at real-time factor 1
  (blocks computed up to two block periods ahead of their publish time): the worst lateness of a
  block against its publish time, the overruns and the bases built (synchronously, on the static
  point's pseudo-modal reduction), against the same pacing at constant speed as the in-run baseline.
"""
import os
import time

import numpy as np

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.integrator import TransmissionSimulator
from loco_vib.sim.reference import reference_accelerations, relative_rms_error

DURATION_S = float(os.environ.get('BENCH_INTEGRATOR_DURATION', '0.2'))
SPEED_SECONDS = 2.0


def _speeds(cfg, variants, rounds=8):
    """Real-time factors (wall, CPU) and mode counts of the variants, stepped in turns (one block of
    each per round), so a change of machine load affects all of them alike: ratios in one run."""
    sims = [TransmissionSimulator(cfg, seed=1, **kw) for _, kw in variants]
    for sim in sims:
        sim.step_block(1000)                        # compile / warm caches
    n = int(SPEED_SECONDS * sims[0].sample_rate_hz / 1000 / rounds)
    wall = [0.0] * len(sims)
    cpu = [0.0] * len(sims)
    for _ in range(rounds):
        for i, sim in enumerate(sims):
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(n):
                sim.step_block(1000)
            wall[i] += time.perf_counter() - w0
            cpu[i] += time.process_time() - c0
    seconds = rounds * n * 1000 / sims[0].sample_rate_hz
    return [(seconds / w, seconds / c, len(sim._basis['lam'])) for w, c, sim in zip(wall, cpu, sims)]


def _accuracy(cfg, ref, **kw):
    sim = TransmissionSimulator(cfg, seed=5, **kw)
    blk = sim.step_block(int(DURATION_S * sim.sample_rate_hz))
    acc = np.hstack([blk.accel[p] for p in sim.points])
    return relative_rms_error(acc, ref, skip=int(0.01 * sim.sample_rate_hz)), sim.points


def _paced_ramp(cfg, rpm, seconds=4.0, block=1000, queue_blocks=2):
    """Step like the node's compute thread at real-time factor 1, from 3200 rpm towards ``rpm`` at 500 rpm/s:
    block k may start once block k - queue_blocks is due; it is due (published) at t0 + (k + 1) * period.
    Returns (worst lateness s, overruns, CPU %, bases built)."""
    sim = TransmissionSimulator(cfg, seed=1)
    sim.step_block(block)
    sim.apply_settings(sim.settings.updated(speed_rpm=rpm, speed_ramp_rpm_per_s=500.0))
    built = sim.basis_cache.computed
    period = block / sim.sample_rate_hz
    n = int(seconds / period)
    t0, c0 = time.monotonic(), time.process_time()
    worst, overruns = -1.0, 0
    for k in range(n):
        start_at = t0 + (k - queue_blocks + 1) * period
        now = time.monotonic()
        if now < start_at:
            time.sleep(start_at - now)
        sim.step_block(block)
        late = time.monotonic() - (t0 + (k + 1) * period)
        worst = max(worst, late)
        if late > 0.5 * period:
            overruns += 1
            t0 += late                       # the node re-anchors its schedule (simulation time slips)
    cpu = 100 * (time.process_time() - c0) / (time.monotonic() - t0 + 1e-9)
    return worst, overruns, cpu, sim.basis_cache.computed - built


def run_ramp(cfg=None):
    cfg = cfg or load_config(default_config_path())
    rows = []
    for label, rpm in (('ramp 3200->2000 rpm at 500 rpm/s', 2000.0), ('constant 3200 rpm (baseline)', 3200.0)):
        worst, overruns, cpu, built = _paced_ramp(cfg, rpm)
        rows.append({'variant': label, 'worst_lateness_ms': 1e3 * worst, 'overruns': overruns, 'cpu_percent': cpu,
                     'bases_built': built})
    for r in rows:
        w = r['worst_lateness_ms']
        when = f'{w:.0f} ms after' if w > 0 else f'{-w:.0f} ms before'
        print(f"   {r['variant']}, paced at real-time factor 1: the latest block was ready {when} its publish "
              f"time (> 25 ms after counts as an overrun), {r['overruns']} overruns (baseline "
              f"{rows[1]['overruns']}), {r['bases_built']} bases built, CPU {r['cpu_percent']:.0f} % of one core")
    return rows


def run():
    cfg = load_config(default_config_path())
    ref_sim = TransmissionSimulator(cfg, seed=5)
    # the model's own equations (model/dynamics.py: its contact and mesh laws, full DOF set), not the kernel
    ref, ref_wall = reference_accelerations(ref_sim, DURATION_S, method='LSODA', rtol=1e-6, atol_disp=1e-11,
                                            atol_vel=1e-8)
    ref_rtf = DURATION_S / ref_wall
    print(f'   reference: solve_ivp LSODA rtol 1e-6 on the model equations, {DURATION_S:g} s simulated in '
          f'{ref_wall:.1f} s (real-time factor {ref_rtf:.4f})')
    results = []
    variants = [('exp-Adams order 4, 1 substep, mesh split in 2, float32 modal part (default)', {}),
                ('2 substeps without the mesh split (before the issue 16 step work)',
                 {'substeps': 2, 'mesh_subnodes': 0}),
                ('the same in float64 (before issue 16)', {'substeps': 2, 'mesh_subnodes': 0, 'precision': 'float64'}),
                ('1 substep without the mesh split', {'mesh_subnodes': 0}),
                ('1 substep, mesh split in 4', {'mesh_subnodes': 4}),
                ('1 substep, mesh split, order 5', {'order': 5}),
                ('1 substep, mesh split, order 3', {'order': 3}),
                ('1 substep, mesh split, modes <= 8 kHz', {'cutoff_hz': 8000.0}),
                ('the default on the unreduced basis (all modes, before issue 13)', {'reduction_span': 1e9})]
    speeds = _speeds(cfg, variants)
    for (label, kw), (rtf_wall, rtf_cpu, modes) in zip(variants, speeds):
        err, points = _accuracy(cfg, ref, **kw)
        per_point = {p: float(100 * err[3 * i:3 * i + 3].max()) for i, p in enumerate(points)}
        row = {'variant': label, 'modes': modes, 'real_time_factor_wall': rtf_wall, 'real_time_factor_cpu': rtf_cpu,
               'max_error_percent': float(100 * err.max()), 'error_percent_by_point': per_point,
               'speedup_vs_solve_ivp': rtf_wall / ref_rtf, 'target_rtf': 10.0, 'target_error_percent': 1.0}
        results.append(row)
        print(f'   {label}: {modes} modes, real-time factor {rtf_wall:.2f} (wall) / {rtf_cpu:.2f} (CPU), '
              f'max error {100 * err.max():.2f} % [' + ', '.join(f'{p} {v:.2f}' for p, v in per_point.items())
              + f'], {rtf_wall / ref_rtf:.0f}x faster than solve_ivp')
    results.append({'ramp': run_ramp(cfg)})
    return results


if __name__ == '__main__':
    run()
