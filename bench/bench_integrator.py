"""Integrator speed and accuracy on the full default model (issue 3).

Measured in one run, on one core (BLAS and numba threads at 1):
- the real-time factor of TransmissionSimulator at 20 kHz output (wall and CPU time);
- the relative RMS error of all bearing and wheel accelerations against scipy solve_ivp
  (LSODA, rtol 1e-9) on the same equations over 0.2 s, and the speed ratio against that solve;
- the same for the second-order (first-order-hold) variant as an in-run baseline.
"""
import os
import time

import numpy as np

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.integrator import TransmissionSimulator
from loco_vib.sim.reference import reference_accelerations, relative_rms_error

DURATION_S = float(os.environ.get('BENCH_INTEGRATOR_DURATION', '0.2'))
SPEED_SECONDS = 2.0


def _speed(cfg, **kw):
    sim = TransmissionSimulator(cfg, seed=1, **kw)
    sim.step_block(1000)                            # compile / warm caches
    n = int(SPEED_SECONDS * sim.sample_rate_hz / 1000)
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        sim.step_block(1000)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return SPEED_SECONDS / wall, SPEED_SECONDS / cpu, len(sim._basis['lam'])


def _accuracy(cfg, ref, **kw):
    sim = TransmissionSimulator(cfg, seed=5, **kw)
    blk = sim.step_block(int(DURATION_S * sim.sample_rate_hz))
    acc = np.hstack([blk.accel[p] for p in sim.points])
    return relative_rms_error(acc, ref, skip=int(0.01 * sim.sample_rate_hz)), sim.points


def run():
    cfg = load_config(default_config_path())
    ref_sim = TransmissionSimulator(cfg, seed=5)
    ref, ref_wall = reference_accelerations(ref_sim, DURATION_S, method='LSODA', rtol=1e-9)
    ref_rtf = DURATION_S / ref_wall
    print(f'   reference: solve_ivp LSODA rtol 1e-9, {DURATION_S:g} s simulated in {ref_wall:.1f} s '
          f'(real-time factor {ref_rtf:.4f})')
    results = []
    variants = [('exp-Adams order 4, 2 substeps (default)', {}),
                ('exp-Adams order 2 (first-order hold), 2 substeps', {'order': 2}),
                ('exp-Adams order 4, 1 substep', {'substeps': 1}),
                ('exp-Adams order 4, 2 substeps, modes <= 8 kHz', {'cutoff_hz': 8000.0})]
    for label, kw in variants:
        err, points = _accuracy(cfg, ref, **kw)
        rtf_wall, rtf_cpu, modes = _speed(cfg, **kw)
        per_point = {p: float(100 * err[3 * i:3 * i + 3].max()) for i, p in enumerate(points)}
        row = {'variant': label, 'modes': modes, 'real_time_factor_wall': rtf_wall, 'real_time_factor_cpu': rtf_cpu,
               'max_error_percent': float(100 * err.max()), 'error_percent_by_point': per_point,
               'speedup_vs_solve_ivp': rtf_wall / ref_rtf, 'target_rtf': 4.0, 'target_error_percent': 1.0}
        results.append(row)
        print(f'   {label}: {modes} modes, real-time factor {rtf_wall:.2f} (wall) / {rtf_cpu:.2f} (CPU), '
              f'max error {100 * err.max():.2f} % [' + ', '.join(f'{p} {v:.2f}' for p, v in per_point.items())
              + f'], {rtf_wall / ref_rtf:.0f}x faster than solve_ivp')
    return results


if __name__ == '__main__':
    run()
