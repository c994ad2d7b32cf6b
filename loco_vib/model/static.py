"""Static equilibrium of the nonlinear contacts under gravity, axle load and torque (Newton)."""
from dataclasses import dataclass

import numpy as np


class StaticConvergenceError(RuntimeError):
    """Newton did not converge; the message says how far it got."""


@dataclass
class OperatingPoint:
    q: np.ndarray                     # static displacement (m, rad)
    K_tangent: np.ndarray             # K + mesh + linearised contacts at q (N/m)
    bearing_loads: dict               # bearing name -> per-contact roller loads Q (N)
    bearing_stiffness: dict           # bearing name -> 6×6 tangent stiffness block (inner − outer)
    wheel_loads: dict                 # wheel name -> normal force (N)
    wheel_stiffness: dict             # wheel name -> tangent stiffness (N/m)
    mesh_force: dict                  # mesh name -> static mesh force along the line of action (N)
    torque: float
    iterations: int


def contact_forces(model, q, stiffness_floor=0.0):
    """Nonlinear contact forces f_c(q) (N) and their tangent K_c = −∂f_c/∂q, at cage angle 0."""
    n = model.ndof
    f = np.zeros(n)
    Kc = np.zeros((n, n))
    info = {'bearing_loads': {}, 'bearing_stiffness': {}, 'wheel_loads': {}, 'wheel_stiffness': {}}
    for bc in model.bearings:
        fb, kt, Q, kb = bc.nodal_force_and_tangent(q, 0.0, stiffness_floor=stiffness_floor)
        f[bc.dofs] += fb
        Kc[np.ix_(bc.dofs, bc.dofs)] += kt
        info['bearing_loads'][bc.name] = Q
        info['bearing_stiffness'][bc.name] = kb
    for wr in model.wheel_rail:
        dz = wr.wheel_dofs[2]
        fw, kw = wr.force_and_tangent(q[dz], stiffness_floor=stiffness_floor)
        f[dz] += fw
        Kc[dz, dz] += kw
        info['wheel_loads'][wr.name] = fw
        info['wheel_stiffness'][wr.name] = kw
    return f, Kc, info


def solve_static(model, torque=None, tol=1e-9, max_iter=100):
    """Newton–Raphson for K q + K_mesh q − f_c(q) = f_ext, with backtracking line search.

    The torsional rigid-body motion of the drive line is free (torque balanced between motor and
    wheels), so a tiny grounded torsional spring at the wheels removes the null space; with balanced
    torques it carries no load. Raises StaticConvergenceError with the residual reached.
    """
    if torque is None:
        torque = model.config.operating.torque
    Kmesh, _ = model.mesh_matrices()
    K_lin = model.K + Kmesh
    f_ext = model.external_static_force(torque)
    K_lin_r = K_lin + _torsion_regularisation(model, K_lin)
    ref = max(np.linalg.norm(f_ext), 1.0)

    if not model.bearings and not model.wheel_rail:
        # no contacts: the problem is linear and the tangent does not depend on q. A body without
        # supports (the free-free shaft) has no equilibrium under gravity; take the minimum-norm
        # least-squares displacement so modal analysis still runs.
        q = np.linalg.lstsq(K_lin_r, f_ext, rcond=None)[0]
        return _operating_point(model, q, K_lin, torque, 0, contacts=False)

    q = np.zeros(model.ndof)   # every contact unloaded: the first step's tangent is floored (below)
    for it in range(max_iter):
        # the floor regularises only the first step (all rollers unloaded at q = 0); afterwards the
        # exact tangent keeps Newton quadratic (a floored δ^(1/9) tangent is far from exact)
        fc, Kc, _ = contact_forces(model, q, stiffness_floor=1e-6 if it == 0 else 0.0)
        r = K_lin_r @ q - fc - f_ext
        rn = np.linalg.norm(r)
        if rn < tol * ref and it > 0:
            break
        dq = _newton_direction(model, q, K_lin_r, Kc, r, it)
        q = _line_search(model, q, dq, K_lin_r, f_ext, rn, accept_any=it == 0)
    else:
        raise StaticConvergenceError(f'static equilibrium: no convergence in {max_iter} Newton iterations '
                                     f'(relative residual {rn / ref:.2e} > {tol:.0e}); check contact stiffness, '
                                     f'clearance and loads')
    return _operating_point(model, q, K_lin, torque, it)


def _torsion_regularisation(model, K_lin):
    """A grounded torsional spring of 1e-9 × the largest diagonal stiffness at each torque output (at
    every shaft's torsion when the model has no torque path, e.g. a lone shaft): removes the drive
    line's free rotation from the static problem. (ndof, ndof), N·m/rad on the torsion DOFs."""
    K_reg = np.zeros_like(K_lin)
    scale = max(np.abs(np.diag(K_lin)).max(), 1.0)
    dofs = model.torque_output_dofs or [sn.first_dof + 3 for sn in model.shafts.values()]
    for d in dofs:
        K_reg[d, d] = 1e-9 * scale
    return K_reg


def _newton_direction(model, q, K_lin_r, Kc, r, it):
    """The Newton step dq (m, rad) solving (K + K_c) dq = −r; on a singular tangent retried once with the
    contact stiffness floored, then StaticConvergenceError."""
    try:
        return np.linalg.solve(K_lin_r + Kc, -r)
    except np.linalg.LinAlgError:
        try:
            _, Kc, _ = contact_forces(model, q, stiffness_floor=1e-6)
            return np.linalg.solve(K_lin_r + Kc, -r)
        except np.linalg.LinAlgError:
            raise StaticConvergenceError(f'static equilibrium: singular tangent at iteration {it} '
                                         f'(a component without support?)') from None


def _line_search(model, q, dq, K_lin_r, f_ext, rn, accept_any):
    """q + s·dq with s halved (up to 30 times) until the residual norm falls below ``rn``; the full step
    when ``accept_any`` (the first iteration, from the unloaded state)."""
    step = 1.0
    for _ in range(30):
        qn = q + step * dq
        fcn, _, _ = contact_forces(model, qn)
        if accept_any or np.linalg.norm(K_lin_r @ qn - fcn - f_ext) < rn:
            break
        step *= 0.5
    return qn


def _operating_point(model, q, K_lin, torque, iterations, contacts=True):
    """The OperatingPoint at the equilibrium q: the tangent stiffness K + K_mesh + K_c and the contact
    loads and stiffnesses (none when ``contacts`` is False), the mean mesh forces (N)."""
    mesh_force = {m.name: m.stiffness.mean * float(m.A @ q) for m in model.meshes}
    if not contacts:
        return OperatingPoint(q=q, K_tangent=K_lin.copy(), bearing_loads={}, bearing_stiffness={}, wheel_loads={},
                              wheel_stiffness={}, mesh_force=mesh_force, torque=torque, iterations=iterations)
    _, Kc, info = contact_forces(model, q)
    return OperatingPoint(q=q, K_tangent=K_lin + Kc, bearing_loads=info['bearing_loads'],
                          bearing_stiffness=info['bearing_stiffness'], wheel_loads=info['wheel_loads'],
                          wheel_stiffness=info['wheel_stiffness'], mesh_force=mesh_force, torque=torque,
                          iterations=iterations)
