"""Roller slip: real rolling elements do not keep their kinematic spacing (Randall & Antoni 2011).

Randall & Antoni (Mech. Syst. Signal Process. 25 (2011) 485–520, §2.2) report a random variation of
1–2 % in the spacing of the impacts of a localized bearing fault, from slip of the rollers and the
cage. That is why a fault's high harmonics smear and why monitors use envelope analysis. Two seeded
random parts, each of rms ``slip`` × the roller spacing 2π/N:

- per roller: a fixed offset from its nominal pitch angle (pocket play), one per roller and row set;
- per bearing: a random cage phase ψ(t) (the cage running ahead of or behind its kinematic angle), a
  smooth band-limited process with knots one axle-box roller-pass period apart, so successive impacts
  arrive with a random jitter of about ``slip`` of their spacing and the mean cage speed is kinematic.
"""
import math

import numpy as np

from .excitation import RandomWheelForce

UNIFORM_STD = math.sqrt(12.0)        # a uniform [0, 1) knot has standard deviation 1/√12


def roller_offsets(bearing, slip, rng):
    """Per-roller pitch-angle offsets (rad, (rollers,)) of rms ``slip``·2π/N."""
    return slip * 2.0 * math.pi / bearing.rollers * rng.standard_normal(bearing.rollers)


class CagePhase:
    """ψ_b(t) (rad) of every bearing b, continuous across blocks and reproducible from the generator."""

    def __init__(self, bearings, slip, knot_spacing_s, rng):
        self.scale = np.array([slip * 2.0 * math.pi / bc.rollers for bc in bearings]) * UNIFORM_STD
        self.spline = RandomWheelForce(1.0, 0.5 / knot_spacing_s, rng, max(len(bearings), 1))

    def sample(self, t):
        """(n_bearings, len(t)) phases at increasing times t (s)."""
        if not np.any(self.scale):
            return np.zeros((len(self.scale), len(t)))
        return ((self.spline.sample(t) - 0.5) * self.scale).T
