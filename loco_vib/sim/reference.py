"""Reference solution of the integrator's equations with scipy.integrate.solve_ivp (for tests and bench)."""
import time

import numpy as np
from scipy.integrate import solve_ivp


def reference_accelerations(sim, duration_s, method='LSODA', rtol=1e-9, atol_disp=1e-14, atol_vel=1e-11):
    """Accelerations (n_samples, n_outputs) at the output grid from solve_ivp, from the static state.

    ``sim`` must be freshly reset (time 0, static state) and is not advanced. Returns (acc, wall_s).
    """
    rhs = sim.reference_rhs()
    n = sim.model.ndof
    fs = sim.sample_rate_hz
    t_eval = np.arange(int(round(duration_s * fs))) / fs
    atol = np.concatenate([np.full(n, atol_disp), np.full(n, atol_vel)])
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), np.zeros(2 * n), method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                    jac=rhs.jac)
    wall = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f'reference solver failed: {sol.message}')
    acc = np.array([sim.output_from_state(sol.y[:, i], rhs, t) for i, t in enumerate(sol.t)])
    return acc, wall


def relative_rms_error(test, ref, skip=0):
    """Per-output relative RMS error ‖test − ref‖ / ‖ref‖ over samples [skip:]."""
    d = test[skip:] - ref[skip:]
    return np.sqrt((d ** 2).mean(axis=0)) / np.sqrt((ref[skip:] ** 2).mean(axis=0))
