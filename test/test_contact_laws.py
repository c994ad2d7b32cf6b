"""The kernel's compiled contact laws (sim/kernel.py) equal the model's definitions (loco_vib/model).

At many random states — rollers of defected bearings (outer race, inner race and roller spalls), wheels
with a flat, a polygon (out-of-round tread) or both and off the rail, the mesh in its backlash and on the
back flank with a cracked tooth —
the forces the integrator's residual adds up must agree with BearingContact, WheelRailContact and
gear_mesh.Mesh.force (mesh_force) to 1e-10 relative. The kernel's parameters come from the simulator's own packing
(_kernel_params), so the test covers the packing as well as the law.
"""
import copy
import math

import numpy as np
import pytest

from loco_vib.config import default_config_path, load_config
from loco_vib.model.wheel_rail import TreadProfile
from loco_vib.sim.integrator import BEARING_CHANNEL_DOFS, TransmissionSimulator
from loco_vib.sim.kernel import residual

STATES = 400
REL = 1e-10
IDX = list(BEARING_CHANNEL_DOFS)


@pytest.fixture(scope='module')
def faulty():
    cfg = load_config(default_config_path())
    cfg = copy.deepcopy(cfg)
    cfg.meshes[0].backlash = 1.0e-4
    sim = TransmissionSimulator(cfg, seed=2)
    sim.apply_settings(sim.settings.updated(**{
        'fault.bearing_left.outer_race_depth_mm': 0.05, 'fault.bearing_left.defect_width_mm': 12.0,
        'fault.bearing_right.inner_race_depth_mm': 0.04, 'fault.bearing_right.defect_width_mm': 12.0,
        'fault.bearing_left.roller_depth_mm': 0.03,
        'fault.wheel_left.flat_length_mm': 60.0, 'fault.gear.tooth_crack_loss': 0.6,
        'fault.wheel_left.polygon_amplitude_mm': 0.02, 'fault.wheel_left.polygon_order': 7,
        'fault.wheel_right.polygon_amplitude_mm': 0.05, 'fault.wheel_right.polygon_order': 23}))
    sim.reset()
    return sim


def _defects(sim, b):
    """The model's BearingDefects of bearing b for the simulator's fault settings."""
    bc = sim.model.bearings[b]
    key, st = f'fault.{bc.name}.', sim.settings.values
    q = sim._op.q
    d = q[bc.inner_dofs] - (q[bc.outer_dofs] if bc.outer_dofs is not None else 0.0)
    _, _, Q = bc.force_and_tangent(d, 0.0)
    load_angle = float(np.tile(bc.roller_angles(0.0), bc.rows)[np.argmax(Q)])
    return bc.defects(st.get(key + 'defect_width_mm', 4.0) * 1e-3,
                      outer_depth=st.get(key + 'outer_race_depth_mm', 0.0) * 1e-3,
                      inner_depth=st.get(key + 'inner_race_depth_mm', 0.0) * 1e-3,
                      roller_depth=st.get(key + 'roller_depth_mm', 0.0) * 1e-3, load_angle=load_angle)


def _random_states(sim, rng):
    """(y, theta) pairs: channel deviations up to twice the static deflections, shaft angles anywhere."""
    m, q = sim.model, sim._op.q
    nc = sim.B.shape[1]
    scale = np.zeros(nc)
    for b, bc in enumerate(m.bearings):
        d = q[bc.inner_dofs] - (q[bc.outer_dofs] if bc.outer_dofs is not None else 0.0)
        scale[sim._bearing_ch[b]:sim._bearing_ch[b] + 5] = 2.0 * np.abs(d[IDX]).max()
    for w, wr in enumerate(m.wheel_rail):
        scale[sim._wheel_ch[w]] = 2.0 * abs(q[wr.wheel_dofs[2]])
    scale[sim._mesh_ch] = 3.0 * abs(m.meshes[0].A @ q) + 2.0 * m.meshes[0].backlash
    for _ in range(STATES):
        y = rng.uniform(-1, 1, nc) * scale
        theta = rng.uniform(0, 2 * math.pi * 50, (2, 1))
        yield y, theta


def _kernel(sim, y, theta, rail):
    nc = sim.B.shape[1]
    r = np.zeros(nc)
    fo = np.zeros(sim._n_forces)
    omega = np.zeros((2, 1))
    residual(y, 0, theta, omega, rail, np.zeros_like(rail), *sim._params, r, fo)
    return r, fo


def test_bearing_law_kernel_equals_model_at_random_states_with_defects(faulty):
    sim = faulty
    m, q = sim.model, sim._op.q
    bp, Kt = sim._params[0], sim._params[2]
    rng = np.random.default_rng(1)
    defects = [_defects(sim, b) for b in range(len(m.bearings))]
    assert sum(d.any() for d in defects) == 2
    hits = unloaded = 0
    rail = np.zeros((len(m.wheel_rail), 1))
    for y, theta in _random_states(sim, rng):
        r, _ = _kernel(sim, y, theta, rail)
        for b, bc in enumerate(m.bearings):
            ch = sim._bearing_ch[b]
            sh = int(bp[b, 19])
            cage = bc.cage_ratio() * theta[sh, 0]
            d = q[bc.inner_dofs] - (q[bc.outer_dofs] if bc.outer_dofs is not None else 0.0)
            d[IDX] += y[ch:ch + 5]
            gap = bc.defect_clearance(defects[b], cage, theta[sh, 0])
            f_model, _, Q = bc.force_and_tangent(d, cage, extra_clearance=gap)
            f_kernel = r[ch:ch + 5] - Kt[b] @ y[ch:ch + 5] + bp[b, 13:18]
            tol = REL * np.abs(f_model).max()
            np.testing.assert_allclose(f_kernel, f_model[IDX], rtol=0, atol=tol, err_msg=bc.name)
            hits += int(np.any((gap > 0) & (Q >= 0)))
            unloaded += int(np.any(Q == 0))
    assert hits > 50 and unloaded > 50          # the defects and the unloaded rollers were exercised


def _events_per_turn(gap, turns):
    """Separate contacts with a defect (runs of gap > 0 on a fine angle grid, wrapped) per inner-ring turn."""
    on = np.asarray(gap) > 0
    return np.count_nonzero(on & ~np.roll(on, 1)) / turns


def test_roller_spall_meets_the_races_at_2_bsf_and_the_outer_spall_at_bpfo():
    """Kinematics of the defect law against the textbook frequencies (docs/condition_monitoring: an outer-race
    spall is struck BPFO = N·½(1 − d/D·cos α) times and a roller spall 2×BSF = D/d·(1 − (d/D·cos α)²) times
    per inner-ring turn, the roller meeting both races once per spin), from the geometry alone: the model's
    defect_clearance on a grid of the shaft angle (1000 points a turn, ~10 in each contact) over 40 turns at a
    constant speed, the separate contacts counted, for an axle box and a gearbox bearing. The roller spall was struck 2×BSF·(1 + d/D·cos α) times (7.43 instead of 6.47 per turn
    here: the spin ratio had (1 − g²) for the cage-frame (1 − g))."""
    cfg = load_config(default_config_path())
    sim = TransmissionSimulator(cfg, seed=2)
    turns = 40
    theta = np.linspace(0.0, 2 * math.pi * turns, 1000 * turns, endpoint=False)
    names = {'bearing_left', 'gearbox_bearing_motor_side'}
    for bc in (b for b in sim.model.bearings if b.name in names):
        g = bc.roller_diameter / (2 * bc.pitch_radius) * math.cos(bc.contact_angle)
        bsf = bc.pitch_radius / bc.roller_diameter * (1 - g * g)
        roller = bc.defects(4e-3, roller_depth=5e-5)
        outer = bc.defects(4e-3, outer_depth=5e-5)
        cage = 0.5 * (1 - g) * theta
        gap_roller = [bc.defect_clearance(roller, c, t)[0] for c, t in zip(cage, theta)]
        gap_outer = [bc.defect_clearance(outer, c, t)[:bc.rollers].max() for c, t in zip(cage, theta)]
        assert _events_per_turn(gap_roller, turns) == pytest.approx(2 * bsf, abs=2.5 / turns), bc.name
        assert _events_per_turn(gap_outer, turns) == pytest.approx(bc.rollers * 0.5 * (1 - g), abs=2.5 / turns), bc.name


def _tread(sim, wheel):
    """The model's TreadProfile of ``wheel`` for the simulator's fault settings (mm → m)."""
    st = sim.settings.values
    return TreadProfile(flat_length=st[f'fault.{wheel}.flat_length_mm'] * 1e-3,
                        polygon_amplitude=st[f'fault.{wheel}.polygon_amplitude_mm'] * 1e-3,
                        polygon_order=st[f'fault.{wheel}.polygon_order'])


def test_wheel_rail_law_kernel_equals_model_with_flat_polygon_and_loss_of_contact(faulty):
    sim = faulty
    m, q = sim.model, sim._op.q
    nb = len(m.bearings)
    treads = {wr.name: _tread(sim, wr.name) for wr in m.wheel_rail}
    assert treads['wheel_left'].flat_length > 0 and treads['wheel_right'].polygon_order == 23
    rng = np.random.default_rng(2)
    lost = on_flat = 0
    gaps = {wr.name: [] for wr in m.wheel_rail}
    for y, theta in _random_states(sim, rng):
        rail = rng.uniform(-2e-5, 2e-5, (len(m.wheel_rail), 1))
        _, fo = _kernel(sim, y, theta, rail)
        for w, wr in enumerate(m.wheel_rail):
            uz = q[wr.wheel_dofs[2]] + y[sim._wheel_ch[w]]
            gap = wr.tread_gap(theta[1, 0], treads[wr.name])
            F, _ = wr.force_and_tangent(uz, rail_z=rail[w, 0], tread_gap=gap)
            assert fo[nb + w] == pytest.approx(F, rel=REL, abs=REL * 1e5)
            lost += F == 0.0
            on_flat += wr.flat_depth(theta[1, 0], treads[wr.name].flat_length) > 0
            gaps[wr.name].append(gap)
    assert lost > 20 and on_flat > 5
    # the polygon's gap covered its whole range −A..A on the polygon-only wheel
    right = np.array(gaps['wheel_right'])
    assert right.min() < -0.9 * 5e-5 and right.max() > 0.9 * 5e-5


def test_polygon_gap_is_the_radius_deviation_at_the_contact():
    """−A·cos(N·θ + φ), also after many revolutions (θ wrapped), and 0 on a round tread."""
    from loco_vib.model.wheel_rail import WheelRailContact
    wr = WheelRailContact('w', np.arange(6), 0.46, 5e-8, 0.0)
    A, N, phi = 3e-5, 21, 0.4
    for theta in (0.0, 1.234, -7.5, 2 * math.pi * 1e5 + 0.3):
        assert wr.polygon_gap(theta, A, N, phi) == pytest.approx(-A * math.cos(N * theta + phi), abs=1e-9 * A * N)
    assert wr.polygon_gap(1.0, 0.0, N) == 0.0
    tread = TreadProfile(flat_length=0.05, polygon_amplitude=A, polygon_order=N)
    assert wr.tread_gap(0.0, tread) == pytest.approx(0.05 ** 2 / (16 * 0.46) - A)


def test_mesh_law_kernel_equals_model_with_backlash_and_cracked_tooth(faulty):
    sim = faulty
    m, q = sim.model, sim._op.q
    mesh, spec = m.meshes[0], sim.config.meshes[0]
    crack = sim.settings['fault.gear.tooth_crack_loss']
    rng = np.random.default_rng(3)
    regions = set()
    rail = np.zeros((len(m.wheel_rail), 1))
    for y, theta in _random_states(sim, rng):
        _, fo = _kernel(sim, y, theta, rail)
        Aq = float(mesh.A @ q) + y[sim._mesh_ch]
        F = mesh.force(Aq, theta[0, 0], crack)     # the model's mesh element and its law
        assert mesh.contact_ratio == spec.shape.contact_ratio
        assert fo[-1] == pytest.approx(F, rel=REL, abs=REL * abs(mesh.stiffness.mean * Aq))
        d = Aq - mesh.transmission_error * math.sin(mesh.pinion_teeth * theta[0, 0])
        regions.add('drive' if d >= 0 else 'gap' if d > -mesh.backlash else 'back')
    assert regions == {'drive', 'gap', 'back'}
