"""Timoshenko shaft element against closed forms and an independent exact solution.

References computed here, independently of loco_vib:
* pinned-pinned: the exact Timoshenko frequency equation for k = nπ/L (Timoshenko 1921),
      ρ²I/(κG)·ω⁴ − (ρA + ρIk²(1 + E/(κG)))·ω² + EIk⁴ = 0;
* free-free: the exact Timoshenko beam ODE y' = B(ω) y, y = (w, ψ, M, V), integrated exactly by a
  matrix exponential (transfer matrix); the roots of det T_MV,wψ(ω) = 0 found with brentq;
* rod axial f = n/(2L)·√(E/ρ) and torsion f = n/(2L)·√(G/ρ) (free-free);
* Przemieniecki's closed-form Timoshenko stiffness matrix (1968, §5.6).
"""
import functools
import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from loco_vib.config import parse_config
from loco_vib.model.assembly import build_model
from loco_vib.model.shaft import timoshenko_element

import beam_tmm
from paper_shaft import DI, DO, GS, RHO, E, L, assemble_shaft


def section(do=DO, di=DI):
    return beam_tmm.hollow_section(do, di)


def cowper_kappa(do=DO, di=DI):
    """Cowper (1966) shear coefficient of a hollow circle, written out independently (beam_tmm)."""
    return beam_tmm.cowper_kappa(do, di, E, GS)


def minimal_config(elements, length=L, do=DO, di=DI):
    return parse_config({
        'materials': {'steel': {'youngs_modulus': E, 'shear_modulus': GS, 'density': RHO}},
        'shafts': [{'name': 'axle', 'material': 'steel',
                    'segments': [{'length': length, 'outer_diameter': do, 'inner_diameter': di,
                                  'elements': elements}]}]})


def field_dofs(ndof, kind):
    base = np.arange(0, ndof, 6)
    return {'axial': base, 'torsion': base + 3,
            'xy': np.sort(np.concatenate([base + 1, base + 5]))}[kind]


def sub_frequencies(M, K, dofs):
    """Undamped natural frequencies (Hz) of the sub-problem on ``dofs``, ascending."""
    w2 = sla.eigh(K[np.ix_(dofs, dofs)], M[np.ix_(dofs, dofs)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)


def pinned_pinned_exact(n, length=L):
    """Lower (bending) root of the Timoshenko frequency equation, Hz."""
    A, I = section()
    kG = cowper_kappa() * GS
    k = n * math.pi / length
    a = RHO ** 2 * I / kG
    b = -(RHO * A + RHO * I * k ** 2 * (1 + E / kG))
    c = E * I * k ** 4
    w2 = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(w2) / (2 * math.pi)


def _transfer(omega, length=L):
    return beam_tmm.field_matrix(omega, length, DO, DI, E, GS, RHO)


@functools.lru_cache(maxsize=None)
def free_free_exact(count, length=L):
    """First ``count`` free-free bending frequencies (Hz) of the exact Timoshenko beam."""
    A, I = section()

    def det(f):
        T = _transfer(2 * math.pi * f, length)
        S = T[2:4, 0:2]
        # scale keeps the determinant O(1) over the scan
        return np.linalg.det(S / np.abs(S).max())

    f_eb = [b ** 2 / (2 * math.pi * length ** 2) * math.sqrt(E * I / (RHO * A)) for b in (4.7300, 7.8532, 10.9956)]
    grid = np.linspace(0.3 * f_eb[0], 1.2 * f_eb[min(count, 3) - 1], 1500)
    vals = np.array([det(f) for f in grid])
    roots = [brentq(det, grid[k], grid[k + 1], xtol=1e-10) for k in range(len(grid) - 1)
             if np.sign(vals[k]) != np.sign(vals[k + 1])]
    roots = np.array(roots[:count])
    roots.flags.writeable = False
    return roots


def test_independent_references_are_consistent():
    # the transfer-matrix solver reproduces the pinned-pinned closed form (M = w = 0 at both ends)
    def det_pinned(f):
        T = _transfer(2 * math.pi * f)
        S = T[np.ix_([0, 2], [1, 3])]
        return np.linalg.det(S / np.abs(S).max())
    f1 = pinned_pinned_exact(1)
    root = brentq(det_pinned, 0.9 * f1, 1.1 * f1, xtol=1e-10)
    assert root == pytest.approx(f1, rel=1e-7)
    # a slender beam tends to Euler-Bernoulli βL = 4.730, 7.853
    A, I = section()
    ff = free_free_exact(2, length=40.0)
    eb = np.array([4.7300408, 7.8532046]) ** 2 / (2 * math.pi * 40.0 ** 2) * math.sqrt(E * I / (RHO * A))
    assert np.allclose(ff, eb, rtol=2e-3)


@pytest.fixture(scope='module')
def free_free_20():
    model = build_model(minimal_config(20))
    return model.M, model.K, model.G


def test_matrices_symmetric_and_gyroscopic_skew(free_free_20):
    M, K, G = free_free_20
    assert np.allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())
    assert np.abs(G).max() > 0
    assert np.allclose(G, -G.T, rtol=0, atol=1e-12 * np.abs(G).max())
    assert np.all(np.linalg.eigvalsh(M) > 0)
    assert np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()


def test_exactly_six_rigid_body_modes(free_free_20):
    M, K, _ = free_free_20
    w2 = sla.eigh(K, M, eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    first_flexible = free_free_exact(1)[0]
    rigid = np.sum(f < 1e-3 * first_flexible)
    assert rigid == 6
    assert f[6] > 0.9 * first_flexible


def test_free_free_bending_matches_exact_timoshenko(free_free_20):
    M, K, _ = free_free_20
    fe = sub_frequencies(M, K, field_dofs(M.shape[0], 'xy'))
    fe = fe[fe > 1.0][:3]                    # drop the two rigid modes of the plane
    ref = free_free_exact(3)
    assert np.all(np.abs(fe / ref - 1) < 0.005), (fe, ref)
    # shear and rotary inertia matter for this stubby shaft: Euler-Bernoulli would be off by > 0.5 %
    A, I = section()
    eb = 4.7300408 ** 2 / (2 * math.pi * L ** 2) * math.sqrt(E * I / (RHO * A))
    assert eb / ref[0] - 1 > 0.01


def test_rod_axial_and_torsion_free_free(free_free_20):
    M, K, _ = free_free_20
    n = M.shape[0]
    for kind, modulus in (('axial', E), ('torsion', GS)):
        fe = sub_frequencies(M, K, field_dofs(n, kind))[1:4]
        ref = np.arange(1, 4) / (2 * L) * math.sqrt(modulus / RHO)
        # linear elements with consistent mass: error ≈ (nπ/N)²/24, so 0.5 % holds for n = 1, 2 at N = 20
        assert np.all(np.abs(fe[:2] / ref[:2] - 1) < 0.005), (kind, fe, ref)
        assert abs(fe[2] / ref[2] - 1) < 0.01
        expected_error = (np.arange(1, 4) * math.pi / 20) ** 2 / 24
        assert np.allclose(fe / ref - 1, expected_error, rtol=0.05)


def pinned_pinned_frequencies(elements):
    """x-y plane bending of a pinned-pinned shaft assembled from timoshenko_element directly."""
    M, K = assemble_shaft(elements)
    n = M.shape[0]
    # pinned: u_y = u_z = 0 at both ends; axial and torsion held at the left end
    fixed = {1, 2, 0, 3, n - 6 + 1, n - 6 + 2}
    free = np.array([d for d in range(n) if d not in fixed])
    w2 = sla.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    # bending modes come in pairs (x-y and x-z planes); take the x-y ones by the plane sub-problem
    xy = [i for i, d in enumerate(free) if d % 6 in (1, 5)]
    w2 = sla.eigh(K[np.ix_(free[xy], free[xy])], M[np.ix_(free[xy], free[xy])], eigvals_only=True)
    return np.sqrt(w2) / (2 * np.pi), f


def test_pinned_pinned_matches_timoshenko_equation():
    fxy, f_all = pinned_pinned_frequencies(20)
    ref = np.array([pinned_pinned_exact(n) for n in (1, 2, 3)])
    assert np.all(np.abs(fxy[:3] / ref - 1) < 0.005), (fxy[:3], ref)
    # the full 3-D problem has each bending frequency twice (both planes, axisymmetric shaft)
    for r in ref[:2]:
        assert np.sum(np.abs(f_all / r - 1) < 0.005) == 2


def test_convergence_under_refinement():
    ref_pp = np.array([pinned_pinned_exact(n) for n in (1, 2, 3)])
    ref_ff = free_free_exact(3)
    err_pp, err_ff = [], []
    for ne in (4, 8, 16, 32):
        err_pp.append(np.abs(pinned_pinned_frequencies(ne)[0][:3] / ref_pp - 1).max())
        model = build_model(minimal_config(ne))
        fe = sub_frequencies(model.M, model.K, field_dofs(model.ndof, 'xy'))
        err_ff.append(np.abs(fe[fe > 1.0][:3] / ref_ff - 1).max())
    assert all(b < a for a, b in zip(err_pp, err_pp[1:])), err_pp
    assert all(b < a for a, b in zip(err_ff, err_ff[1:])), err_ff
    assert err_pp[-1] < 1e-3 and err_ff[-1] < 1e-3
    # for this stubby shaft (Φ grows as 1/h²) the rate is O(h²): halving h gains about ×4
    assert err_pp[2] / err_pp[3] > 3.5 and err_ff[2] / err_ff[3] > 3.5


def test_slender_shaft_converges_at_fourth_order():
    """In the Euler-Bernoulli limit (L/D = 200) the cubic element converges as h⁴ (×16 per halving)."""
    errs = []
    for ne in (4, 8, 16):
        model = build_model(minimal_config(ne, length=40.0))
        fe = sub_frequencies(model.M, model.K, field_dofs(model.ndof, 'xy'))
        errs.append(abs(fe[fe > 0.01][0] / free_free_exact(1, length=40.0)[0] - 1))
    assert errs[0] / errs[1] > 12 and errs[1] / errs[2] > 12, errs


def przemieniecki_bending(length, kappa):
    """Closed-form 4×4 Timoshenko bending stiffness (v1, θ1, v2, θ2), written out independently."""
    A, I = section()
    phi = 12 * E * I / (kappa * GS * A * length ** 2)
    c = E * I / ((1 + phi) * length ** 3)
    Ll = length
    return c * np.array([[12, 6 * Ll, -12, 6 * Ll],
                         [6 * Ll, (4 + phi) * Ll ** 2, -6 * Ll, (2 - phi) * Ll ** 2],
                         [-12, -6 * Ll, 12, -6 * Ll],
                         [6 * Ll, (2 - phi) * Ll ** 2, -6 * Ll, (4 + phi) * Ll ** 2]])


@pytest.mark.parametrize('length', [0.05, 0.3, 2.1])
def test_element_stiffness_is_przemieniecki(length):
    _, Ke, _ = timoshenko_element(length, DO, DI, E, GS, RHO)
    ref = przemieniecki_bending(length, cowper_kappa())
    xy = [1, 5, 7, 11]
    assert np.allclose(Ke[np.ix_(xy, xy)], ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    # the x-z plane carries (u_z, −θ_y): same matrix up to the rotation sign
    xz = [2, 4, 8, 10]
    S = np.diag([1.0, -1.0, 1.0, -1.0])
    assert np.allclose(Ke[np.ix_(xz, xz)], S @ ref @ S, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    A, I = section()
    assert Ke[0, 0] == pytest.approx(E * A / length, rel=1e-12)
    assert Ke[3, 3] == pytest.approx(GS * 2 * I / length, rel=1e-12)
    # no coupling between the fields in K
    assert Ke[np.ix_(xy, xz)] == pytest.approx(np.zeros((4, 4)), abs=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize('length', [0.05, 0.3])
def test_element_mass_is_friswell_closed_form(length):
    """Translational + rotary mass of the Timoshenko element, Friswell et al. (2010) eq. 5.x, with Φ."""
    Me, _, _ = timoshenko_element(length, DO, DI, E, GS, RHO)
    A, I = section()
    P = 12 * E * I / (cowper_kappa() * GS * A * length ** 2)
    Ll = length
    m1, m2 = 312 + 588 * P + 280 * P ** 2, (44 + 77 * P + 35 * P ** 2) * Ll
    m3, m4 = 108 + 252 * P + 140 * P ** 2, -(26 + 63 * P + 35 * P ** 2) * Ll
    m5, m6 = (8 + 14 * P + 7 * P ** 2) * Ll ** 2, -(6 + 14 * P + 7 * P ** 2) * Ll ** 2
    MT = RHO * A * Ll / (840 * (1 + P) ** 2) * np.array([[m1, m2, m3, m4], [m2, m5, -m4, m6],
                                                         [m3, -m4, m1, -m2], [m4, m6, -m2, m5]])
    m7, m8 = 36, (3 - 15 * P) * Ll
    m9, m10 = (4 + 5 * P + 10 * P ** 2) * Ll ** 2, (-1 - 5 * P + 5 * P ** 2) * Ll ** 2
    MR = RHO * I / (30 * (1 + P) ** 2 * Ll) * np.array([[m7, m8, -m7, m8], [m8, m9, -m8, m10],
                                                        [-m7, -m8, m7, -m8], [m8, m10, -m8, m9]])
    xy = [1, 5, 7, 11]
    assert np.allclose(Me[np.ix_(xy, xy)], MT + MR, rtol=1e-10, atol=1e-12 * np.abs(MT).max())


def test_element_mass_total_and_rotary_inertia():
    le = 0.3
    Me, _, Ge = timoshenko_element(le, DO, DI, E, GS, RHO)
    A, I = section()
    m = RHO * A * le
    for d in (0, 1, 2):                     # rigid translation: kinetic mass = element mass
        t = np.zeros(12)
        t[[d, d + 6]] = 1.0
        assert t @ Me @ t == pytest.approx(m, rel=1e-12)
    t = np.zeros(12)
    t[[3, 9]] = 1.0                         # rigid spin: polar inertia ρ J l
    assert t @ Me @ t == pytest.approx(RHO * 2 * I * le, rel=1e-12)
    # gyroscopic: rigid rotations about y and z couple through ρJl (per unit spin)
    # (a rigid rotation about z is u_y = x, θ_z = 1; about y it is u_z = −x, θ_y = 1)
    ry, rz = np.zeros(12), np.zeros(12)
    ry[[4, 10]] = 1.0
    ry[8] = -le
    rz[[5, 11]] = 1.0
    rz[7] = le
    assert abs(ry @ Ge @ rz) == pytest.approx(RHO * 2 * I * le, rel=1e-9)
