"""The model's nonlinear equations of motion in physical coordinates, from the model's own contact laws.

    M q̈ + (C + Ω G) q̇ + K q = f_ext + Σ f_bearing(q, t) + Σ f_wheel(q, t) + F_mesh(q, t)·A + f_ecc(t) + f_rand(t)

with K the shafts and suspension (no contacts, no mesh), C the linear damping, the bearing laws of
BearingContact (defects, roller offsets, cage angle incl. slip phase), the wheel-rail law of
WheelRailContact (flat, polygon, rail height, loss of contact) and the mesh law of gear_mesh.Mesh.force
(k_m(t), transmission error, backlash, cracked tooth). Nothing here calls the integrator's kernel,
so a solve_ivp run of these equations is an independent check of the whole simulation chain
(sim/reference.py). The motor speed Ω(t) is constant or ramps linearly to a set-point (``Inputs``); the
creep damping C_creep(Ω(t)) (Kalker coefficient over the rolling speed) and the gyroscopic term Ω(t)·G
follow it. State X = (q − q_s, q̇) about a reference point q_s.
"""
from dataclasses import dataclass, field

import math

import numpy as np



@dataclass
class Inputs:
    """Known inputs of a run starting at motor speed ``speed`` (rad/s): constant, or moving towards
    ``target_speed`` (rad/s) at ``ramp_rate`` (rad/s²) and held there (the simulator's speed set-point)."""
    speed: float
    torque: float                                     # N·m, motor
    theta0: tuple = (0.0, 0.0)                        # (motor, axle) angles at t = 0, rad
    axle_ratio: float = 0.0                           # axle speed / motor speed
    random_force: object = None                       # t -> (n_wheels,) upward wheel forces, N
    cage_phase: object = None                         # t -> (n_bearings,) cage slip phase, rad
    defects: dict = field(default_factory=dict)       # bearing name -> BearingDefects
    treads: dict = field(default_factory=dict)        # wheel name -> wheel_rail.TreadProfile (none: round)
    crack_loss: float = 0.0
    mesh_variation: bool = True                       # k_m(t) and transmission error on
    target_speed: float = None                        # rad/s (None: the speed stays constant)
    ramp_rate: float = 0.0                            # rad/s², > 0 with a target_speed

    def _ramp(self):
        """(signed rate rad/s², time s at which the target is reached)."""
        if self.target_speed is None or self.target_speed == self.speed or self.ramp_rate <= 0:
            return 0.0, 0.0
        gap = self.target_speed - self.speed
        return math.copysign(self.ramp_rate, gap), abs(gap) / self.ramp_rate

    def motor_speed(self, t):
        """Motor speed (rad/s) at time t (s)."""
        a, t1 = self._ramp()
        return self.speed + a * min(t, t1)

    def motor_turn(self, t):
        """Motor shaft angle turned since t = 0 (rad): the integral of motor_speed."""
        a, t1 = self._ramp()
        tr = min(t, t1)
        return self.speed * t + 0.5 * a * tr * tr + a * t1 * (t - tr)


class Equations:
    """rhs(t, X) and jac(t, X) for scipy.integrate.solve_ivp.

    C0: the damping that does not depend on speed (N·s/m, n × n); the creep damping is the model's at the
    speed of the moment (model.creep_damping), the gyroscopic term that speed times model.G."""

    def __init__(self, model, C0, inputs, q_ref):
        self.model, self.inp, self.q_ref = model, inputs, np.asarray(q_ref, float)
        self.n = model.ndof
        self.Minv = np.linalg.inv(model.M)
        self.K = model.K
        self.ramp = inputs._ramp()[0] != 0.0
        D = C0 + model.creep_damping(inputs.speed) + inputs.speed * model.G
        self.f_ext = model.external_static_force(inputs.torque)
        self.MinvK, self.MinvD = self.Minv @ self.K, self.Minv @ D
        if self.ramp:        # D(t) = C0 + C_creep_unit / V(Ω(t)) + Ω(t)·G
            self.MinvC0 = self.Minv @ C0
            self.MinvCu, self.MinvG = self.Minv @ model.C_creep_unit, self.Minv @ model.G
        self.a_ext = self.Minv @ self.f_ext
        nz = set()                                    # DOFs the nonlinear forces act on
        for bc in model.bearings:
            nz.update(bc.inner_dofs)
            nz.update(bc.outer_dofs if bc.outer_dofs is not None else ())
        nz.update(w.wheel_dofs[2] for w in model.wheel_rail)
        for mesh in model.meshes:
            nz.update(np.flatnonzero(mesh.A))
        self.nz = np.array(sorted(nz))
        self.mesh = model.meshes[0] if model.meshes else None
        self.shaft_index = {}
        for bc in model.bearings:
            shaft, _ = model.config.component(bc.name)
            self.shaft_index[bc.name] = 0 if shaft.speed_ratio > 0 else 1
        self.ecc = []
        for gear, dofs in ((self.mesh.pinion, self.mesh.pinion_dofs), (self.mesh.gear, self.mesh.gear_dofs)):
            shaft, _ = model.config.component(gear.name)
            if gear.eccentricity > 0:
                self.ecc.append((dofs, model.M[dofs[1], dofs[1]] * gear.eccentricity,
                                 0 if shaft.speed_ratio > 0 else 1))

    def angles(self, t):
        turn = self.inp.motor_turn(t)
        return np.array([self.inp.theta0[0] + turn, self.inp.theta0[1] + self.inp.axle_ratio * turn])

    def damping_over_mass(self, t):
        """M⁻¹(C0 + C_creep(Ω(t)) + Ω(t)·G) (n × n, 1/s)."""
        if not self.ramp:
            return self.MinvD
        w = self.inp.motor_speed(t)
        return self.MinvC0 + self.MinvCu / float(self.model.rolling_speed(w)) + w * self.MinvG

    def _bearing(self, b, bc, theta, slip, q):
        """Bearing b's law at q: (forces on its dofs N, N·m; their tangent) at shaft angles theta and cage slips."""
        sh = self.shaft_index[bc.name]
        cage = bc.cage_ratio() * theta[sh] + slip[b]
        dfx = self.inp.defects.get(bc.name)
        gap = bc.defect_clearance(dfx, cage, theta[sh]) if dfx is not None and dfx.any() else None
        fb, kt, _, _ = bc.nodal_force_and_tangent(q, cage, extra_clearance=gap)
        return fb, kt

    def _wheel(self, wr, theta, q):
        """The wheel-rail law at q: (upward force on the wheel N, tangent N/m) at shaft angles theta."""
        tread = self.inp.treads.get(wr.name)
        gap = wr.tread_gap(theta[1], tread) if tread is not None else 0.0
        return wr.force_and_tangent(q[wr.wheel_dofs[2]], tread_gap=gap)

    def _mesh_force(self, Aq, theta):
        """Mesh force (N, along A) at mesh deflection Aq (m) and shaft angles theta."""
        return self.mesh.force(Aq, theta[0], self.inp.crack_loss, variation=self.inp.mesh_variation)

    def _slip_and_random(self, t):
        m, inp = self.model, self.inp
        slip = inp.cage_phase(t) if inp.cage_phase is not None else np.zeros(len(m.bearings))
        rand = inp.random_force(t) if inp.random_force is not None else np.zeros(len(m.wheel_rail))
        return slip, rand

    def contact_forces(self, t, q):
        """The contact forces (N) at time t and displacement q, named as the simulator's
        SampleBlock.contact_forces: '<bearing>.vertical' the rollers' upward load on the housing (the
        negative of the law's vertical force on the inner ring), '<wheel>.normal' the rail's force on the
        wheel with the random force, 'mesh' the mesh force."""
        m = self.model
        theta = self.angles(t)
        slip, rand = self._slip_and_random(t)
        out = {f'{bc.name}.vertical': -self._bearing(b, bc, theta, slip, q)[0][2] for b, bc in enumerate(m.bearings)}
        out.update({f'{wr.name}.normal': self._wheel(wr, theta, q)[0] + rand[w] for w, wr in enumerate(m.wheel_rail)})
        if self.mesh is not None:
            out['mesh'] = self._mesh_force(float(self.mesh.A @ q), theta)
        return out

    def forces(self, t, q, tangent=False):
        """Nonlinear forces f_nl(q, t) (N) and, if asked, their tangent −∂f_nl/∂q."""
        m, inp = self.model, self.inp
        f = np.zeros(self.n)
        Kt = np.zeros((self.n, self.n)) if tangent else None
        theta = self.angles(t)
        slip, rand = self._slip_and_random(t)
        for b, bc in enumerate(m.bearings):
            fb, kt = self._bearing(b, bc, theta, slip, q)
            f[bc.dofs] += fb
            if tangent:
                Kt[np.ix_(bc.dofs, bc.dofs)] += kt
        for w, wr in enumerate(m.wheel_rail):
            dz = wr.wheel_dofs[2]
            fw, kw = self._wheel(wr, theta, q)
            f[dz] += fw + rand[w]
            if tangent:
                Kt[dz, dz] += kw
        if self.mesh is not None:
            mesh = self.mesh
            Aq = float(mesh.A @ q)
            F = self._mesh_force(Aq, theta)
            f += F * mesh.A
            if tangent:
                h = 1e-9 * max(abs(Aq), 1e-9)
                dF = (self._mesh_force(Aq + h, theta) - F) / h
                Kt -= dF * np.outer(mesh.A, mesh.A)
        for dofs, me, sh in self.ecc:
            w = inp.motor_speed(t) * (1.0 if sh == 0 else inp.axle_ratio)
            f[dofs[1]] += me * w * w * np.cos(theta[sh])
            f[dofs[2]] += me * w * w * np.sin(theta[sh])
        return f, Kt

    def rhs(self, t, X):
        n = self.n
        x, v = X[:n], X[n:]
        q = self.q_ref + x
        fnl, _ = self.forces(t, q)
        nz = self.nz
        a = self.a_ext + self.Minv[:, nz] @ fnl[nz] - self.MinvK @ q - self.damping_over_mass(t) @ v
        return np.concatenate([v, a])

    def jac(self, t, X):
        n = self.n
        _, Kt = self.forces(t, self.q_ref + X[:n], tangent=True)
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        nz = self.nz
        J[n:, :n] = -self.MinvK
        J[n:, nz] -= self.Minv[:, nz] @ Kt[np.ix_(nz, nz)]
        J[n:, n:] = -self.damping_over_mass(t)
        return J
