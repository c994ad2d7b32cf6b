"""Wheel-rail normal contact: Hertz F_N = (δ/G)^(3/2), G = 4.57e-8·R^(-0.149) m/N^(2/3).

The constant G is the conical-tread formula used in vehicle-track dynamics (Zhai, Vehicle-Track
Coupled Dynamics, 2020, eq. 2.18; model.md eq 20-24), R the wheel rolling radius in m. The
compression is δ = z_rail − u_z,wheel − gap(θ) (z up), so δ = 0 with the wheel just touching
the undeformed rail at q = 0; gap(θ) is what the tread's deviations from round open at axle angle θ
(``tread_gap``: a flat's dip, and a polygon's radius deviation A·cos(N·θ + φ), which closes the gap
where the wheel is larger). Tangential forces use Kalker's linear creep theory as viscous
terms: F_long = −f11/V·(u̇_y + R θ̇_x), F_lat = −f22/V·u̇_x (``C_creep_unit``, times V).

As a model element (elements.py protocol) a WheelRailContact acts on the wheel node's 6 DOFs
(``dofs``): ``C()`` is the vertical contact damping, ``C_creep_unit()`` the creep damping × V (no
linear K: the Hertz stiffness is the law's tangent).
"""
import math
from dataclasses import dataclass

import numpy as np

from .elements import Element
from .profiles import raised_cosine_dip, wrap_angle

HERTZ_EXPONENT = 1.5


@dataclass(frozen=True)
class TreadProfile:
    """A wheel tread's deviations from round: a flat and a polygon (periodic out-of-roundness).

    The polygon's radius deviation at axle angle θ is A·cos(N·θ + φ) (A ``polygon_amplitude`` m, N
    ``polygon_order`` an integer, φ ``polygon_phase`` rad); a flat of chord ``flat_length`` (m) is centred at
    ``flat_angle`` (rad). Zeros: a round tread."""
    flat_length: float = 0.0
    flat_angle: float = 0.0
    polygon_amplitude: float = 0.0
    polygon_order: int = 0
    polygon_phase: float = 0.0


def hertz_constant(radius):
    """G in m/N^(2/3) for a conical tread of rolling radius ``radius`` (m)."""
    return 4.57e-8 * radius ** (-0.149)


@dataclass
class WheelRailContact(Element):
    name: str
    wheel_dofs: np.ndarray            # 6 global DOF indices of the wheel node
    radius: float                     # m
    hertz_G: float                    # m/N^(2/3)
    contact_damping: float            # N·s/m, vertical
    creep_longitudinal: float = 0.0   # Kalker f11, N (creep force per unit creepage)
    creep_lateral: float = 0.0        # Kalker f22, N

    @property
    def dofs(self):
        return self.wheel_dofs

    def C(self):
        """Vertical contact damping (N·s/m) over ``dofs``; None if 0."""
        if self.contact_damping <= 0:
            return None
        C = np.zeros((6, 6))
        C[2, 2] = self.contact_damping
        return C

    def C_creep_unit(self):
        """Kalker creep damping × V (N) over ``dofs``: longitudinal slip velocity u̇_y + R θ̇_x, lateral u̇_x.
        Divide by the rolling speed V (m/s) for the damping matrix (N·s/m)."""
        b = np.zeros(6)
        b[1] = 1.0
        b[3] = self.radius
        C = self.creep_longitudinal * np.outer(b, b)
        C[0, 0] += self.creep_lateral
        return C

    def force_and_tangent(self, uz, rail_z=0.0, tread_gap=0.0, stiffness_floor=0.0):
        """Vertical force on the wheel (N, up positive) and tangent stiffness −∂F/∂u_z (N/m) at wheel height
        ``uz``, rail height ``rail_z`` and the gap ``tread_gap`` the tread opens there (m, see tread_gap)."""
        delta = rail_z - uz - tread_gap
        dpos = max(delta, 0.0)
        force = (dpos / self.hertz_G) ** HERTZ_EXPONENT
        ref = max(delta, stiffness_floor)
        k = HERTZ_EXPONENT / self.hertz_G ** HERTZ_EXPONENT * ref ** 0.5 if ref > 0 else 0.0
        return force, k

    def flat_depth(self, axle_angle, flat_length, flat_angle=0.0):
        """Rail-wheel gap (m) a wheel flat of chord ``flat_length`` (m) opens at axle angle ``axle_angle`` (rad).

        The flat's depth is the chord's sagitta L²/(8R)/2 = L²/(16 R) (Zhai 2020 haversine flat) spread as a
        raised cosine over the arc length L along the tread."""
        if flat_length <= 0.0:
            return 0.0
        s = self.radius * wrap_angle(axle_angle - flat_angle)
        return float(raised_cosine_dip(s, flat_length ** 2 / (16.0 * self.radius), 0.5 * flat_length))

    def polygon_gap(self, axle_angle, amplitude, order, phase=0.0):
        """Rail-wheel gap (m) of a polygonal tread at axle angle ``axle_angle`` (rad): −A·cos(N·θ + φ), the radius
        deviation A·cos(N·θ + φ) (``amplitude`` A m, integer ``order`` N, ``phase`` φ rad) closing the gap.
        θ is wrapped first (exact for an integer N), so the cosine's argument stays small over a long run."""
        if amplitude <= 0.0:
            return 0.0
        return -amplitude * math.cos(order * float(wrap_angle(axle_angle)) + phase)

    def tread_gap(self, axle_angle, tread):
        """Rail-wheel gap (m) the TreadProfile ``tread`` opens at axle angle ``axle_angle`` (rad): flat plus polygon."""
        return self.flat_depth(axle_angle, tread.flat_length, tread.flat_angle) + \
            self.polygon_gap(axle_angle, tread.polygon_amplitude, tread.polygon_order, tread.polygon_phase)

    def static_compression(self, load):
        """Compression δ (m) under a normal load (N): δ = G·F^(2/3)."""
        return self.hertz_G * load ** (2.0 / 3.0)

    def stiffness_at_load(self, load):
        """Tangent stiffness dF/dδ (N/m) at a normal load: 1.5·F^(1/3)/G."""
        return 1.5 * np.cbrt(load) / self.hertz_G
