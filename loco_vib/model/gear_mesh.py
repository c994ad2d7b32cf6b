"""Helical gear mesh: line-of-action vector and time-varying mesh stiffness k_m(t).

The mesh deflection along the tooth normal is δ = A·q − e(t) with A (12 entries over the pinion
and gear nodes) built from the normal direction n = cos β_b·t + sin β_b·e_x (t the transverse line
of action, tangent to both base circles; β_b the base helix angle) and the moment arms of the
pitch point: A_p = [n, r_p × n], A_g = −[n, r_g × n]. The torsional entries equal ±r_b·cos β_b
(base radius), so A is dimensionally consistent (Kahraman 1994; Kubur et al. 2004).
K_c = k_m(t)·AᵀA, C_c = c_m·AᵀA.

The mesh force law (``mesh_force``: backlash, transmission error, a cracked tooth) is defined here;
sim/kernel.py compiles the same law and test/test_contact_laws.py holds the two equal.

``Mesh`` is the mesh as a model element (elements.py protocol) over the pinion's and the gear's
node DOFs: ``K()``/``C()`` its mean stiffness and damping k_mean·AᵀA, c_m·AᵀA (kept out of the
model's K and C_fixed: TransmissionModel.mesh_matrices), ``force`` its law.
"""
import math
from dataclasses import dataclass

import numpy as np

from .elements import Element
from .profiles import raised_cosine_dip, wrap_angle


def mesh_vector(pinion_center, gear_center, pinion_base_radius, gear_base_radius, pinion_pitch_radius,
                transverse_pressure_angle, base_helix_angle, hand=1.0):
    """(A_p, A_g): two 6-vectors so that δ = A_p·q_p + A_g·q_g (m per m or per rad).

    Centres are (y, z) of the shaft axes. The line of action is chosen so that a positive pinion
    rotation (about +x) closes the mesh (the loaded flank of a pinion driving at positive speed).
    """
    pc, gc = np.asarray(pinion_center, float), np.asarray(gear_center, float)
    c = gc - pc
    a = np.linalg.norm(c)
    e_c = c / a                                   # from pinion to gear centre
    e_p = np.array([-e_c[1], e_c[0]])             # +90° from e_c in the y-z plane
    # operating transverse pressure angle: the line of action is tangent to both base circles, so
    # cos α_wt = (r_bp + r_bg)/a; it equals the reference angle when a = r_p + r_g exactly, and keeps
    # the torsional arms at r_b·cos β_b (torque ratio = speed ratio) for any centre distance
    rb_sum = pinion_base_radius + gear_base_radius
    at = math.acos(rb_sum / a) if a > rb_sum else transverse_pressure_angle
    # transverse line of action: tilted by the pressure angle from the common tangent at the pitch point
    t = math.cos(at) * (-e_p) + math.sin(at) * e_c
    pitch_point = pc + a * pinion_base_radius / rb_sum * e_c   # operating pitch point
    bb = base_helix_angle
    n = np.array([hand * math.sin(bb), math.cos(bb) * t[0], math.cos(bb) * t[1]])
    r_p = np.array([0.0, *(pitch_point - pc)])
    r_g = np.array([0.0, *(pitch_point - gc)])
    A_p = np.concatenate([n, np.cross(r_p, n)])
    A_g = -np.concatenate([n, np.cross(r_g, n)])
    if A_p[3] < 0:                                # orient so +pinion rotation compresses
        A_p, A_g = -A_p, -A_g
    return A_p, A_g


@dataclass
class MeshStiffness:
    """k_m(φ) = k_mean·(1 + Σ_h a_h cos hφ + b_h sin hφ), φ = z_pinion·θ_pinion the mesh phase (rad)."""
    mean: float                       # N/m
    cos_coeffs: np.ndarray            # a_h, h = 1..H
    sin_coeffs: np.ndarray            # b_h

    def __call__(self, mesh_phase):
        phase = np.asarray(mesh_phase, float)
        h = np.arange(1, len(self.cos_coeffs) + 1)
        ph = np.multiply.outer(phase, h)
        return self.mean * (1.0 + np.cos(ph) @ self.cos_coeffs + np.sin(ph) @ self.sin_coeffs)

    @property
    def harmonics(self):
        return len(self.cos_coeffs)


def mesh_stiffness_model(mean, shape):
    """MeshStiffness from a config MeshStiffnessShape.

    rectangular: n = ⌊ε⌋ or n+1 tooth pairs in contact (ε the total contact ratio), the stiffness in
    proportion to the pairs, n+1 pairs over the fraction ε − n of the mesh period; represented by its
    Fourier series truncated at ``smoothing_harmonics`` (a smooth k_m keeps the integrator accurate).
    fourier: relative amplitude ``amplitude`` spread over ``harmonics`` weights. constant: k_mean.
    """
    if shape.kind == 'constant':
        return MeshStiffness(mean, np.zeros(1), np.zeros(1))
    if shape.kind == 'fourier':
        w = np.asarray(shape.harmonics, float)
        w = w / np.linalg.norm(w) if np.linalg.norm(w) > 0 else w
        return MeshStiffness(mean, shape.amplitude * w, np.zeros_like(w))
    eps = shape.contact_ratio
    n = math.floor(eps)
    duty = eps - n
    if duty < 1e-9:
        return MeshStiffness(mean, np.zeros(1), np.zeros(1))
    # level per pair count, normalised to the mean: k = k_mean·pairs/ε
    hi, lo = (n + 1) / eps, n / eps
    H = shape.smoothing_harmonics
    h = np.arange(1, H + 1)
    # Fourier coefficients of a pulse of height (hi − lo) over [0, 2π·duty)
    a = (hi - lo) / (math.pi * h) * np.sin(2 * math.pi * h * duty)
    b = (hi - lo) / (math.pi * h) * (1 - np.cos(2 * math.pi * h * duty))
    # Lanczos sigma factors suppress Gibbs overshoot of the truncated series
    sigma = np.sinc(h / (H + 1))
    return MeshStiffness(mean, a * sigma, b * sigma)


def iso6336_mean_stiffness(face_width, c_gamma=20.0e9):
    """Mean mesh stiffness (N/m) from ISO 6336-1's c_γ ≈ 20 N/(mm·µm) per mm of face width."""
    return c_gamma * face_width


def flank_deflection(d, backlash):
    """Loaded tooth deflection g(δ) (m): δ on the drive flank, 0 inside the backlash, δ + b on the back flank."""
    if backlash <= 0.0 or d >= 0.0:
        return d
    return d + backlash if d < -backlash else 0.0


def crack_factor(pinion_angle, loss, contact_ratio, teeth, crack_angle=0.0):
    """Stiffness multiplier of a cracked pinion tooth: the pair's share 1/ε of k_m lost by ``loss`` (0–1) while
    the tooth is in mesh, i.e. over ±ε·π/z₁ of pinion angle (rad) around ``crack_angle``, as a raised cosine."""
    if loss <= 0.0:
        return 1.0
    dd = wrap_angle(pinion_angle - crack_angle)
    return 1.0 - float(raised_cosine_dip(dd, loss / contact_ratio, contact_ratio * math.pi / teeth))


def mesh_force(stiffness, Aq, pinion_angle, teeth, transmission_error=0.0, backlash=0.0, crack_loss=0.0,
               contact_ratio=1.0, crack_angle=0.0):
    """Mesh force along the line of action (N, on the generalised coordinates: f = F·A), with A·q = ``Aq`` (m).

    F = −k_m(z₁θ)·crack(θ)·g(A q − e(θ)), e = e₀ sin(z₁θ) the transmission error, θ the pinion angle (rad)."""
    phase = teeth * pinion_angle
    km = float(stiffness(phase)) * crack_factor(pinion_angle, crack_loss, contact_ratio, teeth, crack_angle)
    d = Aq - transmission_error * math.sin(phase)
    return -km * flank_deflection(d, backlash)


@dataclass
class Mesh(Element):
    """A gear pair's mesh: line of action, stiffness k_m(φ), damping and the flank data of its law."""
    name: str
    A: np.ndarray                     # (ndof,) line-of-action vector over the global DOFs
    stiffness: MeshStiffness
    damping: float                    # c_m, N·s/m
    pinion_shaft: str
    pinion_teeth: int
    gear_teeth: int
    backlash: float                   # m
    transmission_error: float         # m, amplitude e₀
    pinion_dofs: np.ndarray           # (6,) the pinion node's DOFs
    gear_dofs: np.ndarray             # (6,) the gear node's DOFs
    pinion: object                    # config GearSpec
    gear: object                      # config GearSpec
    contact_ratio: float = 1.0        # ε of the stiffness shape (the crack's share is 1/ε)

    @classmethod
    def from_config(cls, mesh, cfg, shaft_dofs_of, M):
        """The Mesh of a config GearMesh; ``shaft_dofs_of`` maps component names to their node's DOFs and
        M (ndof × ndof, kg, kg·m²) is the assembled mass matrix, whose gear inertias set c_m when the
        config gives a damping ratio: c_m = 2ζ√(k_m·m_e), m_e the equivalent mass of the two gear
        inertias along the line of action."""
        sp, p = cfg.component(mesh.pinion)
        sg, gr = cfg.component(mesh.gear)
        A_p, A_g = mesh_vector((sp.y, sp.z), (sg.y, sg.z), p.base_radius, gr.base_radius, p.pitch_radius,
                               p.transverse_pressure_angle, p.base_helix_angle)
        dp, dg = shaft_dofs_of[mesh.pinion], shaft_dofs_of[mesh.gear]
        A = np.zeros(M.shape[0])
        A[dp] += A_p
        A[dg] += A_g
        if mesh.damping is not None:
            cm = mesh.damping
        else:
            jp, jg = M[dp[3], dp[3]], M[dg[3], dg[3]]
            me = 1.0 / (A_p[3] ** 2 / max(jp, 1e-12) + A_g[3] ** 2 / max(jg, 1e-12))
            cm = 2 * mesh.damping_ratio * math.sqrt(mesh.mean_stiffness * me)
        return cls(mesh.name, A, mesh_stiffness_model(mesh.mean_stiffness, mesh.shape), cm, sp.name, p.teeth,
                   gr.teeth, mesh.backlash, mesh.transmission_error, dp, dg, p, gr, mesh.shape.contact_ratio)

    @property
    def dofs(self):
        """The pinion node's 6 DOFs, then the gear node's 6."""
        return np.concatenate([self.pinion_dofs, self.gear_dofs])

    def K(self):
        """Mean mesh stiffness k_mean·AᵀA (N/m) over ``dofs``."""
        a = self.A[self.dofs]
        return self.stiffness.mean * np.outer(a, a)

    def C(self):
        """Mesh damping c_m·AᵀA (N·s/m) over ``dofs``."""
        a = self.A[self.dofs]
        return self.damping * np.outer(a, a)

    def force(self, Aq, pinion_angle, crack_loss=0.0, crack_angle=0.0, variation=True):
        """Mesh force along the line of action (N; on the coordinates f = F·A) at A·q = ``Aq`` (m) and the
        pinion angle (rad): ``mesh_force`` with this mesh's stiffness, teeth, transmission error,
        backlash and contact ratio. ``variation=False``: k_mean and no transmission error."""
        stiffness = self.stiffness if variation else (lambda phase: self.stiffness.mean)
        te = self.transmission_error if variation else 0.0
        return mesh_force(stiffness, Aq, pinion_angle, self.pinion_teeth, te, self.backlash, crack_loss,
                          self.contact_ratio, crack_angle)
