"""What the default config does and does not reproduce of the paper (Yang et al. 2020), honestly.

Reproduced (asserted): the gear-mesh frequency z1·n1/60 at 3200 rpm, the paper's cage and
varying-compliance frequencies from its own formula, and the physical cage frequency of the
configured bearing geometry.

Calibrated (asserted): the bearing resonance √(k_yy/m_b) = 7717 rad/s, with k the mean vertical
tangent stiffness of the axle boxes and m_b the axle-box mass; Table 1 read in rad/s (its row is
labelled ω, and the paper writes ω in rad/s throughout): 314.1, 363.6, 540, 939, 1016 rad/s =
49.99, 57.87, 85.94, 149.45, 161.70 Hz as the first five rotor-family modes at Ω = 374 rad/s —
modes 1, 2, 4 and 5 within 5 %; mode 3 is out of physical reach (asserted as the known gap, with
the README's numbers, so the day it closes the test says so).
"""
import copy
import math

import numpy as np
import pytest

from loco_vib.analysis.campbell import excitation_orders
from loco_vib.analysis.modal import modal_analysis
from loco_vib.config import default_config_path, load_config
from loco_vib.model.assembly import build_model
from loco_vib.model.bearing_contact import LOAD_EXPONENT
from loco_vib.model.static import solve_static

TABLE1_HZ = np.array([314.1, 363.6, 540.0, 939.0, 1016.0]) / (2 * math.pi)   # rad/s → Hz
TABLE1_SPEED = 374.0                   # rad/s, motor
BEARING_RESONANCE = 7717.0             # rad/s, paper §4
N1_RPM = 3200.0


@pytest.fixture(scope='module')
def model_and_op():
    model = build_model(load_config(default_config_path()))
    return model, solve_static(model)


def test_mesh_frequency_at_3200_rpm(model_and_op):
    model, _ = model_and_op
    orders = dict(excitation_orders(model))
    f_motor = N1_RPM / 60.0
    f_mesh = orders['gear_mesh mesh'] * f_motor
    assert f_mesh == pytest.approx(14 * 3200 / 60, rel=1e-12)
    assert f_mesh == pytest.approx(746.67, abs=0.01)
    assert abs(f_mesh / 752.0 - 1) < 0.01          # the paper prints 752 Hz
    # the same mesh frequency seen from the axle: z2 × axle rotation frequency
    assert orders['axle 1x'] * f_motor * 63 == pytest.approx(f_mesh, rel=1e-12)


def test_cage_frequencies_paper_formula_and_physical(model_and_op):
    model, _ = model_and_op
    f_axle = N1_RPM / 60.0 * 14 / 63
    bearing = next(b for b in model.bearings if b.name == 'bearing_left')
    # the paper's numbers follow from the bore/outside radii 80/145 mm: f_c = f2·r_i/(r_i + r_o)
    f_cage_paper = f_axle * 80.0 / (80.0 + 145.0)
    assert f_cage_paper == pytest.approx(4.21, abs=0.01)
    assert 17 * f_cage_paper == pytest.approx(72.0, abs=0.5)
    # which is the kinematic formula ½(1 − d/D_p·cos α) with d = r_o − r_i and D_p = r_i + r_o, α = 0
    paper_like = copy.copy(bearing)
    paper_like.roller_diameter, paper_like.pitch_radius, paper_like.contact_angle = 0.065, 0.225 / 2, 0.0
    assert paper_like.cage_ratio() * f_axle == pytest.approx(f_cage_paper, rel=1e-12)
    # the configured geometry (34 mm rollers on a 225 mm pitch circle, 10°) turns the cage faster
    ratio = 0.5 * (1 - 0.034 / 0.225 * math.cos(math.radians(10.0)))
    assert bearing.cage_ratio() == pytest.approx(ratio, rel=1e-12)
    assert bearing.cage_ratio() * f_axle == pytest.approx(5.04, abs=0.01)
    assert bearing.rollers * bearing.cage_ratio() * f_axle == pytest.approx(85.7, abs=0.1)


def _bearing_resonances(model, op):
    out = {}
    for bc in model.bearings:
        if bc.outer_dofs is None:
            continue
        mb = model.M[bc.outer_dofs[1], bc.outer_dofs[1]]
        out[bc.name] = {d: math.sqrt(op.bearing_stiffness[bc.name][i, i] / mb) for d, i in (('y', 1), ('z', 2))}
    return out


def test_bearing_tangent_stiffness_from_roller_loads(model_and_op):
    """k = Σ (10/9)·Q/δ·b bᵀ over the loaded rollers: the tangent the resonance is computed from."""
    model, op = model_and_op
    for bc in model.bearings:
        d = op.q[bc.inner_dofs] - (op.q[bc.outer_dofs] if bc.outer_dofs is not None else 0.0)
        b, offset, _ = bc.geometry(0.0)
        delta = b @ d - offset
        Q = op.bearing_loads[bc.name]
        loaded = delta > 0
        assert np.allclose(Q[loaded], bc.contact_stiffness * delta[loaded] ** LOAD_EXPONENT, rtol=1e-12)
        k = (b[loaded].T * (LOAD_EXPONENT * Q[loaded] / delta[loaded])) @ b[loaded]
        assert np.allclose(k, op.bearing_stiffness[bc.name], rtol=1e-9, atol=1e-9 * np.abs(k).max())


def test_bearing_resonance_order_of_magnitude(model_and_op):
    """The axle boxes resonate on their contact stiffness in the paper's band (within 30 %), not on the suspension."""
    model, op = model_and_op
    for name, w in _bearing_resonances(model, op).items():
        for direction, value in w.items():
            assert abs(value / BEARING_RESONANCE - 1) < 0.3, (name, direction, value)
        k_susp = model.K_supports[model.component_dofs[name][2], model.component_dofs[name][2]]
        assert op.bearing_stiffness[name][2, 2] > 100 * k_susp


def test_bearing_resonance_matches_paper_within_5_percent(model_and_op):
    """Calibrated quantity: ω_bn = √(k̄_zz / m_b) with k̄_zz the mean vertical tangent stiffness of the two axle
    boxes at the static point (the helical mesh loads the left box more, so each box alone is ±10 %)."""
    model, op = model_and_op
    boxes = [b for b in model.bearings if b.outer_dofs is not None]
    k_mean = np.mean([op.bearing_stiffness[b.name][2, 2] for b in boxes])
    m_b = np.mean([model.M[b.outer_dofs[2], b.outer_dofs[2]] for b in boxes])
    # the box mass is tied to k̄_zz by the calibration; the config rounds it to 0.1 kg (< 0.05 %)
    assert abs(math.sqrt(k_mean / m_b) / BEARING_RESONANCE - 1) < 0.001


def test_table1_rotor_modes_in_rad_s_reading(model_and_op):
    """The first five rotor-family modes at Ω = 374 rad/s against Table 1 (rad/s → Hz): modes 1, 2, 4, 5 within
    5 %. Mode 3 (85.94 Hz) is the axle's horizontal bending, which no physical choice of the assumed values
    found brings below 97 Hz or out of Table 1's gap (README, test_table1_gap.py): it is asserted to stay in
    the measured gap, 30–50 % high."""
    model, op = model_and_op
    modes = modal_analysis(model, TABLE1_SPEED, count=5, operating_point=op, family='rotor')
    f = np.array([m.frequency_hz for m in modes])
    err = f / TABLE1_HZ - 1
    assert np.all(np.abs(err[[0, 1, 3, 4]]) < 0.05), np.round(100 * err, 1)
    assert 0.3 < err[2] < 0.5, np.round(100 * err, 1)
    # the third mode is the axle bending in the horizontal (y) plane: shafts hold its strain energy
    third = modes[2]
    axle = model.shafts['axle']
    idx = np.arange(axle.first_dof, axle.first_dof + 6 * len(axle.x))
    ke = np.real(np.conj(third.shape) * (model.M @ third.shape))
    assert third.strain_energy['shafts'] > 0.8 and ke[idx[1::6]].sum() > ke[idx[2::6]].sum()
