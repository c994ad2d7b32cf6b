"""Independent reference for the integrator: solve_ivp on the model's own equations (model/dynamics.py).

The reference does not call the kernel: it integrates the full (untruncated) physical equations with
the contact and mesh laws of loco_vib/model, from the simulator's static point, with the same inputs
(the random force from the same spline knots, the same faults: bearing defects and wheel treads, the same
roller offsets and cage slip). Its
agreement with the simulator therefore checks the whole chain (modal truncation, static correction,
exponential multistep stepping, the kernel's compiled laws and their parameter packing). On a speed ramp
it integrates the damping of the true speed of each moment (creep and gyroscopic terms), not of the
simulator's basis speed.
"""
import copy
import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from ..model.dynamics import Equations, Inputs


class FrozenSpline:
    """The values of a RandomWheelForce-like spline process at any time (s), as scipy's cubic Hermite spline.

    Catmull-Rom is the cubic Hermite spline through the knots with slopes (p_{k+1} − p_{k−1})/(2 dt); scipy
    evaluates it here from the same knots (drawn ahead from a copy of the generator), independently of the
    simulator's own evaluation."""

    def __init__(self, rf, horizon_s):
        rf = copy.deepcopy(rf)                       # same generator state → the same knots as the simulator
        need = int(math.floor(horizon_s / rf.dt)) + 3 - rf.last_knot
        knots = rf._knots
        if need > 0:
            knots = np.vstack([knots, rf.rng.random((need, rf.count))])
        k = rf._k0 - 1 + np.arange(len(knots))        # knot indices of the rows
        slope = (knots[2:] - knots[:-2]) / (2.0 * rf.dt)
        self.spline = CubicHermiteSpline(k[1:-1] * rf.dt, knots[1:-1], slope, axis=0)
        self.amplitude = rf.amplitude

    def __call__(self, t):
        return self.amplitude * self.spline(t)


def equations_of(sim, horizon_s, target_rpm=None, ramp_rpm_per_s=0.0):
    """The model's Equations with the inputs of a freshly reset simulator ``sim``: constant speed, or from its
    speed towards ``target_rpm`` at ``ramp_rpm_per_s`` (the settings the simulator is then given)."""
    st = sim.settings
    inputs = Inputs(
        speed=sim._speed_now, torque=sim._torque,
        target_speed=None if target_rpm is None else target_rpm * math.pi / 30,
        ramp_rate=ramp_rpm_per_s * math.pi / 30, theta0=tuple(sim._theta), axle_ratio=sim._axle[0].speed_ratio,
        random_force=FrozenSpline(sim._random, horizon_s) if sim._random.amplitude > 0 else None,
        cage_phase=sim.cage_slip_reference(horizon_s),
        defects={bc.name: sim.bearing_defects(bc, sim._op.bearing_loads[bc.name]) for bc in sim.model.bearings},
        treads={w.name: sim.wheel_tread(w) for w in sim.model.wheel_rail},
        crack_loss=st['fault.gear.tooth_crack_loss'], mesh_variation=st['excitation.mesh_stiffness_variation'])
    return Equations(sim.model, sim._basis['reduction'].fixed_damping, inputs, sim._op.q)


def reference_solution(sim, duration_s, method='LSODA', rtol=1e-9, atol_disp=1e-14, atol_vel=1e-11,
                       target_rpm=None, ramp_rpm_per_s=0.0):
    """solve_ivp from the static state at the output grid: (Equations, its OdeResult, wall s). The state
    sol.y[:, i] = (q − q_s, q̇) (m, m/s, rad, rad/s) at sample i's time sol.t[i] (s).

    ``sim`` must be freshly reset (time 0, static state) and is not advanced. target_rpm, ramp_rpm_per_s: a
    speed ramp from the simulator's speed (equations_of)."""
    eq = equations_of(sim, duration_s + 0.01, target_rpm, ramp_rpm_per_s)
    n = sim.model.ndof
    fs = sim.sample_rate_hz
    t_eval = np.arange(int(round(duration_s * fs))) / fs
    atol = np.concatenate([np.full(n, atol_disp), np.full(n, atol_vel)])
    t0 = time.perf_counter()
    sol = solve_ivp(eq.rhs, (0.0, t_eval[-1]), np.zeros(2 * n), method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                    jac=eq.jac)
    wall = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f'reference solver failed: {sol.message}')
    return eq, sol, wall


def reference_accelerations(sim, duration_s, **options):
    """Accelerations (n_samples, n_outputs) at the output grid from solve_ivp, from the static state
    (reference_solution, its options). Returns (acc, wall_s)."""
    eq, sol, wall = reference_solution(sim, duration_s, **options)
    n = sim.model.ndof
    out = sim._out_dofs
    acc = np.array([eq.rhs(t, sol.y[:, i])[n + out] for i, t in enumerate(sol.t)])
    return acc, wall


def reference_contact_forces(eq, sol):
    """The model's contact forces (N) on the reference_solution's states: name -> (n_samples,), named and
    signed as SampleBlock.contact_forces (Equations.contact_forces)."""
    rows = [eq.contact_forces(t, eq.q_ref + sol.y[:eq.n, i]) for i, t in enumerate(sol.t)]
    return {name: np.array([r[name] for r in rows]) for name in rows[0]}


def relative_rms_error(test, ref, skip=0):
    """Per-output relative RMS error ‖test − ref‖ / ‖ref‖ over samples [skip:]."""
    d = test[skip:] - ref[skip:]
    return np.sqrt((d ** 2).mean(axis=0)) / np.sqrt((ref[skip:] ** 2).mean(axis=0))
