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


def gear_blank_properties(pitch_radius, face_width, bore_diameter, density):
    """Mass (kg), polar and diametral inertia (kg·m²) of a gear blank as a solid annulus.

    Used when a gear's mass is not given: the blank is taken as a ring from the bore to the
    pitch circle with the face width (the teeth roughly fill half their height, which the pitch
    circle averages).
    """
    ro, ri, b = pitch_radius, bore_diameter / 2.0, face_width
    mass = density * np.pi * (ro ** 2 - ri ** 2) * b
    polar = 0.5 * mass * (ro ** 2 + ri ** 2)
    diametral = 0.25 * mass * (ro ** 2 + ri ** 2) + mass * b ** 2 / 12.0
    return mass, polar, diametral
