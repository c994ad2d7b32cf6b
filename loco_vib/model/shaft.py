"""Timoshenko shaft element: 2 nodes × 6 DOF (u_x, u_y, u_z, θ_x, θ_y, θ_z), shaft along x.

Bending uses the shear-modified Hermite shape functions of Nelson (1980) / Friswell et al.
(Dynamics of Rotating Machines, 2010, §5.4): Φ = 12EI/(κGAl²). Plane x-y carries (u_y, θ_z) with
θ_z the cross-section rotation; plane x-z carries (u_z, θ_y) with −θ_y playing the role of θ_z.
Axial and torsion use linear shape functions. Mass (translational + rotary) and gyroscopic
matrices are integrated exactly from the shape functions (Gauss-Legendre, 6 points ≥ degree 10).
"""
import math

import numpy as np

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)


def hollow_section(outer_diameter, inner_diameter):
    """Area A (m²), second moment I (m⁴) and polar moment J = 2I (m⁴) of a hollow circle."""
    ro, ri = outer_diameter / 2.0, inner_diameter / 2.0
    area = math.pi * (ro ** 2 - ri ** 2)
    inertia = math.pi / 4.0 * (ro ** 4 - ri ** 4)
    return area, inertia, 2.0 * inertia


def shear_coefficient(outer_diameter, inner_diameter, poisson):
    """Timoshenko shear coefficient κ of a hollow circular section (Cowper 1966)."""
    m = inner_diameter / outer_diameter
    m2 = m * m
    return 6.0 * (1 + poisson) * (1 + m2) ** 2 / ((7 + 6 * poisson) * (1 + m2) ** 2 + (20 + 12 * poisson) * m2)


def _bending_shapes(xi, length, phi):
    """Rows N_v (displacement) and N_θ (rotation) and their x-derivatives for DOFs (v1, θ1, v2, θ2)."""
    L, c = length, 1.0 / (1.0 + phi)
    nv = c * np.array([1 - 3 * xi ** 2 + 2 * xi ** 3 + phi * (1 - xi),
                       L * (xi - 2 * xi ** 2 + xi ** 3 + phi * (xi - xi ** 2) / 2),
                       3 * xi ** 2 - 2 * xi ** 3 + phi * xi,
                       L * (-xi ** 2 + xi ** 3 + phi * (-xi + xi ** 2) / 2)])
    dnv = c / L * np.array([-6 * xi + 6 * xi ** 2 - phi,
                            L * (1 - 4 * xi + 3 * xi ** 2 + phi * (1 - 2 * xi) / 2),
                            6 * xi - 6 * xi ** 2 + phi,
                            L * (-2 * xi + 3 * xi ** 2 + phi * (-1 + 2 * xi) / 2)])
    nt = c * np.array([6 * (xi ** 2 - xi) / L, 1 - 4 * xi + 3 * xi ** 2 + phi * (1 - xi),
                       6 * (xi - xi ** 2) / L, -2 * xi + 3 * xi ** 2 + phi * xi])
    dnt = c / L * np.array([6 * (2 * xi - 1) / L, -4 + 6 * xi - phi, 6 * (1 - 2 * xi) / L, -2 + 6 * xi + phi])
    return nv, dnv, nt, dnt


# Element DOF indices of each field: plane x-y uses (u_y, θ_z), plane x-z uses (u_z, −θ_y).
_XY = np.array([1, 5, 7, 11])
_XZ = np.array([2, 4, 8, 10])
_XZ_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


def _scatter(row4, idx, sign=None):
    row = np.zeros(12)
    row[idx] = row4 if sign is None else row4 * sign
    return row


def timoshenko_element(length, outer_diameter, inner_diameter, youngs_modulus, shear_modulus, density):
    """Element matrices (M, K, G), each 12×12, for a hollow circular Timoshenko shaft element.

    Units: length/diameters m, moduli Pa, density kg/m³. G is the gyroscopic matrix per unit spin
    speed (N·m·s per rad, multiply by Ω in rad/s): M q̈ + Ω G q̇ + K q = f.
    """
    L, E, Gs, rho = length, youngs_modulus, shear_modulus, density
    A, I, J = hollow_section(outer_diameter, inner_diameter)
    nu = E / (2 * Gs) - 1.0
    kappa = shear_coefficient(outer_diameter, inner_diameter, nu)
    phi = 12 * E * I / (kappa * Gs * A * L ** 2)

    M = np.zeros((12, 12))
    K = np.zeros((12, 12))
    G = np.zeros((12, 12))
    for xg, wg in zip(_GAUSS_X, _GAUSS_W):
        xi = 0.5 * (xg + 1.0)
        w = 0.5 * wg * L
        nv, dnv, nt, dnt = _bending_shapes(xi, L, phi)
        # plane x-y: displacement u_y, rotation θ_z
        Vy, Ty = _scatter(nv, _XY), _scatter(nt, _XY)
        dVy, dTy = _scatter(dnv, _XY), _scatter(dnt, _XY)
        # plane x-z: displacement u_z, rotation −θ_y
        Vz, Tz = _scatter(nv, _XZ, _XZ_SIGN), _scatter(nt, _XZ, _XZ_SIGN)
        dVz, dTz = _scatter(dnv, _XZ, _XZ_SIGN), _scatter(dnt, _XZ, _XZ_SIGN)
        M += w * (rho * A * (np.outer(Vy, Vy) + np.outer(Vz, Vz)) + rho * I * (np.outer(Ty, Ty) + np.outer(Tz, Tz)))
        K += w * (E * I * (np.outer(dTy, dTy) + np.outer(dTz, dTz))
                  + kappa * Gs * A * (np.outer(dVy - Ty, dVy - Ty) + np.outer(dVz - Tz, dVz - Tz)))
        # gyroscopic: cross-section rotations β = θ_y = −Tz·q, γ = θ_z = Ty·q; G = ρJ ∫ (Bβᵀ Bγ − Bγᵀ Bβ)
        Bb, Bg = -Tz, Ty
        G += w * rho * J * (np.outer(Bb, Bg) - np.outer(Bg, Bb))
    # axial (0, 6) and torsion (3, 9): linear shape functions
    for (i, j), (k, m) in (((0, 6), (E * A / L, rho * A * L)), ((3, 9), (Gs * J / L, rho * J * L))):
        K[np.ix_([i, j], [i, j])] += k * np.array([[1.0, -1.0], [-1.0, 1.0]])
        M[np.ix_([i, j], [i, j])] += m / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    return M, K, G


def timoshenko_bending_stiffness_closed_form(length, E, I, kappa_G_A):
    """Closed-form 4×4 bending stiffness (v1, θ1, v2, θ2) of a Timoshenko beam (Przemieniecki 1968)."""
    L = length
    phi = 12 * E * I / (kappa_G_A * L ** 2)
    c = E * I / ((1 + phi) * L ** 3)
    return c * np.array([[12, 6 * L, -12, 6 * L],
                         [6 * L, (4 + phi) * L ** 2, -6 * L, (2 - phi) * L ** 2],
                         [-12, -6 * L, 12, -6 * L],
                         [6 * L, (2 - phi) * L ** 2, -6 * L, (4 + phi) * L ** 2]])
