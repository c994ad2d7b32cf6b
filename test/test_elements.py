"""The model's elements (loco_vib/model/elements.py and the contact elements) against closed forms, and
the assembled default model against totals computed straight from the machine file.

References: the rigid-disk and gyroscopic matrices written out, the damping and creep forces of their
defining velocities (relative ring velocity, Kalker's creepages), Newton's third law and finite
differences for the bearing element's law, and the masses, inertias and rigid-body forces that the
config implies without any of the model's code.
"""
import copy
import math

import numpy as np
import pytest

from loco_vib.config import default_config_path, load_config
from loco_vib.model.assembly import build_model
from loco_vib.model.elements import (DiskElement, HousingElement, ShaftElement, SuspensionElement,
                                     TorsionalInertiaElement)
from loco_vib.model.static import solve_static


@pytest.fixture(scope='module')
def cfg():
    return load_config(default_config_path())


@pytest.fixture(scope='module')
def model(cfg):
    return build_model(cfg)


# --- single elements ------------------------------------------------------------------------------

def test_disk_element_mass_and_gyroscopic_couple():
    el = DiskElement('d', np.arange(6), 30.0, 1.2, 0.7, -0.25)
    assert np.array_equal(el.M(), np.diag([30.0, 30.0, 30.0, 1.2, 0.7, 0.7]))
    # I_d θ̈_y + Ω_s I_p θ̇_z = M_y, I_d θ̈_z − Ω_s I_p θ̇_y = M_z with the shaft at Ω_s = ratio·Ω
    v = np.array([0.0, 0.0, 0.0, 0.0, 0.3, -0.8])
    assert el.G() @ v == pytest.approx([0, 0, 0, 0, -0.25 * 1.2 * -0.8, 0.25 * 1.2 * 0.3])


def test_torsional_inertia_housing_and_suspension_elements():
    assert np.array_equal(TorsionalInertiaElement('rotor', np.array([3]), 5.2).M(), [[5.2]])
    assert np.array_equal(HousingElement('box', np.arange(6), 128.0, 2.5).M(), np.diag([128.0] * 3 + [2.5] * 3))
    s = SuspensionElement('box', np.arange(6), (1e6, 2e6, 3e6), (10.0, 20.0, 30.0), 4e5)
    assert s.support and not HousingElement('b', np.arange(6), 1.0, 1.0).support
    # a housing displaced by u feels −K u from the ground: springs per axis, rotational springs on θ
    u = np.array([1e-3, 2e-3, 3e-3, 1e-4, 2e-4, 3e-4])
    assert s.K() @ u == pytest.approx([1e3, 4e3, 9e3, 40.0, 80.0, 120.0])
    assert s.C() @ np.ones(6) == pytest.approx([10.0, 20.0, 30.0, 0, 0, 0])


def test_shaft_element_mass_is_the_segment_mass_and_spin_scales_g():
    el = ShaftElement(np.arange(12), 0.3, 0.2, 0.065, 2.1e11, 8.1e10, 7850.0, -0.222)
    mass = 7850.0 * math.pi / 4 * (0.2 ** 2 - 0.065 ** 2) * 0.3
    ez = np.zeros(12)
    ez[[2, 8]] = 1.0
    assert ez @ el.M() @ ez == pytest.approx(mass, rel=1e-12)
    assert np.allclose(el.K() @ ez, 0.0, atol=1e-3)              # rigid translation: no elastic force
    G1 = ShaftElement(np.arange(12), 0.3, 0.2, 0.065, 2.1e11, 8.1e10, 7850.0, 1.0).G()
    assert np.allclose(el.G(), -0.222 * G1, rtol=1e-14, atol=0)
    assert np.allclose(el.G(), -el.G().T)


def test_bearing_element_damps_the_relative_ring_velocity(model):
    for bc in model.bearings:
        rng = np.random.default_rng(5)
        v = rng.standard_normal(len(bc.dofs))
        rel = v[:3] - (v[6:9] if bc.outer_dofs is not None else 0.0)
        f = -bc.C() @ v
        assert f[:3] == pytest.approx(-bc.contact_damping * rel, rel=1e-12)
        if bc.outer_dofs is not None:
            assert f[6:9] == pytest.approx(bc.contact_damping * rel, rel=1e-12)
        assert np.all(f[3:6] == 0.0)


def test_bearing_element_law_is_action_reaction_with_a_consistent_tangent(model):
    op = solve_static(model)
    rng = np.random.default_rng(11)
    for bc in model.bearings:
        q = op.q + 2e-6 * rng.standard_normal(model.ndof)
        f, Kt, Q, kb = bc.nodal_force_and_tangent(q, 0.37)
        assert np.any(Q > 0)
        if bc.outer_dofs is not None:
            assert np.array_equal(f[6:], -f[:6])                      # the housing gets the opposite
            d = q[bc.inner_dofs] - q[bc.outer_dofs]
        else:
            assert len(f) == 6                                        # outer ring on the ground
            d = q[bc.inner_dofs]
        fb, kb2, _ = bc.force_and_tangent(d, 0.37)
        assert np.array_equal(f[:6], fb) and np.array_equal(kb, kb2)
        # the tangent is −∂f/∂q over the element's DOFs (central differences)
        h = 1e-10
        for j in (0, 1, 2, 4) + ((8, 11) if bc.outer_dofs is not None else ()):
            dq = np.zeros(model.ndof)
            dq[bc.dofs[j]] = h
            fp = bc.nodal_force_and_tangent(q + dq, 0.37)[0]
            fm = bc.nodal_force_and_tangent(q - dq, 0.37)[0]
            assert -(fp - fm) / (2 * h) == pytest.approx(Kt[:, j], rel=1e-4, abs=1e-6 * np.abs(Kt).max())


def test_wheel_rail_element_creep_damping_is_kalkers(cfg, model):
    wr_cfg = cfg.wheel_rail
    for wr in model.wheel_rail:
        v = np.array([0.3, -0.7, 0.2, 0.05, 0.0, 0.0])
        creepage_long = v[1] + wr.radius * v[3]                    # u̇_y + R θ̇_x
        power = v @ wr.C_creep_unit() @ v
        assert power == pytest.approx(wr_cfg.creep_longitudinal * creepage_long ** 2
                                      + wr_cfg.creep_lateral * v[0] ** 2, rel=1e-12)
        assert wr.C() @ v == pytest.approx([0, 0, wr_cfg.contact_damping * 0.2, 0, 0, 0])


def test_mesh_element_is_its_line_of_action(model):
    mesh = model.meshes[0]
    q = np.random.default_rng(2).standard_normal(model.ndof) * 1e-6
    qe = q[mesh.dofs]
    assert mesh.K() @ qe == pytest.approx(mesh.stiffness.mean * float(mesh.A @ q) * mesh.A[mesh.dofs], rel=1e-12)
    assert mesh.C() @ qe == pytest.approx(mesh.damping * float(mesh.A @ q) * mesh.A[mesh.dofs], rel=1e-12)
    assert np.count_nonzero(mesh.A) == np.count_nonzero(mesh.A[mesh.dofs])   # A lives on the two gear nodes
    # the element's law: −k_mean·δ in mesh, zero force inside the backlash
    assert mesh.force(1e-5, 0.0, variation=False) == pytest.approx(-mesh.stiffness.mean * 1e-5)
    if mesh.backlash > 0:
        assert mesh.force(-0.5 * mesh.backlash, 0.0, variation=False) == 0.0


# --- the assembled model against the machine file --------------------------------------------------

def _gear_blank_mass(gear, bore_diameter, density):
    ri, ro = bore_diameter / 2, gear.pitch_radius
    if ri < ro:
        return density * math.pi * (ro ** 2 - ri ** 2) * gear.face_width
    return 0.5 * density * math.pi * ((ro + gear.module) ** 2 - ro ** 2) * gear.face_width


def test_total_mass_of_the_assembly_is_the_machine_files(cfg, model):
    expected = 0.0
    for shaft in cfg.shafts:
        for seg in shaft.segments:
            rho = cfg.materials[seg.material or shaft.material].density
            expected += rho * math.pi / 4 * (seg.outer_diameter ** 2 - seg.inner_diameter ** 2) * seg.length
        for c in shaft.components:
            if c.kind == 'bearing':
                expected += c.housing_mass
            elif c.kind == 'gear' and c.mass == 0.0:
                x0 = 0.0
                for seg in shaft.segments:            # the segment under the gear gives its bore
                    if x0 <= c.position <= x0 + seg.length:
                        bore = seg.outer_diameter
                        break
                    x0 += seg.length
                expected += _gear_blank_mass(c, bore, cfg.materials[shaft.material].density)
            elif c.kind != 'torsional_inertia':
                expected += c.mass
    for axis in (0, 1, 2):
        r = np.zeros(model.ndof)
        r[axis::6] = 1.0
        assert r @ model.M @ r == pytest.approx(expected, rel=1e-12)


def test_polar_inertia_of_each_shaft_is_the_machine_files(cfg, model):
    for shaft in cfg.shafts:
        sn = model.shafts[shaft.name]
        r = np.zeros(model.ndof)
        r[sn.first_dof + 3:sn.first_dof + 6 * len(sn.x):6] = 1.0      # rigid twist of this shaft
        expected = sum(cfg.materials[seg.material or shaft.material].density * math.pi / 32
                       * (seg.outer_diameter ** 4 - seg.inner_diameter ** 4) * seg.length for seg in shaft.segments)
        expected += sum(c.polar_inertia for c in shaft.components if c.kind not in ('bearing', 'gear')
                        or (c.kind == 'gear' and c.mass > 0))
        gears = [c for c in shaft.components if c.kind == 'gear' and c.mass == 0.0]
        # a gear blank's polar inertia is its own (rigid_body.gear_blank_properties); take it from the element
        expected += sum(e.polar_inertia for e in model.elements if isinstance(e, DiskElement)
                        and e.name in {g.name for g in gears})
        assert r @ model.M @ r == pytest.approx(expected, rel=1e-12)


def test_rigid_translation_loads_only_the_suspension(cfg, model):
    for axis in (0, 1, 2):
        r = np.zeros(model.ndof)
        r[axis::6] = 1.0
        f = model.K @ r
        assert np.allclose((model.K - model.K_supports) @ r, 0.0, atol=1e-6 * np.abs(model.K).max())
        boxes = [c for s in cfg.shafts for c in s.components if c.kind == 'bearing' and c.housing_mass > 0]
        assert f.sum() == pytest.approx(sum(c.support_stiffness[axis] for c in boxes), rel=1e-12)


def test_matrices_have_their_symmetries_and_the_elements_cover_the_model(model):
    for A in (model.M, model.K, model.K_supports, model.C_fixed, model.C_creep_unit):
        assert np.array_equal(A, A.T)
    assert np.array_equal(model.G, -model.G.T)
    kinds = {type(e).__name__ for e in model.elements}
    assert kinds == {'ShaftElement', 'DiskElement', 'TorsionalInertiaElement', 'HousingElement', 'SuspensionElement'}
    n_elements = sum(len(sn.x) - 1 for sn in model.shafts.values())
    assert sum(isinstance(e, ShaftElement) for e in model.elements) == n_elements


def test_a_gear_without_a_given_mass_gets_its_blank(cfg):
    c = copy.deepcopy(cfg)
    _, pinion = c.component('pinion')
    assert pinion.mass == 0.0
    model = build_model(c)
    el = next(e for e in model.elements if getattr(e, 'name', '') == 'pinion')
    shaft = c.shafts[0]
    assert el.mass == pytest.approx(_gear_blank_mass(pinion, shaft.segments[2].outer_diameter,
                                                     c.materials[shaft.material].density), rel=1e-12)
