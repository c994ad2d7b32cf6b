"""The wheelset's bending against an independent reference, and why Table 1's mode 3 (85.94 Hz) is out of reach.

Reference: the exact Timoshenko transfer-matrix method of ``beam_tmm`` (field matrices by matrix exponential,
point matrices for the rigid wheels, gear and axle boxes), itself checked here against closed forms. It
shares nothing with loco_vib.model but the input values (the paper's axle, the config's bodies).

What it establishes (README, "The paper"; docs/table1.md): the paper's axle (2.1 m, 200/65 mm) with its 305 kg wheels bends
freely (free-free, the wheelset on a soft primary suspension) at 118.7 Hz; held rigidly at the axle boxes
(a rotor supported at its bearings) it bends at 77.6 Hz. Table 1's 85.94 Hz is a supported-rotor value; the
default model, whose boxes sit on the primary suspension, has this mode at 125 Hz.
"""
import copy
import math

import numpy as np
import pytest
import scipy.linalg as sla

from loco_vib.analysis.modal import modal_analysis
from loco_vib.analysis.table1_gap import axle_horizontal_bending
from loco_vib.config import default_config_path, load_config, parse_config
from loco_vib.model.assembly import build_model
from loco_vib.model.static import solve_static

from beam_tmm import beam_transfer, free_free_frequencies, hollow_section

TABLE1_MODE3_HZ = 540.0 / (2 * math.pi)        # 85.94 Hz
BOXES = ('bearing_left', 'bearing_right')
PINNED = 1e13                                   # N/m: a rigid support, both in the TMM and the FE


@pytest.fixture(scope='module')
def cfg():
    return load_config(default_config_path())


@pytest.fixture(scope='module')
def wheelset(cfg):
    """The default config's wheelset as lumped rigid bodies on its axle: [(x, name, m, J_diametral)]."""
    axle = cfg.shafts[-1]
    bodies = []
    for c in axle.components:
        if c.name in BOXES:
            bodies.append((c.position, c.name, c.housing_mass, c.housing_inertia))
        else:
            bodies.append((c.position, c.name, c.mass, c.diametral_inertia))
    seg = axle.segments[0]
    assert len(axle.segments) == 1
    mat = cfg.materials[axle.material]
    section = dict(do=seg.outer_diameter, di=seg.inner_diameter, E=mat.youngs_modulus, G=mat.shear_modulus,
                   rho=mat.density)
    return seg.length, sorted(bodies), section


def _stations(bodies, pinned=False):
    st = []
    for x, name, m, J in bodies:
        st.append((x, dict(k=PINNED, inertia=J) if pinned and name in BOXES else dict(mass=m, inertia=J)))
    return st


def test_tmm_reduces_to_closed_forms():
    E, G, rho, L, do, di = 2.1e11, 8.1e10, 7850.0, 2.1, 0.2, 0.065
    A, I = hollow_section(do, di)
    eb = dict(do=do, di=di, E=E, G=G, rho=rho, shear=False, rotary=False)
    c = math.sqrt(E * I / (rho * A))
    # Euler-Bernoulli free-free βL = 4.7300408 and pinned-pinned (π/L)² (pins = stiff springs at the ends)
    f_ff = free_free_frequencies(L, [], eb, f_max=300.0)[0]
    assert f_ff == pytest.approx(4.7300408 ** 2 / (2 * math.pi * L ** 2) * c, rel=1e-6)
    pins = [(0.0, dict(k=PINNED)), (L, dict(k=PINNED))]
    f_pp = free_free_frequencies(L, pins, eb, f_max=150.0)[0]
    assert f_pp == pytest.approx(math.pi / (2 * L ** 2) * c, rel=1e-5)
    # a heavy body at mid-span of a nearly massless pinned beam: √(48EI/(mL³))
    light = dict(eb, rho=1e-6)
    f_m = free_free_frequencies(L, [pins[0], (L / 2, dict(mass=500.0)), pins[1]], light, f_max=150.0)[0]
    assert f_m == pytest.approx(math.sqrt(48 * E * I / (500.0 * L ** 3)) / (2 * math.pi), rel=1e-5)
    # the point matrix's rotary inertia: a free-free beam with a body of inertia J at each end is lower
    f_j = free_free_frequencies(L, [(0.0, dict(inertia=5.0)), (L, dict(inertia=5.0))], eb, f_max=300.0)[0]
    assert f_j < 0.9 * f_ff
    # boundary determinant: the root is a root (the state found satisfies M = V = 0 at the far end)
    T = beam_transfer(2 * math.pi * f_ff, L, [], eb)
    s0 = sla.null_space(T[2:4, 0:2] / np.abs(T[2:4, 0:2]).max(), rcond=1e-6)
    assert s0.shape[1] == 1


def _wheelset_model(length, bodies, section, elements=24):
    """The FE model of the wheelset alone: the axle with the same bodies as rigid disks, no contacts."""
    comps = [{'type': 'disk', 'name': name, 'position': x, 'mass': m, 'polar_inertia': J, 'diametral_inertia': J}
             for x, name, m, J in bodies]
    return build_model(parse_config({
        'materials': {'steel': {'youngs_modulus': section['E'], 'shear_modulus': section['G'],
                                'density': section['rho']}},
        'shafts': [{'name': 'axle', 'material': 'steel', 'components': comps,
                    'segments': [{'length': length, 'outer_diameter': section['do'],
                                  'inner_diameter': section['di'], 'elements': elements}]}]}))


def _plane_frequencies(model, extra_k=None):
    """Undamped frequencies (Hz) of the x-y plane (u_y, θ_z) at rest; ``extra_k`` {dof: N/m} adds springs."""
    K = model.K.copy()
    for d, k in (extra_k or {}).items():
        K[d, d] += k
    base = np.arange(0, model.ndof, 6)
    idx = np.sort(np.concatenate([base + 1, base + 5]))
    w2 = sla.eigh(K[np.ix_(idx, idx)], model.M[np.ix_(idx, idx)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)


def test_free_wheelset_bending_fe_matches_tmm(wheelset):
    length, bodies, section = wheelset
    ref = free_free_frequencies(length, _stations(bodies), section, f_max=320.0)
    assert len(ref) == 2 and ref[0] == pytest.approx(118.7, abs=0.1)
    fe = _plane_frequencies(_wheelset_model(length, bodies, section))
    fe = fe[fe > 1.0][:2]                      # the plane's two rigid modes (translation, yaw) left out
    assert np.all(np.abs(fe / ref - 1) < 0.003), (fe, ref)


def test_wheelset_pinned_at_the_boxes_fe_matches_tmm(wheelset):
    length, bodies, section = wheelset
    ref = free_free_frequencies(length, _stations(bodies, pinned=True), section, f_max=250.0)
    assert ref[0] == pytest.approx(77.6, abs=0.1)
    model = _wheelset_model(length, bodies, section)
    pins = {model.component_dofs[b][1]: PINNED for b in BOXES}
    fe = _plane_frequencies(model, pins)
    assert np.all(np.abs(fe[:2] / ref[:2] - 1) < 0.003), (fe[:2], ref)
    # Table 1's mode 3 lies between the supported (pinned) and the free wheelset, far from the free one
    free = free_free_frequencies(length, _stations(bodies), section, f_max=150.0)[0]
    assert ref[0] < TABLE1_MODE3_HZ < free and free / TABLE1_MODE3_HZ - 1 > 0.35


def _horizontal_bending(model, op):
    """The axle's first horizontal bending at Table 1's speed, picked by the package's own rule (its u_y shape
    against a free-free first bending), the rule the Table 1 gap search uses."""
    return axle_horizontal_bending(model, modal_analysis(model, 374.0, count=16, operating_point=op))


def _variant(cfg, longitudinal=None, free=False, creep=True):
    c = copy.deepcopy(cfg)
    for name in BOXES:
        box = c.component(name)[1]
        if free:                      # the primary suspension nearly gone (a little keeps the statics regular)
            box.support_stiffness = [1e4, 1e4, box.support_stiffness[2]]
            box.support_rotational_stiffness = 1e4
        if longitudinal is not None:
            box.support_stiffness = [box.support_stiffness[0], longitudinal, box.support_stiffness[2]]
    if free or not creep:
        c.wheel_rail.creep_longitudinal = c.wheel_rail.creep_lateral = 0.0
    model = build_model(c)
    return model, solve_static(model)


def test_full_model_horizontal_bending_free_suspended_and_held(cfg, wheelset):
    """The full model (pinion shaft, mesh, bearing contacts, gyroscopics at 374 rad/s) against the TMM: free
    wheelset within 2 % of the rigid-body-wheelset TMM; on the default suspension it is higher still (125 Hz,
    Table 1 mode 3 + 46 %); with the boxes held rigidly along the track (1e10 N/m, a supported rotor) it
    falls to Table 1's 85.94 Hz within 5 %, and within 1 % at 1 GN/m without creep (the paper's modal problem,
    eq 26, has no external forces)."""
    length, bodies, section = wheelset
    tmm_free = free_free_frequencies(length, _stations(bodies), section, f_max=150.0)[0]
    free = _horizontal_bending(*_variant(cfg, free=True))
    assert abs(free.frequency_hz / tmm_free - 1) < 0.02, free.frequency_hz
    suspended = _horizontal_bending(*_variant(cfg))
    assert suspended.frequency_hz > tmm_free and suspended.frequency_hz / TABLE1_MODE3_HZ - 1 > 0.4
    held = _horizontal_bending(*_variant(cfg, longitudinal=1e10))
    assert abs(held.frequency_hz / TABLE1_MODE3_HZ - 1) < 0.05, held.frequency_hz
    paper_like = _horizontal_bending(*_variant(cfg, longitudinal=1e9, creep=False))
    assert abs(paper_like.frequency_hz / TABLE1_MODE3_HZ - 1) < 0.01, paper_like.frequency_hz
