"""Rotor behaviour of the assembled model: gyroscopic whirl splitting against the closed-form
overhung-disk result, whirl labels, FRF modal superposition vs direct solve, static force
balance, and the dimensional consistency of the gear-mesh vector."""
import copy
import math

import numpy as np
import pytest
import scipy.linalg as sla

from loco_vib.analysis.frf import compute_frf, frf_direct, frf_modal, parse_point, state_space_modes
from loco_vib.analysis.linear import LinearSystem, linearise
from loco_vib.analysis.modal import classify_whirl, modal_analysis
from loco_vib.config import default_config_path, load_config, parse_config
from loco_vib.model.assembly import ShaftNodes, build_model
from loco_vib.model.rigid_body import rigid_body_matrices
from loco_vib.model.shaft import timoshenko_element
from loco_vib.model.static import contact_forces, solve_static

E, GS = 2.1e11, 8.1e10


# --- overhung disk on a (nearly) massless cantilever: closed form ---------------------------------

SHAFT_L, SHAFT_D = 0.4, 0.05
DISK_M, DISK_IP, DISK_ID = 20.0, 0.5, 0.25
RHO_LIGHT = 1e-3                       # a massless shaft, so the closed form applies


def cantilever_tip_stiffness():
    """2×2 stiffness of the tip (v, θ) of a clamped Timoshenko cantilever, inverse of its flexibility."""
    A = math.pi / 4 * SHAFT_D ** 2
    I = math.pi / 64 * SHAFT_D ** 4
    nu = E / (2 * GS) - 1
    kappa = 6 * (1 + nu) / (7 + 6 * nu)           # solid circle (Cowper)
    L = SHAFT_L
    flex = np.array([[L ** 3 / (3 * E * I) + L / (kappa * GS * A), L ** 2 / (2 * E * I)],
                     [L ** 2 / (2 * E * I), L / (E * I)]])
    return np.linalg.inv(flex)


def overhung_disk_frequencies(spin):
    """(forward, backward) whirl frequencies in Hz at spin speed ``spin`` (rad/s), two of each.

    With r = v + i·w and the matching complex tilt, a synchronous orbit e^{iωt} gives
    (k11 − mω²)(k22 − I_d ω² + I_p Ω ω) − k12² = 0; roots ω > 0 whirl forward, ω < 0 backward.
    """
    k = cantilever_tip_stiffness()
    k11, k12, k22 = k[0, 0], k[0, 1], k[1, 1]
    m, ip, idia = DISK_M, DISK_IP, DISK_ID
    coeffs = [m * idia, -m * ip * spin, -(m * k22 + idia * k11), k11 * ip * spin, k11 * k22 - k12 ** 2]
    roots = np.roots(coeffs)
    assert np.allclose(roots.imag, 0, atol=1e-6 * np.abs(roots).max())
    w = np.sort(roots.real)
    return np.sort(w[w > 0]) / (2 * math.pi), np.sort(-w[w < 0]) / (2 * math.pi)


class _Rotor:
    """Just enough of a TransmissionModel for classify_whirl: one shaft spinning at the motor speed."""

    def __init__(self, nodes):
        self.shafts = {'rotor': ShaftNodes('rotor', np.linspace(0, SHAFT_L, nodes), 0, 1.0)}


def overhung_rotor_modes(spin, elements=8):
    le = SHAFT_L / elements
    n = 6 * (elements + 1)
    M, K, G = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    Me, Ke, Ge = timoshenko_element(le, SHAFT_D, 0.0, E, GS, RHO_LIGHT)
    for e in range(elements):
        i = np.arange(6 * e, 6 * e + 12)
        M[np.ix_(i, i)] += Me
        K[np.ix_(i, i)] += Ke
        G[np.ix_(i, i)] += Ge
    Md, Gd = rigid_body_matrices(DISK_M, DISK_IP, DISK_ID)
    tip = np.arange(n - 6, n)
    M[np.ix_(tip, tip)] += Md
    G[np.ix_(tip, tip)] += Gd
    # clamp the root; keep only the bending DOFs (axial/torsion are uncoupled and not of interest)
    free = np.array([d for d in range(6, n) if d % 6 in (1, 2, 4, 5)])
    ix = np.ix_(free, free)
    sysr = LinearSystem(M[ix], np.zeros((len(free), len(free))), G[ix], K[ix], spin)
    A, _ = sysr.state_matrix()
    lam, vec = sla.eig(A)
    keep = lam.imag > 0
    lam, vec = lam[keep], vec[:len(free), keep]
    order = np.argsort(lam.imag)[:4]
    model = _Rotor(elements + 1)
    out = []
    for k in order:
        shape = np.zeros(n, complex)
        shape[free] = vec[:, k]
        out.append((lam[k].imag / (2 * math.pi), classify_whirl(model, shape)))
    return out


@pytest.mark.parametrize('spin', [300.0, 1000.0, 3000.0])
def test_overhung_disk_matches_closed_form_and_whirl_labels(spin):
    fwd, bwd = overhung_disk_frequencies(spin)
    fe = overhung_rotor_modes(spin)
    fe_f = sorted(f for f, w in fe if w == 'forward')
    fe_b = sorted(f for f, w in fe if w == 'backward')
    assert len(fe_f) == 2 and len(fe_b) == 2, fe
    assert np.allclose(fe_f, fwd, rtol=2e-3), (fe_f, fwd)
    assert np.allclose(fe_b, bwd, rtol=2e-3), (fe_b, bwd)


def test_overhung_disk_splits_with_speed():
    f0 = overhung_disk_frequencies(0.0)
    assert np.allclose(f0[0], f0[1])                  # no spin: forward = backward
    prev = [f for f, _ in overhung_rotor_modes(1.0)]
    ff_prev, fb_prev = None, None
    for spin in (500.0, 1500.0, 3000.0):
        fe = overhung_rotor_modes(spin)
        ff = min(f for f, w in fe if w == 'forward')
        fb = min(f for f, w in fe if w == 'backward')
        assert ff > prev[0] * (1 - 1e-9) and fb < prev[0]
        if ff_prev is not None:
            assert ff > ff_prev and fb < fb_prev        # forward rises, backward falls
        ff_prev, fb_prev = ff, fb


# --- the same physics through the config → model → modal_analysis pipeline -----------------------

def disk_rotor_config():
    """A shaft with a heavy disk between two preloaded roller bearings (grounded), no gravity."""
    bearing = dict(type='bearing', rollers=16, roller_diameter=0.012, pitch_diameter=0.08, contact_angle_deg=12.0,
                   rows=2, row_spacing=0.03, clearance=-2.0e-5, contact_stiffness=1.0e9)
    return parse_config({
        'materials': {'steel': {'youngs_modulus': E, 'shear_modulus': GS, 'density': 7850}},
        'shafts': [{'name': 'rotor', 'material': 'steel',
                    'segments': [{'length': 1.0, 'outer_diameter': 0.06, 'elements': 12}],
                    'components': [dict(bearing, name='b1', position=0.05),
                                   {'type': 'disk', 'name': 'disk', 'position': 0.7, 'mass': 30.0,
                                    'polar_inertia': 1.2, 'diametral_inertia': 0.6},
                                   dict(bearing, name='b2', position=0.95)]}],
        'operating': {'gravity': 0.0, 'torque': 0.0}})


def test_disk_rotor_whirl_splitting_through_modal_analysis():
    model = build_model(disk_rotor_config())
    op = solve_static(model)
    assert np.allclose(op.q, 0, atol=1e-12)            # symmetric preload, no load: stays centred
    assert all(np.all(Q > 0) for Q in op.bearing_loads.values())
    bending = lambda speed: [m for m in modal_analysis(model, speed, count=8, operating_point=op)
                             if m.kind == 'bending'][:4]
    low = bending(0.0)
    f0 = low[0].frequency_hz
    assert abs(low[1].frequency_hz / f0 - 1) < 1e-6   # axisymmetric at rest: a degenerate pair
    for speed in (300.0, 1000.0):
        modes = bending(speed)
        fwd = [m for m in modes if m.whirl == 'forward']
        bwd = [m for m in modes if m.whirl == 'backward']
        assert fwd and bwd
        assert fwd[0].frequency_hz > f0 and bwd[0].frequency_hz < f0
    f_fast = bending(1000.0)
    f_slow = bending(300.0)
    ff = lambda ms: min(m.frequency_hz for m in ms if m.whirl == 'forward')
    fb = lambda ms: min(m.frequency_hz for m in ms if m.whirl == 'backward')
    assert ff(f_fast) > ff(f_slow) and fb(f_fast) < fb(f_slow)
    # reversing the spin swaps the whirl labels of the same frequencies
    rev = [m for m in modal_analysis(model, 1000.0, count=8, operating_point=op, system=_reversed(model, op, 1000.0))
           if m.kind == 'bending'][:4]
    by_f = {round(m.frequency_hz, 6): m.whirl for m in f_fast}
    for m in rev:
        w = by_f.get(round(m.frequency_hz, 6))
        assert w is not None and {w, m.whirl} == {'forward', 'backward'}


def _reversed(model, op, speed):
    """The linear system at −speed, but labelled for the model's (positive) spin: whirl flips."""
    lin = linearise(model, speed, op)
    return LinearSystem(lin.M, lin.C, -lin.G, lin.K, speed)


# --- FRF ---------------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def default_model():
    model = build_model(load_config(default_config_path()))
    return model, solve_static(model)


@pytest.fixture(scope='module')
def system_374(default_model):
    """The linear system at Ω = 374 rad/s and its state-space eigen-decomposition (computed once)."""
    model, op = default_model
    lin = linearise(model, 374.0, op)
    return lin, state_space_modes(lin)


def test_frf_modal_equals_direct_with_all_modes(default_model, system_374):
    model, op = default_model
    lin, ss = system_374
    f = np.linspace(2.0, 2000.0, 200)
    for inp, out in (('wheel_left:z', 'bearing_left:z'), ('bearing_right:y', 'wheel_left:x'),
                     ('wheel_right:torsion', 'bearing_left:z')):
        r = compute_frf(model, 374.0, inp, out, f, system=lin, decomposition=ss)
        assert r.max_relative_difference() < 1e-6, (inp, out, r.max_relative_difference())
        assert np.abs(r.direct).max() > 0


def test_frf_truncation_converges(default_model, system_374):
    model, op = default_model
    lin, ss = system_374
    i, o = model.dof('wheel_left', 'z'), model.dof('bearing_left', 'z')
    f = np.linspace(2.0, 600.0, 200)
    Hd = frf_direct(lin, i, o, f)
    errs = [np.abs(frf_modal(lin, i, o, f, modes=n, decomposition=ss) - Hd).max() / np.abs(Hd).max() for n in (10, 40, 160)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.05


def test_frf_reciprocity_and_gyroscopic_reversal(default_model):
    """At Ω = 0, M, C, K are symmetric: H_ij = H_ji. With spin, H_ij(Ω) = H_ji(−Ω) (Gᵀ = −G)."""
    model, op = default_model
    i, o = model.dof('wheel_left', 'y'), model.dof('bearing_right', 'z')
    f = np.linspace(5.0, 1500.0, 120)
    lin0 = linearise(model, 0.0, op)
    assert np.allclose(frf_direct(lin0, i, o, f), frf_direct(lin0, o, i, f), rtol=1e-8, atol=0)
    lin = linearise(model, 374.0, op)
    lin_rev = LinearSystem(lin.M, lin.C, lin.G, lin.K, -374.0)
    assert np.allclose(frf_direct(lin, i, o, f), frf_direct(lin_rev, o, i, f), rtol=1e-8, atol=0)


def test_frf_static_limit_and_accelerance(default_model, system_374):
    model, op = default_model
    lin, ss = system_374
    i, o = model.dof('bearing_left', 'z'), model.dof('bearing_left', 'z')
    # the point receptance tends to the static flexibility (K⁻¹)_ii as ω → 0 (z is not in the free torsion null space)
    H = frf_direct(lin, i, o, [1e-3])[0]
    flex = np.linalg.solve(lin.K + 1e-9 * np.abs(lin.K).max() * _torsion_pin(model), np.eye(model.ndof)[i])[o]
    assert H.real == pytest.approx(flex, rel=1e-3)
    f = np.array([100.0, 700.0])
    assert np.allclose(frf_modal(lin, i, o, f, accelerance=True, decomposition=ss),
                       -(2 * np.pi * f) ** 2 * frf_modal(lin, i, o, f, decomposition=ss))
    assert np.allclose(frf_direct(lin, i, o, f, accelerance=True), -(2 * np.pi * f) ** 2 * frf_direct(lin, i, o, f))


def _torsion_pin(model):
    P = np.zeros((model.ndof, model.ndof))
    for d in model.torque_output_dofs:
        P[d, d] = 1.0
    return P


def test_parse_point_and_unknown_names(default_model):
    model, _ = default_model
    assert parse_point('wheel_left:z') == ('wheel_left', 'z')
    for bad in ('wheel_left', 'a:b:c', ':z', 'wheel_left:'):
        with pytest.raises(ValueError):
            parse_point(bad)
    with pytest.raises(KeyError):
        model.dof('no_such_point', 'z')
    with pytest.raises(KeyError):
        model.dof('wheel_left', 'q')


# --- static equilibrium: force balance -------------------------------------------------------------

def _vertical_balance(model, op, torque):
    """Σ over all bodies of the vertical forces: external + ground reactions (rails, grounded bearings, suspension)."""
    f_ext = model.external_static_force(torque)
    weight_and_sprung = f_ext[np.arange(2, model.ndof, 6)].sum()
    rails = sum(op.wheel_loads.values())
    grounded = 0.0
    for bc in model.bearings:
        if bc.outer_dofs is None:
            fb, _, _ = bc.force_and_tangent(op.q[bc.inner_dofs])
            grounded += fb[2]
    suspension = -(model.K_supports @ op.q)[np.arange(2, model.ndof, 6)].sum()
    return weight_and_sprung, rails, grounded, suspension


def test_static_wheelset_alone_wheel_loads_sum_to_axle_load():
    cfg = load_config(default_config_path())
    cfg = copy.deepcopy(cfg)
    cfg.shafts = [s for s in cfg.shafts if s.name == 'axle']
    cfg.meshes = []
    cfg.operating.torque = 0.0
    # put the gear in the middle, so the wheelset is symmetric
    _, gear = cfg.component('big_gear')
    gear.position = 1.05
    model = build_model(cfg)
    op = solve_static(model)
    W, rails, grounded, suspension = _vertical_balance(model, op, 0.0)
    assert grounded == 0.0
    assert rails + suspension + W == pytest.approx(0.0, abs=1e-6 * abs(W))
    # the suspension carries only its spring force k_z·u_z; the rails carry the rest of the axle load
    assert rails == pytest.approx(cfg.wheel_rail.axle_load, rel=1e-2)
    assert 0 < suspension < 0.01 * rails
    assert rails + suspension == pytest.approx(cfg.wheel_rail.axle_load, rel=1e-6)
    loads = list(op.wheel_loads.values())
    assert loads[0] == pytest.approx(loads[1], rel=1e-6)   # symmetric wheelset
    # Hertz: each wheel's compression is G·F^(2/3)
    for w in model.wheel_rail:
        assert -op.q[w.wheel_dofs[2]] == pytest.approx(w.hertz_G * op.wheel_loads[w.name] ** (2 / 3), rel=1e-6)


def test_static_default_config_force_balance(default_model):
    model, op = default_model
    torque = model.config.operating.torque
    W, rails, grounded, suspension = _vertical_balance(model, op, torque)
    # global vertical balance: the drive shaft's gearbox bearings take the mesh reaction to ground
    assert rails + grounded + suspension + W == pytest.approx(0.0, abs=1e-6 * abs(W))
    # the vertical mesh force on the gear is what the rails carry beyond the axle load
    m = model.meshes[0]
    mesh_force = op.mesh_force[m.name]
    gear_vertical = -mesh_force * m.A[m.gear_dofs[2]]
    assert rails + suspension == pytest.approx(model.config.wheel_rail.axle_load - gear_vertical, rel=1e-6)
    # each axle box is in equilibrium: bearing force + suspension spring + sprung load + own weight = 0
    f_ext = model.external_static_force(torque)
    for bc in model.bearings:
        if bc.outer_dofs is None:
            continue
        fb, _, Q = bc.force_and_tangent(op.q[bc.inner_dofs] - op.q[bc.outer_dofs])
        h = bc.outer_dofs
        on_housing = -fb[:3] - (model.K_supports @ op.q)[h[:3]] + f_ext[h[:3]]
        assert np.abs(on_housing).max() < 1e-6 * abs(W)
        assert np.all(Q >= 0) and Q.max() > 0
        # the rollers' loads add up to the radial force along their contact normals
        b, _, _ = bc.geometry(0.0)
        assert np.allclose(-(b.T @ Q)[:3], fb[:3])
    # torque balance through the mesh: motor torque = mesh force × pinion torsional arm
    assert mesh_force * m.A[m.pinion_dofs[3]] == pytest.approx(torque, rel=1e-6)
    # and the Newton residual is small everywhere
    fc, _, _ = contact_forces(model, op.q)
    Kmesh, _ = model.mesh_matrices()
    r = (model.K + Kmesh) @ op.q - fc - f_ext
    assert np.abs(r).max() < 1e-6 * abs(W)


# --- the gear-mesh vector ----------------------------------------------------------------------------

def test_mesh_vector_dimensionally_consistent(default_model):
    model, _ = default_model
    cfg = model.config
    m = model.meshes[0]
    _, p = cfg.component(m.pinion.name)
    _, g = cfg.component(m.gear.name)
    beta = math.radians(p.helix_angle_deg)
    alpha_t = math.atan(math.tan(math.radians(p.pressure_angle_deg)) / math.cos(beta))
    beta_b = math.atan(math.tan(beta) * math.cos(alpha_t))
    rb_p = p.module * p.teeth / (2 * math.cos(beta)) * math.cos(alpha_t)
    rb_g = g.module * g.teeth / (2 * math.cos(beta)) * math.cos(alpha_t)
    Ap, Ag = m.A[m.pinion_dofs], m.A[m.gear_dofs]
    assert abs(Ap[3]) == pytest.approx(rb_p * math.cos(beta_b), rel=1e-9)
    assert abs(Ag[3]) == pytest.approx(rb_g * math.cos(beta_b), rel=1e-9)
    # the translational part is the unit tooth normal, opposite on the two gears; axial share sin β_b
    assert np.linalg.norm(Ap[:3]) == pytest.approx(1.0, rel=1e-12)
    assert np.allclose(Ag[:3], -Ap[:3])
    assert abs(Ap[0]) == pytest.approx(math.sin(beta_b), rel=1e-9)
    # gears turning opposite at the speed ratio leave δ unchanged: A_θp·ω_p + A_θg·ω_g = 0
    assert Ap[3] * 1.0 + Ag[3] * (-p.teeth / g.teeth) == pytest.approx(0.0, abs=1e-12)
    # a rigid translation of both gears together does not load the mesh
    t = np.zeros(model.ndof)
    for d in range(3):
        t[:] = 0
        t[m.pinion_dofs[d]] = t[m.gear_dofs[d]] = 1.0
        assert abs(m.A @ t) < 1e-12
