"""Exact transfer-matrix method (TMM) for a Timoshenko beam in one plane with lumped bodies and springs,
written for the tests independently of loco_vib.model (no shape functions, no assembly).

State at a section: s = (w, ψ, M, V) — deflection (m), section rotation (rad), bending moment (N·m),
shear force (N). Harmonic motion at ω (rad/s) of a uniform hollow circular beam:

    w' = ψ + V/(κGA),   ψ' = M/(EI),   M' = −V − ρIω²ψ,   V' = −ρAω²w

so a segment of length l maps s(0) to s(l) = expm(B(ω)·l)·s(0) exactly (the field matrix). A rigid body of
mass m and diametral inertia J, or a spring k (N/m) / k_θ (N·m/rad) to ground, at a station makes the jumps
V⁺ − V⁻ = (k − mω²)·w and M⁺ − M⁻ = (k_θ − Jω²)·ψ (the point matrix). Natural frequencies are the roots of
the 2×2 boundary determinant, e.g. free-free: M = V = 0 at both ends, det T[(M, V), (w, ψ)] = 0.
"""
import math

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq


def hollow_section(do, di):
    """(A m², I m⁴) of a hollow circle of outer/inner diameter do/di (m)."""
    return math.pi / 4 * (do ** 2 - di ** 2), math.pi / 64 * (do ** 4 - di ** 4)


def cowper_kappa(do, di, E, G):
    """Cowper (1966) shear coefficient of a hollow circle."""
    nu = E / (2 * G) - 1
    m2 = (di / do) ** 2
    return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


def field_matrix(omega, length, do, di, E, G, rho, shear=True, rotary=True):
    """4×4 exact transfer matrix of a uniform segment at ω (rad/s); shear/rotary False gives Euler-Bernoulli."""
    A, I = hollow_section(do, di)
    flex_shear = 1.0 / (cowper_kappa(do, di, E, G) * G * A) if shear else 0.0
    rot = rho * I * omega ** 2 if rotary else 0.0
    B = np.array([[0.0, 1.0, 0.0, flex_shear],
                  [0.0, 0.0, 1.0 / (E * I), 0.0],
                  [0.0, -rot, 0.0, -1.0],
                  [-rho * A * omega ** 2, 0.0, 0.0, 0.0]])
    return sla.expm(B * length)


def point_matrix(omega, mass=0.0, inertia=0.0, k=0.0, k_rot=0.0):
    """4×4 jump across a station carrying a rigid body (kg, kg·m² diametral) and springs to ground."""
    P = np.eye(4)
    P[3, 0] = k - mass * omega ** 2
    P[2, 1] = k_rot - inertia * omega ** 2
    return P


def beam_transfer(omega, length, stations, section):
    """Transfer matrix from x = 0 to x = ``length`` of a uniform beam with ``stations`` [(x m, point kwargs)]
    (sorted); ``section`` = dict(do, di, E, G, rho[, shear, rotary])."""
    T, x0 = np.eye(4), 0.0
    for x, body in stations:
        T = point_matrix(omega, **body) @ field_matrix(omega, x - x0, **section) @ T
        x0 = x
    return field_matrix(omega, length - x0, **section) @ T


def free_free_frequencies(length, stations, section, f_max, f_min=1.0, samples=3000):
    """Free-free bending natural frequencies (Hz) in (f_min, f_max): sign changes of the boundary
    determinant on a grid, refined with brentq (the determinant is an entire function of ω: no poles)."""
    def det(f):
        S = beam_transfer(2 * math.pi * f, length, stations, section)[2:4, 0:2]
        return np.linalg.det(S / np.abs(S).max())

    grid = np.linspace(f_min, f_max, samples)
    vals = np.array([det(f) for f in grid])
    roots = []
    for k in range(samples - 1):
        if np.sign(vals[k]) != np.sign(vals[k + 1]):
            roots.append(brentq(det, grid[k], grid[k + 1], xtol=1e-10))
    return np.array(roots)
