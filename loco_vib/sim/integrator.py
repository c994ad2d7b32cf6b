"""Block-stepping nonlinear time integration of the transmission model (issue 3).

Method (see kernel.py): the model is linearised at its static equilibrium (contacts' tangent
stiffness, mean mesh stiffness, all damping, gyroscopic terms at the basis speed), reduced onto a
real pseudo-modal basis (undamped modes up to 1.2 × ``cutoff_hz`` plus the static shapes of the
residual channels and creep dampers, sim/modal_basis.py) and diagonalised there in complex modal
coordinates; modes above ``cutoff_hz`` are dropped with a static (residual-flexibility) correction of
the contact channels. The exact exponential step carries the linear part; everything else enters as
residual forces on a few contact channels, represented across each internal step by the polynomial
through the last ``order`` (default 4) values, with one predictor-corrector pass (exponential Adams;
order 2 while a contact is far from its linearisation). Roller slip (sim/slip.py) enters as
per-roller pitch offsets and a cage-phase input.
The mesh channel, whose stiffness variation k_m(t) is much faster than the other inputs, is instead
represented by its values at ``mesh_subnodes`` sub-intervals of each step (the known k_m(t) times the
interpolated mesh deflection), so one internal step per output sample suffices.

Speed changes: the basis speed sets the gyroscopic and creep-damping terms of the linear part only (shaft
angles, mesh phase and cage follow the true speed). The creep damping itself follows the true speed:
its difference from the basis's, C_creep_unit·(1/V(t) − 1/V_basis), acts as a residual force −ΔC·v on the
creep channels (the wheels' slip directions, _creep_channels), v their velocity projected from the modal
state; at a re-basing their input history is re-expressed in the new basis (_rebase_creep_history), so
the effective creep damping does not jump. Below ~500 rpm the creep motion settles within one sample,
and the jump of the basis's creep damping (the re-basing step, ~5 %) used to displace the sample after
each re-basing on the wheels (README, Known limits); a mode that enters the kept set at a re-basing takes
over its quasi-static share from the static correction (_static_handover). At a steady speed with the basis at it the creep
channels are idle (exactly 0). The gyroscopic term stays at the basis speed. The reduction belongs to the static point and does not depend
on speed, so a basis at a new speed is the eigen-decomposition of the small reduced system (about
40 ms of CPU for the default model, against 0.2 s for the full one). It is rebuilt synchronously at a
block start when the true speed is more than half a re-basing step (``rebasis_fraction`` of the speed,
of at least 20 rad/s) off, for the speed half a step further on towards the set-point: the basis
speed is then within half a step of the true speed along a ramp (plus one block of ramp), and at the
set-point once it is reached. When a basis is installed depends only on the settings and the block
partition, so runs stay bit-reproducible. Along a ramp the next basis is predicted and computed ahead on
the basis cache's worker thread (_prefetch_basis), so the block that installs it rarely waits; the
basis is the same either way. Torque changes act at once on the input channel; the
new static point (Newton, its reduction and basis) follows at once for a change of more than 10 %,
else at the first block at which the torque did not move.
"""
import math

import numpy as np

from ..config import load_config
from ..model.assembly import build_model
from ..model.static import solve_static
from ..model.wheel_rail import TreadProfile
from .bases import BasisCache
from .modal_basis import REDUCTION_SPAN, PseudoModalReduction, complex_modal_basis
from .block import IntegratorDiverged, SampleBlock
from .excitation import RandomWheelForce, TrackIrregularity, TrackTransition
from .kernel import advance_block, residual
from .settings import SimulationSettings
from .slip import CagePhase, roller_offsets

BEARING_CHANNEL_DOFS = (0, 1, 2, 4, 5)          # u_x, u_y, u_z, θ_y, θ_z of the relative ring motion
ROLLER_PITCH_SEED = 0x5EED_B0C5                 # fixed: roller pitch offsets are the bearing's, not the run's
GOVERNOR_DAMPING = 200.0                         # N·m·s/rad: traction-motor speed control seen as a torsional damper (assumed)
REBASIS_FLOOR_RAD_S = 20.0                       # below this motor speed the re-basing step is rebasis_fraction · 20 rad/s
TORQUE_REBASIS_FRACTION = 0.1                    # a torque this far from the static point's gets a new one at once
TORQUE_FLOOR_NM = 500.0                          # ... relative to at least this torque
PREFETCH_BLOCKS = 2000                           # how many blocks ahead a ramp's next basis is looked for
MAX_INTERNAL_STEP_S = 5.0e-5                     # default substeps: internal steps of at most 50 µs (1 at 20 kHz)
FINE_STEP_DIVISOR = 2                            # the step of a block with a contact far from its linearisation
MAX_ACCELERATION = 1.0e6                         # m/s²: beyond this a block counts as diverged
MAX_CREEP_OFFSET = 0.1                           # the creep channels carry at most ±this fraction of the basis's creep damping
TRACK_TRANSITION_M = 20.0                        # a new track irregularity level blends in over this length


def config_settings(config):
    """The SimulationSettings a run of ``config`` starts from: its operating point and excitation."""
    ex, op = config.excitation, config.operating
    return SimulationSettings().updated(**{
        'speed_rpm': op.motor_speed_rpm, 'torque_nm': op.torque,
        'excitation.random_force_n': ex.random_force,
        'excitation.track_irregularity': ex.track_irregularity,
        'excitation.mesh_stiffness_variation': ex.mesh_stiffness_variation})


class TransmissionSimulator:
    """Time signals of the nonlinear transmission model, in blocks of output samples.

    sample_rate_hz: output rate (Hz); substeps: internal steps per output sample (default: steps of at most
    MAX_INTERNAL_STEP_S, so 1 at 20 kHz and 2 at 10 kHz); cutoff_hz: modes kept in the modal basis;
    reduction_span: undamped modes up to this multiple of cutoff_hz span the pseudo-modal reduction
    (sim/modal_basis.py; a huge value spans all, i.e. no reduction); rebasis_fraction: re-basing step, as a
    fraction of the speed (of at least 20 rad/s). mesh_subnodes: sub-intervals of a step over which the mesh
    channel's residual is represented (0: the mesh channel is an ordinary channel; see kernel.advance_block's
    mesh split). adaptive_step: redo a block with a contact far from its linearisation at half the step
    (step_block). prefetch_bases: compute the basis a speed ramp needs next on the basis cache's worker
    thread while this one integrates (_prefetch_basis; the samples are the same either way). creep_follows_speed:
    the creep damping follows the true speed between re-basings (_creep_offsets; False: it is the basis
    speed's, the method before, which leaves one displaced sample at each re-basing at low speed). The defaults (1 substep at 20 kHz, 2 mesh sub-intervals, order 4) keep the error against
    the reference within 1 % at 1.6× the speed of 2 substeps without the split (README, Measured performance).
    precision: arithmetic of the modal (linear) part, 'float32' or 'float64'
    (the contact laws and outputs are always float64). bases: a loco_vib.sim.bases.BasisCache shared with other simulators of the
    same config and step settings (the axles of one locomotive), or None for a private one. Public API (used by the ROS node and `loco-vib simulate`):
    ``points``, ``shaft_names``, ``settings``, ``apply_settings``, ``step_block``, ``reset``, ``time_s``.
    """

    shaft_names = ['motor_shaft', 'axle']

    def __init__(self, config, sample_rate_hz=20000.0, seed=0, substeps=None, cutoff_hz=None, order=4,
                 static_correction=True, rebasis_fraction=0.05, settings=None, bases=None, precision='float32',
                 reduction_span=REDUCTION_SPAN, mesh_subnodes=2, adaptive_step=True, prefetch_bases=True,
                 creep_follows_speed=True):
        self.config = config
        self.model = build_model(config)
        self.sample_rate_hz = float(sample_rate_hz)
        self.substeps = int(substeps) if substeps is not None else \
            max(1, math.ceil(1.0 / (self.sample_rate_hz * MAX_INTERNAL_STEP_S) - 1e-9))
        self.order = int(order)
        self.cutoff_hz = cutoff_hz if cutoff_hz is not None else 0.5 * self.sample_rate_hz
        self.static_correction = static_correction
        self.rebasis_fraction = rebasis_fraction
        self.reduction_span = float(reduction_span)
        if precision not in ('float32', 'float64'):
            raise ValueError(f'precision: {precision!r}, must be float32 or float64')
        self.precision = precision
        self.mesh_subnodes = int(mesh_subnodes)
        self.adaptive_step = bool(adaptive_step)
        self.prefetch_bases = bool(prefetch_bases)
        self.creep_follows_speed = bool(creep_follows_speed)
        self._prefetch_asked = None          # (basis, block size, speed set-point, ramp) last predicted for
        self._bases = bases if bases is not None else BasisCache()
        self.points = list(self.model.measurement_points)
        self.settings = settings if settings is not None else config_settings(config)
        self._pending = None
        self._fault_onsets = {}
        self._seed = seed
        self._drive = [s for s in config.shafts if abs(s.speed_ratio - 1.0) < 1e-12]
        self._axle = [s for s in config.shafts if s.speed_ratio < 0] or config.shafts[-1:]
        self._channels()
        self.reset(seed)

    @property
    def basis_cache(self):
        """The BasisCache this simulator takes its static points and bases from (maybe shared)."""
        return self._bases

    @classmethod
    def from_config_file(cls, path, **kw):
        return cls(load_config(path), **kw)

    # ---------------------------------------------------------------- set-up
    def _channels(self):
        """Residual channels, the columns of B (ndof × nc): 5 per bearing, 1 per wheel, 1 per mesh (the state
        channels, whose residual depends on the state), then the input-only ones: 2 per eccentric gear, 1
        drive torque, and the creep channels (_creep_channels: their velocities read by the kernel)."""
        cols = []
        self._bearing_ch = [self._add_bearing_channels(cols, bc) for bc in self.model.bearings]
        self._wheel_ch = []
        for w in self.model.wheel_rail:
            self._wheel_ch.append(len(cols))
            cols.append(self._unit_load(w.wheel_dofs[2]))
        self._mesh_ch = len(cols)
        cols.append(self.model.meshes[0].A.copy())
        self._state_channels = len(cols)          # eccentricity channels below are input-only
        self._ecc = self._add_eccentricity_channels(cols)
        # drive torque beyond the linearisation's (a set-point change until the new static point is in)
        self._torque_ch = None
        if self.model.torque_input_dof is not None:
            self._torque_ch = len(cols)
            cols.append(self.model.external_static_force(1.0) - self.model.external_static_force(0.0))
        self._creep_ch = len(cols)
        shapes, coefficients = self._creep_channels()
        cols.extend(shapes)
        self._creep_params = np.array([[self._creep_ch + i, c] for i, c in enumerate(coefficients)],
                                      float).reshape(-1, 2)
        self._creep_idx = self._creep_params[:, 0].astype(int)      # the creep channels (columns of B)
        self._creep_coef = self._creep_params[:, 1]                 # their Kalker coefficient × speed, N
        self.B = np.array(cols).T
        out = []
        for p in self.points:
            out.extend(self.model.measurement_points[p][:3])
        self._out_dofs = np.array(out)

    def _unit_load(self, dof, minus=None):
        """A channel's DOF pattern (ndof,): +1 at ``dof``, −1 at ``minus`` (the other ring of a bearing)."""
        v = np.zeros(self.model.ndof)
        v[dof] = 1.0
        if minus is not None:
            v[minus] = -1.0
        return v

    def _add_bearing_channels(self, cols, bc):
        """Append bearing ``bc``'s 5 channels (BEARING_CHANNEL_DOFS of the inner ring relative to the outer,
        or to ground) to cols; returns the first one's index."""
        first = len(cols)
        for k in BEARING_CHANNEL_DOFS:
            cols.append(self._unit_load(bc.inner_dofs[k], bc.outer_dofs[k] if bc.outer_dofs is not None else None))
        return first

    def _add_eccentricity_channels(self, cols):
        """Append the lateral and vertical channels (u_y, u_z) of each eccentric gear of the mesh to cols;
        returns the kernel's ep rows [ch_y, ch_z, m·e (kg·m), shaft (0 motor, 1 axle), phase (rad)]."""
        mesh = self.model.meshes[0]
        rows = []
        for gear, dofs in ((mesh.pinion, mesh.pinion_dofs), (mesh.gear, mesh.gear_dofs)):
            shaft, _ = self.config.component(gear.name)
            if gear.eccentricity > 0:
                ch = len(cols)
                cols.extend(self._unit_load(dofs[k]) for k in (1, 2))
                mass = self.model.M[dofs[1], dofs[1]]
                rows.append([ch, ch + 1, mass * gear.eccentricity, 0 if shaft.speed_ratio > 0 else 1, 0.0])
        return rows

    def _creep_channels(self):
        """(unit DOF patterns (n,), coefficients N) with Σ c·v vᵀ = the model's C_creep_unit: each wheel's
        Kalker creep damping × V (wheel_rail.C_creep_unit) by its eigen-decomposition (its slip directions:
        longitudinal u_y + R θ_x, lateral u_x). Along them the kernel carries the creep damping beyond the
        basis's (advance_block's creep channels)."""
        m = self.model
        shapes, coefficients = [], []
        for w in m.wheel_rail:
            c, V = np.linalg.eigh(w.C_creep_unit())
            for j in np.flatnonzero(c > 1e-12 * max(c.max(), 0.0)):
                v = np.zeros(m.ndof)
                v[w.dofs] = V[:, j]
                shapes.append(v)
                coefficients.append(float(c[j]))
        return shapes, coefficients

    def _linearise(self, torque):
        """Static point at ``torque`` (N·m) and its pseudo-modal reduction (sim/modal_basis.py): everything
        of a linearisation that does not depend on speed."""
        m = self.model
        op = solve_static(m, torque=torque)
        K = op.K_tangent
        # the speed-dependent damping (creep) acts on a few DOFs: unit loads there add its static shapes
        creep_dofs = np.flatnonzero(np.abs(m.creep_damping(0.0)).sum(axis=0))
        loads = np.hstack([self.B[:, :self._creep_ch], np.eye(m.ndof)[:, creep_dofs]])   # (creep channels in their span)
        red = PseudoModalReduction(m.M, K, self._fixed_damping(K), m.G, m.creep_damping, self.B, self._out_dofs,
                                   self.reduction_span * self.cutoff_hz, shape_loads=loads,
                                   regularised_dofs=m.torque_output_dofs or [])
        return op, red

    def _fixed_damping(self, K):
        """The damping matrix's speed-independent part (N·s/m): Rayleigh on the tangent K, supports,
        contacts, mesh and the motor's speed control."""
        m = self.model
        _, C_mesh = m.mesh_matrices()
        alpha, beta = m.rayleigh_coefficients(K)
        C = alpha * m.M + beta * K + m.C_fixed + C_mesh
        if m.torque_input_dof is not None:
            C[m.torque_input_dof, m.torque_input_dof] += GOVERNOR_DAMPING
        return C

    def _linearisation(self, torque):
        """(static point, reduction) at ``torque`` from the basis cache (one pair of objects per torque while cached)."""
        return self._bases.result(('static', self._step_key(), torque), lambda: self._linearise(torque))

    def _step_key(self):
        """What besides speed and torque a basis depends on (simulators sharing a cache share the config)."""
        return (self.sample_rate_hz, self.substeps, self.order, self.cutoff_hz, self.static_correction, self.precision,
                self.reduction_span, self.mesh_subnodes)

    def _shared_basis(self, speed, torque, lin=None):
        """(static point, reduction, basis) at the cache's basis speed for ``speed`` and ``torque``;
        ``lin`` the (static point, reduction) pair when the caller has it (else from the cache).

        Bases are cached under their reduction's identity (the entry holds the reduction, so the id
        stays unique): a basis always belongs to the reduction it was asked for, whatever the cache
        dropped meanwhile, so a run's arithmetic does not depend on what else used the cache."""
        op, red = lin if lin is not None else self._linearisation(torque)
        return op, red, self._bases.result(*self._basis_job(red, speed))

    def _basis_job(self, red, speed):
        """(cache key, computation) of the basis of reduction ``red`` at the cache's basis speed for ``speed``."""
        speed = self._bases.snap(speed)
        return ('basis', id(red), speed), lambda: self._compute_basis(red, speed)

    def _compute_basis(self, red, speed):
        """Basis dict (modal_basis.complex_modal_basis) of the reduction ``red`` at motor speed ``speed``
        (rad/s), for this simulator's step settings, with ``kernel`` for the internal step and ``kernel_fine``
        for the fine step (FINE_STEP_DIVISOR times shorter); reads no other state."""
        h = 1.0 / (self.sample_rate_hz * self.substeps)
        return complex_modal_basis(red, speed, self.cutoff_hz, h, self.order, self._state_channels, self.precision,
                                   self.static_correction, self._mesh_ch, self.mesh_subnodes, FINE_STEP_DIVISOR,
                                   velocity_channels=self._creep_idx)

    def _bearing_static(self, b, bc, d):
        """(forces, roller loads, roller angles) of bearing b at the static point: cached per static
        point, so a fault growing block by block (a scenario ramp) does not redo the contact geometry."""
        cache = getattr(self, '_bearing_cache', None)
        if cache is None or cache[0] is not self._op:
            cache = self._bearing_cache = (self._op, {})
        if b not in cache[1]:
            f, _, Q = bc.force_and_tangent(d, 0.0)
            cache[1][b] = (f, Q, bc.geometry(0.0)[2])
        return cache[1][b]

    def _set_roller_slip(self, rng):
        """Seeded roller slip (sim/slip.py): pitch offsets on the model's bearings and the cage-phase process."""
        slip = self.config.excitation.roller_slip
        # The pitch offsets are the assembled bearing's, drawn once from a fixed seed: the static point and
        # the modal bases depend on them, and must not depend on the run's seed (the basis cache is shared
        # by runs and by the axles of one locomotive). The run's seed drives the cage-phase jitter.
        pitch_rng = np.random.default_rng(ROLLER_PITCH_SEED)
        for bc in self.model.bearings:
            bc.roller_offsets = roller_offsets(bc, slip, pitch_rng)
        boxes = [bc for bc in self.model.bearings if bc.outer_dofs is not None] or self.model.bearings
        f_axle = abs(self._axle[0].speed_ratio) * self.config.operating.motor_speed_rpm / 60 if self._axle else 1.0
        bpfo = max(boxes[0].rollers * boxes[0].cage_ratio() * f_axle, 1.0) if boxes else 1.0
        self._cage_phase = CagePhase(self.model.bearings, slip, 1.0 / bpfo, rng)

    def cage_slip_reference(self, horizon_s):
        """ψ(t) → (n_bearings,) of a freshly reset simulator at any t ≤ horizon_s (for the reference solver)."""
        from .reference import FrozenSpline
        spline = FrozenSpline(self._cage_phase.spline, horizon_s)
        scale = self._cage_phase.scale
        return lambda t: (spline(t) - 0.5) * scale

    def bearing_defects(self, bc, Q):
        """The model's BearingDefects of bearing ``bc`` at the current settings; ``Q`` its static roller loads
        (the race spalls sit at the centre of the load zone, the most loaded roller's angle)."""
        key, st = f'fault.{bc.name}.', self.settings.values
        phis = np.tile(bc.roller_angles(0.0), bc.rows)
        load_angle = float(phis[np.argmax(Q)]) if Q.max() > 0 else math.pi / 2
        return bc.defects(st.get(key + 'defect_width_mm', 4.0) * 1e-3,
                          outer_depth=st.get(key + 'outer_race_depth_mm', 0.0) * 1e-3,
                          inner_depth=st.get(key + 'inner_race_depth_mm', 0.0) * 1e-3,
                          roller_depth=st.get(key + 'roller_depth_mm', 0.0) * 1e-3, load_angle=load_angle)

    def _kernel_params(self):
        """Contact, mesh and fault parameter arrays for the kernel from the current settings:
        (bp, bdef, Kt, wp, mp, ep, btab, cin) as kernel.residual_into takes them."""
        bp, bdef, Kt = self._bearing_params()
        ep = np.array(self._ecc, float).reshape(-1, 5)
        cin = np.zeros((0, 2))
        if self._torque_ch is not None:                # the torque set-point beyond the linearisation's
            cin = np.array([[self._torque_ch, self._torque - self._op.torque]])
        return bp, bdef, Kt, self._wheel_params(), self._mesh_params(), ep, self._roller_table(), cin

    def _bearing_params(self):
        """(bp (nb, 23), bdef (nb, 10), Kt (nb, 5, 5)) of the bearings at the static point: geometry, static
        ring deflection and force, defects at the current settings, and the linear tangent (N/m, N·m/rad);
        row layouts in kernel.bearing_residual."""
        m, op = self.model, self._op
        nb = len(m.bearings)
        bp = np.zeros((nb, 23))
        bdef = np.zeros((nb, 10))
        Kt = np.zeros((nb, 5, 5))
        idx = list(BEARING_CHANNEL_DOFS)
        for b, bc in enumerate(m.bearings):
            d = op.q[bc.inner_dofs] - (op.q[bc.outer_dofs] if bc.outer_dofs is not None else 0.0)
            f, Q, _ = self._bearing_static(b, bc, d)
            shaft, _ = self.config.component(bc.name)
            bp[b, :8] = [bc.rollers, bc.rows, bc.contact_angle, bc.row_spacing, bc.pitch_radius,
                         bc.contact_stiffness, bc.clearance, self._bearing_ch[b]]
            bp[b, 8:13] = d[idx]
            bp[b, 13:18] = f[idx]
            bp[b, 18] = bc.roller_diameter
            bp[b, 19] = 0 if shaft.speed_ratio > 0 else 1
            bp[b, 20] = bc.cage_ratio()
            bp[b, 21:23] = math.cos(bc.contact_angle), math.sin(bc.contact_angle)
            Kt[b] = op.bearing_stiffness[bc.name][np.ix_(idx, idx)]
            dfx = self.bearing_defects(bc, Q)
            bdef[b] = [dfx.outer_depth, dfx.outer_angle, dfx.outer_halfwidth, dfx.inner_depth, dfx.inner_angle,
                       dfx.inner_halfwidth, dfx.roller_depth, dfx.roller_index, dfx.roller_halfwidth,
                       dfx.roller_spin_ratio]
        return bp, bdef, Kt

    def wheel_tread(self, wr):
        """The model's TreadProfile of wheel ``wr`` at the current settings: its flat and its polygon (mm → m)."""
        key, st = f'fault.{wr.name}.', self.settings.values
        return TreadProfile(flat_length=st.get(key + 'flat_length_mm', 0.0) * 1e-3,
                            polygon_amplitude=st.get(key + 'polygon_amplitude_mm', 0.0) * 1e-3,
                            polygon_order=st.get(key + 'polygon_order', 0))

    def _wheel_params(self):
        """wp (nw, 12) of the wheel-rail contacts at the static point, with the treads of the current settings
        (wheel_tread; a flat of length l on a wheel of radius R is l²/16R deep); row layout in kernel.residual_into."""
        wp = np.zeros((len(self.model.wheel_rail), 12))
        for w, wr in enumerate(self.model.wheel_rail):
            uz = self._op.q[wr.wheel_dofs[2]]
            F, k = wr.force_and_tangent(uz)
            t = self.wheel_tread(wr)
            wp[w] = [self._wheel_ch[w], wr.hertz_G, uz, F, k, wr.radius, t.flat_length ** 2 / (16 * wr.radius),
                     t.flat_length, t.flat_angle, t.polygon_amplitude, t.polygon_order, t.polygon_phase]
        return wp

    def _mesh_params(self):
        """mp (10 + 2H,) of the gear mesh: mean stiffness, static deflection, the stiffness harmonics and the
        transmission error (zero without excitation.mesh_stiffness_variation), a tooth crack (its relative
        stiffness loss spread over the contact ratio) and the backlash; layout in kernel.residual_into."""
        mesh, st = self.model.meshes[0], self.settings
        H = mesh.stiffness.harmonics
        mp = np.zeros(10 + 2 * H)
        eps = self.config.meshes[0].shape.contact_ratio
        mp[:9] = [self._mesh_ch, mesh.stiffness.mean, float(mesh.A @ self._op.q), mesh.pinion_teeth,
                  st['fault.gear.tooth_crack_loss'] / eps, 0.0, eps * math.pi / mesh.pinion_teeth,
                  mesh.transmission_error, H]
        if st['excitation.mesh_stiffness_variation']:
            mp[9:9 + H] = mesh.stiffness.cos_coeffs
            mp[9 + H:9 + 2 * H] = mesh.stiffness.sin_coeffs
        else:
            mp[7] = 0.0
        mp[9 + 2 * H] = mesh.backlash
        return mp

    def _roller_table(self):
        """btab (nb, 3, N_max): cos, sin and angle (rad) of each roller's position relative to the cage, the
        nominal pitch plus the roller's slip offset (zeros beyond a bearing's rollers)."""
        bearings = self.model.bearings
        btab = np.zeros((len(bearings), 3, max((bc.rollers for bc in bearings), default=1)))
        for b, bc in enumerate(bearings):
            phi = bc.roller_angles(0.0)
            btab[b, 0, :bc.rollers], btab[b, 1, :bc.rollers] = np.cos(phi), np.sin(phi)
            btab[b, 2, :bc.rollers] = phi
        return btab

    # ---------------------------------------------------------------- state
    def reset(self, seed=None):
        """Back to the static equilibrium at the current settings (time keeps running)."""
        if seed is not None:
            self._seed = seed
        if self._pending is not None:
            self.settings, self._pending = self._pending, None
        rng = np.random.default_rng(self._seed)
        self._rng_force, self._rng_track = np.random.default_rng(rng.integers(2 ** 63)), \
            np.random.default_rng(rng.integers(2 ** 63))
        self._set_roller_slip(np.random.default_rng(rng.integers(2 ** 63)))
        if not hasattr(self, 'time_s'):
            self.time_s = 0.0
            self._theta = np.zeros(2)
            self._track_pos = 0.0
        self._speed = self.settings['speed_rpm'] * math.pi / 30
        self._speed_now = self._speed            # the shafts restart at the set-point speed, not where they were
        self._torque = self.settings['torque_nm']
        self._torque_moved = False
        self._op, _, self._basis = self._shared_basis(self._speed, self._torque)
        self._params = self._kernel_params()
        self._random = RandomWheelForce(self.settings['excitation.random_force_n'],
                                        self.config.excitation.random_force_bandwidth, self._rng_force,
                                        max(len(self.model.wheel_rail), 1))
        self._random_t0 = self.time_s
        self._slip_t0 = self.time_s
        self._track = TrackIrregularity(self.settings['excitation.track_irregularity'], self._rng_track)
        nm, nc = len(self._basis['lam']), self.B.shape[1]
        self._z = np.zeros(nm, complex)
        theta, omega, rail, frand = self._grid(1)
        r = np.zeros(nc)
        fo = np.zeros(self._n_forces)
        residual(np.zeros(nc), 0, theta, omega, rail, frand, *self._params, r, fo)
        self._order_state = np.zeros(2, dtype=np.int64)   # low-order steps left, contact-loss steps seen
        self._hold_history(r, fo)

    @property
    def _n_forces(self):
        """Contact-force outputs of the kernel: one per bearing and wheel, and the mesh."""
        return len(self.model.bearings) + len(self.model.wheel_rail) + 1

    def _hold_history(self, r, forces, y_mesh=0.0, v_creep=None):
        """Input history with the channel residual ``r``, mesh deflection channel ``y_mesh`` (m) and creep
        channel velocities ``v_creep`` (default 0) at every node (a multistep start); ``forces`` the contact
        forces (N) of the same evaluation as ``r``: the next sample's (advance_block's out_forces row 0)."""
        self._rh = np.ascontiguousarray(np.repeat(r[None, :], self.order, axis=0))
        self._forces = np.array(forces, float)
        self._yh = np.full(self.order, float(y_mesh))
        nv = len(self._creep_params)
        v = np.zeros(nv) if v_creep is None else np.asarray(v_creep, float)
        self._vh = np.ascontiguousarray(np.repeat(v[None, :], self.order, axis=0))
        self._fine = False                 # the normal step (a constant history holds at any node spacing)
        self._root = np.zeros((len(self.model.bearings), 2, self._params[6].shape[2]))   # rollers' δ^(1/9): none yet
        self._set_history()

    def _set_history(self):
        kern = self._basis['kernel']                          # L^T as the kernel has it (mesh column split off)
        g = self._rh @ (kern[10].astype(float) + 1j * kern[11])   # (q, nm) projected residual history
        dt = np.dtype(self.precision)
        self._ghr, self._ghi = np.ascontiguousarray(g.real, dtype=dt), np.ascontiguousarray(g.imag, dtype=dt)

    @property
    def _z(self):
        return self._zr + 1j * self._zi

    @_z.setter
    def _z(self, value):
        value = np.asarray(value, complex)
        dt = np.dtype(self.precision)
        self._zr, self._zi = np.ascontiguousarray(value.real, dtype=dt), np.ascontiguousarray(value.imag, dtype=dt)

    def apply_settings(self, settings):
        """New settings (SimulationSettings), taking effect at the next block."""
        self._pending = settings

    def _apply_pending(self):
        self._torque_moved = False
        if self._pending is None:
            return
        old, new = self.settings, self._pending
        self.settings, self._pending = new, None
        for f in new.active_faults():
            if old[f['parameter']] == 0.0:
                self._fault_onsets[f['parameter']] = self.time_s
        if new['torque_nm'] != old['torque_nm']:
            # Applied at once, as a torque step on the current linearisation (the contact laws stay exact)
            # until _update_basis installs the new static point (at once for a large step, else once the
            # torque stops moving).
            self._torque = new['torque_nm']
            self._torque_moved = True
        if new['excitation.random_force_n'] != old['excitation.random_force_n']:
            self._random.amplitude = new['excitation.random_force_n']
        if new['excitation.track_irregularity'] != old['excitation.track_irregularity']:
            self._track = TrackTransition(self._track, TrackIrregularity(new['excitation.track_irregularity'],
                                                                         self._rng_track),
                                          self._track_pos, TRACK_TRANSITION_M)
        self._params = self._kernel_params()

    def _physical_state(self):
        """Physical deviation [q; q̇] (2n) from the static point that the modal state holds."""
        b = self._basis
        return b['reduction'].to_physical(np.real((b['Psi'] * b['w']) @ self._z))

    def _rebasis(self, speed, torque):
        """A new basis at ``speed`` (and a new static point if ``torque`` is not the current one's), now."""
        lin = (self._op, self._basis['reduction']) if torque == self._op.torque else None
        self._install_basis(*self._shared_basis(speed, torque, lin))

    def _install_basis(self, op, red, basis):
        """Switch to a new basis (and static point), carrying the physical state over.

        The modal state carries the displacements and velocities: on the same reduction through its
        reduced coordinates (with the quasi-static share the static correction hands over to the kept modes,
        _static_handover), else through the physical state. A new static point (torque change)
        shifts the deviation by q_old − q_new and restarts the input history in the new linearisation.
        """
        old = self._basis
        x = np.real((old['Psi'] * old['w']) @ self._z)               # reduced state of the old basis
        new_point = op is not self._op
        if red is old['reduction']:
            x += self._static_handover(old, basis)
        if red is not old['reduction']:
            X = old['reduction'].to_physical(x)
            if new_point:
                X[:self.model.ndof] += self._op.q - op.q
            x = red.from_physical(X)
        self._op, self._basis, self._speed = op, basis, basis['speed']
        self._z = basis['Li'] @ x
        if new_point:
            self._params = self._kernel_params()
            self._restart_history()
        else:
            self._rebase_creep_history(old['speed'], basis['speed'])
            self._set_history()

    def _static_handover(self, old, new):
        """The change (2r,) of the reduced state the kept modes must hold when the basis ``old`` gives way to ``new``
        on the same reduction, so the physical state, modes plus static correction, stays what it was.

        The static correction carries the quasi-static response of the modes left out to the channel residual r
        (the newest, rh[0]); the kept modes carry the rest. A mode entering the kept set takes over its share,
        −L_m r / λ_m in modal terms. The one that enters along a low-speed ramp is an overdamped creep mode
        (real λ ≈ −5.9e4 1/s at 225 rpm: its |λ| ∝ the creep damping ∝ 1/V falls below the cutoff as the speed
        rises); projected from the old modes alone it started at 0 instead and relaxed to its quasi-static value
        within its 17 µs time constant, displacing one output sample (0.049 m/s² on a wheel, README Known
        limits). For the same set of modes the change is small (the quasi-static shapes move with the speed)."""
        r = self._rh[0]
        return (new['static_state'] - old['static_state']) @ r

    def _creep_offsets(self, w_motor):
        """The creep channels' factor 1/V(t) − 1/V_basis (s/m) at motor speeds ``w_motor`` (rad/s, array):
        the Kalker creep damping at the true rolling speed less the basis's is C_creep_unit times it
        (model.rolling_speed), carried by the kernel's creep channels; zeros without creep_follows_speed.

        The kernel treats it explicitly, a part of a stiff damping term (below ~500 rpm the creep motion
        settles within a step), so it is clipped to ±MAX_CREEP_OFFSET of the basis's 1/V_basis: with the
        default re-basing step it stays within about 8 % (half a step, plus a block of ramp near the 1 m/s
        floor), and a 20 % part (rebasis_fraction 0.4) made a transient of several times the signal that
        decayed only as the speed neared the basis speed (test_integrator_rebasing)."""
        if not self.creep_follows_speed:
            return np.zeros(np.shape(w_motor))
        m = self.model
        basis = 1.0 / m.rolling_speed(self._basis['speed'])
        return np.clip(1.0 / m.rolling_speed(w_motor) - basis, -MAX_CREEP_OFFSET * basis, MAX_CREEP_OFFSET * basis)

    def _rebase_creep_history(self, old_speed, new_speed):
        """The creep channels' input history in a basis at ``new_speed`` instead of ``old_speed`` (rad/s): the
        basis holds c/V_new instead of c/V_old, so each node's residual −c·(1/V − 1/V_basis)·v moves by
        c·(1/V_new − 1/V_old)·v (v from the kernel's velocity history): the effective damping, and with it
        the input the new basis sees, stays what it was (no jump at the re-basing). Exact while the offsets
        are within MAX_CREEP_OFFSET (always with the default step); beyond, approximate."""
        if not self.creep_follows_speed or not len(self._creep_params):
            return
        V = self.model.rolling_speed
        ds = float(1.0 / V(new_speed) - 1.0 / V(old_speed))
        ch, c = self._creep_idx, self._creep_coef
        self._rh[:, ch] += ds * c * self._vh

    def _restart_history(self):
        """Input history after a new linearisation: the residual at the current state, held constant,
        with the low-order steps that follow a contact loss (a clean multistep restart)."""
        b = self._basis
        Cy = b['kernel'][12] + 1j * b['kernel'][13]
        Dy = b['kernel'][14]
        ny = Cy.shape[0]
        theta, omega, rail, frand = self._grid(1)
        nc = self.B.shape[1]
        r = np.zeros(nc)
        fo = np.zeros(self._n_forces)
        y = np.zeros(nc)
        kern = b['kernel']
        v = np.real((kern[-2].astype(float) + 1j * kern[-1]) @ self._z)     # creep channels' velocities
        ch, c = self._creep_idx, self._creep_coef
        creep = -c * self._creep_offsets(omega[0, 0]) * v
        for _ in range(3):                    # y = Re(Cy z) + Dy r(y): the static correction's fixed point
            y[:ny] = np.real(Cy @ self._z) + Dy @ r
            residual(y, 0, theta, omega, rail, frand, *self._params, r, fo)
            r[ch] = creep
        self._order_state[0] = self.order + 1
        self._hold_history(r, fo, y[self._mesh_ch], v)

    def _lag_limit(self, ref):
        """Largest speed difference (rad/s) between the true and the basis speed near basis speed ``ref``."""
        return 0.5 * self.rebasis_fraction * max(abs(ref), REBASIS_FLOOR_RAD_S)

    def _basis_speed_for(self, w):
        """Basis speed for a re-basing at true speed ``w``: half a re-basing step towards the set-point, so
        the basis speed then lags or leads the ramp by at most that half step (the set-point itself when closer)."""
        target = self.settings['speed_rpm'] * math.pi / 30
        half = self._lag_limit(w)
        return w + float(np.clip(target - w, -half, half))

    def _needs_basis(self, w, ref):
        """Whether speed ``w`` is too far from the basis speed ``ref`` (or settles near it, not at it)."""
        target = self.settings['speed_rpm'] * math.pi / 30
        return abs(w - ref) > self._lag_limit(ref) or \
            (w == target and abs(target - ref) > 1e-9 and abs(target - ref) > 0.02 * self._lag_limit(ref))

    def _needs_static_point(self):
        """Whether the torque set-point calls for a new static point now: it differs from the linearisation's
        and either stopped moving (it did not change at this block) or is more than
        TORQUE_REBASIS_FRACTION off (a step, or a ramp moving on)."""
        t_op, t = self._op.torque, self._torque
        if t == t_op:
            return False
        return not self._torque_moved or abs(t - t_op) > TORQUE_REBASIS_FRACTION * max(abs(t), abs(t_op),
                                                                                          TORQUE_FLOOR_NM)

    def _update_basis(self, n):
        """At the start of a block of ``n`` samples: re-base when the speed has left the basis's band or the
        torque calls for a new static point (a basis costs some 40 ms of CPU, a static point with its reduction
        and basis some 75 ms), then start computing the basis a speed ramp will need next (_prefetch_basis)."""
        w = self._speed_now
        torque_due = self._needs_static_point()
        if torque_due or self._needs_basis(w, self._basis['speed']):
            self._rebasis(self._basis_speed_for(w), self._torque if torque_due else self._op.torque)
        if self.prefetch_bases:
            self._prefetch_basis(n)

    def _next_basis_speed(self, n):
        """The basis speed (rad/s) of the next re-basing if the settings stay as they are and the blocks keep
        ``n`` samples, or None (none within PREFETCH_BLOCKS blocks). The block-end speeds are those _grid
        computes (the same arithmetic: w + clip(target − w, ±rate·n/fs)), so on an unchanged ramp the
        prediction is exact."""
        target = self.settings['speed_rpm'] * math.pi / 30
        ramp = self.settings['speed_ramp_rpm_per_s'] * math.pi / 30
        w, ref = self._speed_now, self._basis['speed']
        if w == target:
            return None
        reach = ramp * (n / self.sample_rate_hz)
        for _ in range(PREFETCH_BLOCKS):
            w = w + min(max(target - w, -reach), reach)
            if self._needs_basis(w, ref):
                return self._basis_speed_for(w)
            if w == target:
                return None
        return None

    def _prefetch_basis(self, n):
        """Have the basis cache's worker thread compute the basis of the next re-basing along a speed ramp (on
        the current reduction) while this thread integrates. It changes nothing computed: the re-basing still
        happens at the same block with the same basis (a function of reduction and speed), only ready sooner."""
        if self._torque != self._op.torque:
            return                                   # a new static point is due first
        asked = (id(self._basis), n, self.settings['speed_rpm'], self.settings['speed_ramp_rpm_per_s'])
        if asked == self._prefetch_asked:
            return                                   # predicted for this basis and ramp already
        self._prefetch_asked = asked
        speed = self._next_basis_speed(n)
        if speed is not None:
            self._bases.prefetch(*self._basis_job(self._basis['reduction'], speed))

    def _grid(self, nout, ns=None):
        """Shaft angles/speeds, rail heights and random forces on the internal grid (``ns`` steps per output
        sample, default substeps) of the next block."""
        fs, ns = self.sample_rate_hz, ns or self.substeps
        npts = nout * ns + 1
        tau = np.arange(npts) / (fs * ns)
        target = self.settings['speed_rpm'] * math.pi / 30
        ramp = self.settings['speed_ramp_rpm_per_s'] * math.pi / 30
        w0 = self._speed_now if hasattr(self, '_speed_now') else self._speed
        dw = np.clip(target - w0, -ramp * tau, ramp * tau)
        w_motor = w0 + dw
        # angle = ∫ω dt, trapezoid on the fine grid (exact for the piecewise-linear ramp)
        inc = np.concatenate([[0.0], np.cumsum(0.5 * (w_motor[1:] + w_motor[:-1]) * np.diff(tau))])
        ratio_axle = self._axle[0].speed_ratio if self._axle else 0.0
        t_abs = self.time_s - self._random_t0 + tau
        theta = np.vstack([self._theta[0] + inc, self._theta[1] + ratio_axle * inc,
                           self._cage_phase.sample(self.time_s - self._slip_t0 + tau)])
        omega = np.stack([w_motor, ratio_axle * w_motor])
        nw = max(len(self.model.wheel_rail), 1)
        radius = self.model.wheel_rail[0].radius if self.model.wheel_rail else 0.0
        s = self._track_pos + abs(ratio_axle) * radius * inc
        rail = self._track.profile(s).T[:nw] if self._track.amp is not None else np.zeros((nw, npts))
        frand = self._random.sample(t_abs).T if self._random.amplitude > 0 else np.zeros((nw, npts))
        return (np.ascontiguousarray(theta), np.ascontiguousarray(omega), np.ascontiguousarray(rail),
                np.ascontiguousarray(frand))

    # ---------------------------------------------------------------- stepping
    def _set_fine(self, fine):
        """Switch between the step 1/(fs·substeps) and FINE_STEP_DIVISOR times finer, re-sampling the input
        history onto the new node spacing (the polynomial through the old nodes; coarsening extrapolates
        beyond the last two nodes, so the method runs at order 2 until the history is fresh)."""
        if fine == self._fine:
            return
        ratio = 1.0 / FINE_STEP_DIVISOR if fine else float(FINE_STEP_DIVISOR)   # new spacing in old ones
        q = self.order
        old = -np.arange(q, dtype=float)
        T = np.ones((q, q))                                  # T[j, i] = ℓ_i(−j·ratio)
        for j in range(q):
            for i in range(q):
                for m in range(q):
                    if m != i:
                        T[j, i] *= (-j * ratio - old[m]) / (old[i] - old[m])
        self._rh = np.ascontiguousarray(T @ self._rh)
        self._yh = np.ascontiguousarray(T @ self._yh)
        self._vh = np.ascontiguousarray(T @ self._vh)
        self._fine = fine
        self._set_history()
        if not fine:
            self._order_state[0] = max(self._order_state[0], q + 1)

    def _advance(self, n, mode):
        """One attempt at the next n samples on the current step: (grid, steps per sample, acc, forces, done,
        calm); mode, done and calm as in kernel.advance_block (mode 1 stops at the first contact far from its
        linearisation, with the state back at the block's start)."""
        ns = self.substeps * (FINE_STEP_DIVISOR if self._fine else 1)
        grid = self._grid(n, ns)
        acc = np.zeros((n, len(self._out_dofs)))
        forces = np.empty((n + 1, self._n_forces))
        forces[0] = self._forces           # the first sample's: the last evaluation before the block
        kernel = self._basis['kernel_fine' if self._fine else 'kernel']
        w_motor = grid[1][0]
        creep = self._creep_offsets(w_motor)
        # at a steady speed with the basis at it the creep channels are idle and their velocities not needed
        velocities = int(bool(np.any(creep)) or w_motor[0] != w_motor[-1])
        done, calm = advance_block(self._zr, self._zi, self._ghr, self._ghi, self._rh, *kernel, ns, n, *grid, creep,
                                   *self._params, self._creep_params, acc, forces, self._order_state, self._yh,
                                   self._root, self._vh, velocities, mode, MAX_ACCELERATION)
        return grid, ns, acc, forces, done, calm

    def step_block(self, n):
        """Advance ``n`` output samples; returns a SampleBlock. Raises IntegratorDiverged.

        Adaptive step per block: a block in which a contact left its linearisation (an impact, teeth
        apart: the kernel's order-2 steps) or that diverged is done again with the step FINE_STEP_DIVISOR
        times finer, and the fine step stays until a block passes without such a contact. The attempt on
        the normal step stops at the first such sample (the kernel puts the block's start back)."""
        self._apply_pending()
        self._update_basis(n)
        grid, ns, acc, forces, done, calm = self._advance(n, 1 if self.adaptive_step and not self._fine else 0)
        if done == 0:
            self._set_fine(True)
            grid, ns, acc, forces, done, calm = self._advance(n, 0)
        if done < 0:                              # the kernel put the state back at the block's start
            raise IntegratorDiverged(
                f'integrator diverged in the block starting at t = {self.time_s:.4f} s '
                f'(|a| = {np.nanmax(np.abs(acc)):.3g} m/s², limit {MAX_ACCELERATION:.0e}); reset() to recover')
        if self._fine and calm:
            self._set_fine(False)                 # a calm block on the fine step: back to the normal one
        self._forces = forces[n].copy()           # the next block's first sample's
        theta, omega = grid[0], grid[1]
        out = slice(0, n * ns, ns)
        blk = SampleBlock(
            t0_s=self.time_s, sample_rate_hz=self.sample_rate_hz,
            accel={p: acc[:, 3 * i:3 * i + 3].copy() for i, p in enumerate(self.points)},
            shaft_angle_rad={'motor_shaft': theta[0, out].copy(), 'axle': theta[1, out].copy()},
            shaft_speed_rad_s={'motor_shaft': omega[0, out].copy(), 'axle': omega[1, out].copy()},
            shaft_torque_nm={'motor_shaft': np.full(n, self._torque),
                             'axle': np.full(n, self._torque * self.model.torque_ratio)},
            contact_forces=self._force_dict(forces[:n]),
            faults=[dict(f, onset_s=self._fault_onsets.get(f['parameter'], 0.0))
                    for f in self.settings.active_faults()],
            excitation={'random_force_n': self.settings['excitation.random_force_n'],
                        'track_irregularity': self.settings['excitation.track_irregularity'],
                        'mesh_stiffness_variation': self.settings['excitation.mesh_stiffness_variation']})
        self._theta = theta[:2, -1].copy()
        self._speed_now = float(omega[0, -1])
        ratio_axle = self._axle[0].speed_ratio if self._axle else 0.0
        radius = self.model.wheel_rail[0].radius if self.model.wheel_rail else 0.0
        self._track_pos += abs(ratio_axle) * radius * (theta[0, -1] - theta[0, 0])
        if isinstance(self._track, TrackTransition) and self._track.done(self._track_pos):
            self._track = self._track.new
        self.time_s += n / self.sample_rate_hz
        return blk

    def _force_dict(self, forces):
        m = self.model
        d = {}
        for i, bc in enumerate(m.bearings):
            d[f'{bc.name}.vertical'] = forces[:, i]
        for j, w in enumerate(m.wheel_rail):
            d[f'{w.name}.normal'] = forces[:, len(m.bearings) + j]
        d['mesh'] = forces[:, -1]
        return d
