"""Rolling-element bearing contact (tapered/cylindrical roller), per roller, per row.

Relative displacement of the inner ring (shaft node) with respect to the outer ring (housing),
d = (u_x, u_y, u_z, θ_x, θ_y, θ_z). Roller j of row i sits at angle φ_ij = φ_cage + 2π j/N
(measured from +y towards +z), contact direction n = (σ_i sin α, cos α cos φ, cos α sin φ) with
σ_i = ±1 (rows mirrored), at the point r = (a_i, R cos φ, R sin φ) (a_i the row's axial offset,
R the pitch radius). The approach is δ = n·u + θ·(r × n) − c_r cos α − defect(φ); a roller
carries Q = K_b·δ^(10/9) when δ > 0 (line contact, Harris & Kotzalas 2006; model.md eq 14-19).
The generalised force on the inner ring is −Σ Q ∂δ/∂d; the housing gets the opposite.
"""
import math
from dataclasses import dataclass

import numpy as np

LOAD_EXPONENT = 10.0 / 9.0


@dataclass
class BearingContact:
    name: str
    inner_dofs: np.ndarray            # 6 global DOF indices of the shaft node
    outer_dofs: object                # 6 global DOF indices of the housing, or None (ground)
    rollers: int
    rows: int
    contact_angle: float              # rad
    row_spacing: float                # m
    pitch_radius: float               # m
    roller_diameter: float            # m
    clearance: float                  # m (radial)
    contact_stiffness: float          # K_b, N/m^(10/9)
    contact_damping: float            # N·s/m

    def cage_ratio(self):
        """Cage speed / inner-ring speed for a stationary outer ring: ½(1 − d/D·cos α)."""
        return 0.5 * (1.0 - self.roller_diameter / (2.0 * self.pitch_radius) * math.cos(self.contact_angle))

    def geometry(self, cage_angle):
        """Per-contact arrays: b (n_contacts, 6) = ∂δ/∂d, and the clearance offset per contact (m)."""
        N = self.rollers
        phi = cage_angle + 2.0 * math.pi * np.arange(N) / N
        rows = []
        for i in range(self.rows):
            sigma = 1.0 if i == 0 else -1.0
            a = 0.0 if self.rows == 1 else (0.5 if i == 0 else -0.5) * self.row_spacing
            ca, sa = math.cos(self.contact_angle), math.sin(self.contact_angle)
            e = a * ca - self.pitch_radius * sigma * sa
            c, s = np.cos(phi), np.sin(phi)
            b = np.zeros((N, 6))
            b[:, 0] = sigma * sa
            b[:, 1] = ca * c
            b[:, 2] = ca * s
            b[:, 4] = -s * e
            b[:, 5] = c * e
            rows.append(b)
        b = np.vstack(rows)
        offset = np.full(b.shape[0], self.clearance * math.cos(self.contact_angle))
        return b, offset, np.tile(phi, self.rows)

    def force_and_tangent(self, d, cage_angle=0.0, extra_clearance=None, stiffness_floor=0.0):
        """Force on the inner ring (6,) in N / N·m and tangent stiffness (6, 6) = −∂f/∂d.

        d: relative displacement inner − outer (6,). extra_clearance: per-contact extra gap (m) from
        defects. stiffness_floor: a small approach (m) used only for the tangent of unloaded rollers,
        which keeps Newton's first iterations regular.
        """
        b, offset, _ = self.geometry(cage_angle)
        delta = b @ d - offset
        if extra_clearance is not None:
            delta = delta - extra_clearance
        dpos = np.maximum(delta, 0.0)
        Q = self.contact_stiffness * dpos ** LOAD_EXPONENT
        kq = LOAD_EXPONENT * self.contact_stiffness * np.maximum(delta, stiffness_floor) ** (LOAD_EXPONENT - 1.0)
        if stiffness_floor == 0.0:
            kq = np.where(delta > 0, kq, 0.0)
        force = -(b.T @ Q)
        tangent = (b.T * kq) @ b
        return force, tangent, Q
