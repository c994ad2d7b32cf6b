"""Rolling-element bearing contact (tapered/cylindrical roller), per roller, per row.

Relative displacement of the inner ring (shaft node) with respect to the outer ring (housing),
d = (u_x, u_y, u_z, θ_x, θ_y, θ_z). Roller j of row i sits at angle φ_ij = φ_cage + 2π j/N
(measured from +y towards +z), contact direction n = (σ_i sin α, cos α cos φ, cos α sin φ) with
σ_i = ±1 (rows mirrored), at the point r = (a_i, R cos φ, R sin φ) (a_i the row's axial offset,
R the pitch radius). The approach is δ = n·u + θ·(r × n) − c_r cos α − defect(φ); a roller
carries Q = K_b·δ^(10/9) when δ > 0 (line contact, Harris & Kotzalas 2006; model.md eq 14-19).
The generalised force on the inner ring is −Σ Q ∂δ/∂d; the housing gets the opposite.

Localized defects (``BearingDefects``) deepen the gap by a raised-cosine dip (profiles.py) where a
roller meets a spall: fixed in space on the outer race (in the load zone), turning with the shaft
on the inner race, and on one roller of row 0 twice per roller spin (outer and inner race contact).
Roller slip (Randall & Antoni 2011): the rollers sit ``roller_offsets`` (rad) off their nominal
spacing, and the cage angle carries a random slip phase given by the caller.
This module is the definition of the law; sim/kernel.py compiles the same law for time integration
and test/test_contact_laws.py holds the two equal at random states.

As a model element (elements.py protocol) a BearingContact acts on ``dofs`` = the shaft node's 6
DOFs and, with a housing, the housing's 6: ``C()`` is its linear (viscous) contact damping on the
translations, ``nodal_force_and_tangent`` its law on those DOFs (no linear K: the stiffness is the
law's tangent).
"""
import math
from dataclasses import dataclass

import numpy as np

from .elements import Element
from .profiles import raised_cosine_dip, wrap_angle

LOAD_EXPONENT = 10.0 / 9.0


@dataclass
class BearingContact(Element):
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
    roller_offsets: np.ndarray = None  # rad, (rollers,) deviation of each roller from its nominal pitch (slip)

    @property
    def dofs(self):
        """Global DOFs of the element: the inner ring's 6, then the outer ring's 6 when it has a housing."""
        return self.inner_dofs if self.outer_dofs is None else np.concatenate([self.inner_dofs, self.outer_dofs])

    def C(self):
        """Linear contact damping (N·s/m) between the rings' translations, over ``dofs``; None if 0."""
        if self.contact_damping <= 0:
            return None
        B = np.zeros((3, len(self.dofs)))
        B[:, :3] = np.eye(3)
        if self.outer_dofs is not None:
            B[:, 6:9] = -np.eye(3)
        return self.contact_damping * B.T @ B

    def nodal_force_and_tangent(self, q, cage_angle=0.0, extra_clearance=None, stiffness_floor=0.0):
        """The law on the element's DOFs: (f, K_t, Q, k_b) with f the forces (N, N·m) on ``dofs`` at the
        global displacement q, K_t = −∂f/∂q over ``dofs``, Q the roller loads (N) and k_b the 6×6
        tangent of the relative displacement (see force_and_tangent for the other arguments)."""
        d = q[self.inner_dofs]
        if self.outer_dofs is not None:
            d = d - q[self.outer_dofs]
        fb, kb, Q = self.force_and_tangent(d, cage_angle, extra_clearance, stiffness_floor)
        if self.outer_dofs is None:
            return fb, kb, Q, kb
        return np.concatenate([fb, -fb]), np.block([[kb, -kb], [-kb, kb]]), Q, kb

    def roller_angles(self, cage_angle):
        """Angles (rad) of the rollers of one row: cage angle + 2π j/N + offset_j."""
        phi = cage_angle + 2.0 * math.pi * np.arange(self.rollers) / self.rollers
        return phi if self.roller_offsets is None else phi + self.roller_offsets

    def cage_ratio(self):
        """Cage speed / inner-ring speed for a stationary outer ring: ½(1 − d/D·cos α)."""
        return 0.5 * (1.0 - self.roller_diameter / (2.0 * self.pitch_radius) * math.cos(self.contact_angle))

    def geometry(self, cage_angle):
        """Per-contact arrays: b (n_contacts, 6) = ∂δ/∂d, and the clearance offset per contact (m)."""
        N = self.rollers
        phi = self.roller_angles(cage_angle)
        ca, sa = math.cos(self.contact_angle), math.sin(self.contact_angle)
        sigma = np.array([1.0, -1.0])[:self.rows]                      # rows mirrored
        a = np.zeros(1) if self.rows == 1 else np.array([0.5, -0.5]) * self.row_spacing
        e = (a * ca - self.pitch_radius * sigma * sa)[:, None]        # (rows, 1) moment arm of the tilt
        c, s = np.cos(phi)[None, :], np.sin(phi)[None, :]
        b = np.zeros((self.rows, N, 6))
        b[:, :, 0] = (sigma * sa)[:, None]
        b[:, :, 1] = ca * c
        b[:, :, 2] = ca * s
        b[:, :, 4] = -s * e
        b[:, :, 5] = c * e
        b = b.reshape(self.rows * N, 6)
        offset = np.full(b.shape[0], self.clearance * ca)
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

    def spin_ratio(self):
        """Roller spin speed / (inner-ring − cage) speed: (D/d)(1 − d/D·cos α), the inner raceway's radius
        R − (d/2)·cos α over the roller's (rolling without slip, in the cage's frame). With the cage ratio
        ½(1 − d/D·cos α) the roller turns BSF = D/(2d)·(1 − (d/D·cos α)²) times per inner-ring turn, and a
        spall on it meets a race 2×BSF times."""
        g = self.roller_diameter / (2.0 * self.pitch_radius) * math.cos(self.contact_angle)
        return self.pitch_radius / (self.roller_diameter / 2.0) * (1.0 - g)

    def defects(self, width, outer_depth=0.0, inner_depth=0.0, roller_depth=0.0, load_angle=math.pi / 2):
        """BearingDefects of spalls ``width`` (m) wide and the given depths (m), the race spalls centred at
        ``load_angle`` (rad, the load zone). A depth is capped at the drop of a roller into a gap that
        wide (it cannot sink deeper than its own curvature allows)."""
        r_roll = self.roller_diameter / 2
        if width < self.roller_diameter:
            drop_max = r_roll - math.sqrt(max(r_roll ** 2 - (width / 2) ** 2, 0.0))
        else:
            drop_max = r_roll
        r_out = self.pitch_radius + r_roll * math.cos(self.contact_angle)
        r_in = self.pitch_radius - r_roll * math.cos(self.contact_angle)
        return BearingDefects(outer_depth=min(outer_depth, drop_max), outer_angle=load_angle,
                              outer_halfwidth=width / (2 * r_out), inner_depth=min(inner_depth, drop_max),
                              inner_angle=load_angle, inner_halfwidth=width / (2 * r_in),
                              roller_depth=min(roller_depth, drop_max), roller_index=0,
                              roller_halfwidth=width / self.roller_diameter, roller_spin_ratio=self.spin_ratio())

    def defect_clearance(self, defects, cage_angle, inner_angle):
        """Extra gap (m) per contact (rows·N, row-major like ``geometry``) from ``defects`` at a cage angle
        and inner-ring (shaft) angle (rad)."""
        phi = self.roller_angles(cage_angle)
        gap = raised_cosine_dip(wrap_angle(phi - defects.outer_angle), defects.outer_depth, defects.outer_halfwidth)
        gap = gap + raised_cosine_dip(wrap_angle(phi - defects.inner_angle - inner_angle), defects.inner_depth,
                                      defects.inner_halfwidth)
        gap = np.tile(gap, self.rows)
        if defects.roller_depth > 0.0:
            # the spot on the roller faces the outer race at spin angle 0 and the inner race at π
            spin = defects.roller_spin_ratio * (inner_angle - cage_angle)
            gap[defects.roller_index] += sum(
                float(raised_cosine_dip(wrap_angle(spin - face * math.pi), defects.roller_depth,
                                        defects.roller_halfwidth)) for face in (0, 1))
        return gap


@dataclass
class BearingDefects:
    """Localized spalls: depths (m), centre angles (rad) and angular half-widths (rad) per location."""
    outer_depth: float = 0.0
    outer_angle: float = 0.0          # fixed in space (outer ring stationary)
    outer_halfwidth: float = 0.0
    inner_depth: float = 0.0
    inner_angle: float = 0.0          # at inner-ring angle 0; turns with the shaft
    inner_halfwidth: float = 0.0
    roller_depth: float = 0.0
    roller_index: int = 0             # which roller of row 0
    roller_halfwidth: float = 0.0     # rad of roller spin
    roller_spin_ratio: float = 0.0    # roller spin / (inner − cage) angle

    def any(self):
        return self.outer_depth > 0 or self.inner_depth > 0 or self.roller_depth > 0
