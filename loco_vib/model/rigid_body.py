"""Rigid bodies lumped at a shaft node (6 DOF: u_x, u_y, u_z, θ_x, θ_y, θ_z)."""
import numpy as np


def rigid_body_matrices(mass, polar_inertia, diametral_inertia):
    """(M, G) 6×6 of a rigid disk spinning about x. Units kg, kg·m²; G per unit spin speed (rad/s).

    The gyroscopic couple of a disk with polar inertia I_p spinning at Ω about x is
    I_d θ̈_y + Ω I_p θ̇_z = M_y and I_d θ̈_z − Ω I_p θ̇_y = M_z.
    """
    M = np.diag([mass, mass, mass, polar_inertia, diametral_inertia, diametral_inertia]).astype(float)
    G = np.zeros((6, 6))
    G[4, 5] = polar_inertia
    G[5, 4] = -polar_inertia
    return M, G


def gear_blank_properties(pitch_radius, face_width, bore_diameter, density, module=None):
    """Mass (kg), polar and diametral inertia (kg·m²) of the gear material outside the shaft.

    A gear on a shaft is a ring from the bore to the pitch circle (the teeth fill about half the
    space between root and tip circles, which the pitch circle averages). A pinion cut integral
    with its shaft (pitch circle inside the shaft diameter) adds only its teeth: half the ring
    between the pitch and the tip circle (tip = pitch radius + module).
    """
    b = face_width
    ri = bore_diameter / 2.0
    if ri < pitch_radius:
        ro = pitch_radius
        mass = density * np.pi * (ro ** 2 - ri ** 2) * b
    else:
        m = module if module is not None else 0.1 * pitch_radius
        ri, ro = pitch_radius, pitch_radius + m
        mass = 0.5 * density * np.pi * (ro ** 2 - ri ** 2) * b
    polar = 0.5 * mass * (ro ** 2 + ri ** 2)
    diametral = 0.25 * mass * (ro ** 2 + ri ** 2) + mass * b ** 2 / 12.0
    return mass, polar, diametral
