"""Structural elements of the model, each owning its matrices (like ROSS's ShaftElement, DiskElement,
BearingElement): the assembly (assembly.py) only sums them into the global matrices.

Every element has ``dofs``, the global DOF indices its local matrices act on, and the methods
``M()``, ``K()``, ``C()``, ``G()`` returning local square matrices over those DOFs (SI: kg, kg·m², N/m,
N·m/rad, N·s/m; G per rad/s of motor speed, the shaft's speed ratio included) or None where the
element contributes nothing. ``support = True`` marks the housing-to-ground springs, whose K is also
kept apart as the model's ``K_supports``.

The contact elements (nonlinear laws plus their linear damping) are Elements in their own modules:
bearing_contact.BearingContact, wheel_rail.WheelRailContact and gear_mesh.Mesh.
"""
from dataclasses import dataclass

import numpy as np

from .rigid_body import gear_blank_properties, rigid_body_matrices
from .shaft import timoshenko_element


class Element:
    """Protocol of a model element: global ``dofs`` and local M(), K(), C(), G() (None = no term)."""
    dofs: np.ndarray
    support = False

    def M(self):
        return None

    def K(self):
        return None

    def C(self):
        return None

    def G(self):
        return None


def add_block(target, dofs, block):
    """target[dofs, dofs] += block (in place); a None block adds nothing."""
    if block is not None:
        target[np.ix_(dofs, dofs)] += block


@dataclass
class ShaftElement(Element):
    """Hollow circular Timoshenko element between two shaft nodes (shaft.timoshenko_element), 12 DOF."""
    dofs: np.ndarray                  # (12,) the two nodes' DOFs
    length: float                     # m
    outer_diameter: float             # m
    inner_diameter: float             # m
    youngs_modulus: float             # Pa
    shear_modulus: float              # Pa
    density: float                    # kg/m³
    speed_ratio: float                # shaft spin / motor speed

    def __post_init__(self):
        self._M, self._K, self._G = timoshenko_element(self.length, self.outer_diameter, self.inner_diameter,
                                                       self.youngs_modulus, self.shear_modulus, self.density)

    def M(self):
        return self._M

    def K(self):
        return self._K

    def G(self):
        return self._G * self.speed_ratio


@dataclass
class DiskElement(Element):
    """Rigid body lumped at a shaft node (wheel, gear, coupling, point mass): mass and the gyroscopic
    couple of its polar inertia at the shaft's speed (rigid_body.rigid_body_matrices), 6 DOF."""
    name: str
    dofs: np.ndarray                  # (6,) the shaft node's DOFs
    mass: float                       # kg
    polar_inertia: float              # kg·m²
    diametral_inertia: float          # kg·m²
    speed_ratio: float

    @classmethod
    def of_gear(cls, name, dofs, gear, bore_diameter, density, speed_ratio):
        """A gear whose config gives no mass: the blank outside the shaft (rigid_body.gear_blank_properties)."""
        mass, ip, idia = gear_blank_properties(gear.pitch_radius, gear.face_width, bore_diameter, density, gear.module)
        return cls(name, dofs, mass, ip, idia, speed_ratio)

    def M(self):
        return rigid_body_matrices(self.mass, self.polar_inertia, self.diametral_inertia)[0]

    def G(self):
        return rigid_body_matrices(self.mass, self.polar_inertia, self.diametral_inertia)[1] * self.speed_ratio


@dataclass
class TorsionalInertiaElement(Element):
    """A rotor coupled in torsion only (e.g. the traction motor rotor in its own bearings): polar
    inertia on the node's θ_x, no mass and no gyroscopic couple on the shaft. 1 DOF."""
    name: str
    dofs: np.ndarray                  # (1,) the node's θ_x
    polar_inertia: float              # kg·m²

    def M(self):
        return np.array([[self.polar_inertia]])


@dataclass
class HousingElement(Element):
    """An axle box / bearing housing: a rigid body of its own 6 DOF (not spinning)."""
    name: str
    dofs: np.ndarray                  # (6,) the housing's DOFs
    mass: float                       # kg
    inertia: float                    # kg·m², all three axes

    def M(self):
        return np.diag([self.mass] * 3 + [self.inertia] * 3)


@dataclass
class SuspensionElement(Element):
    """Housing-to-ground springs and dampers (the primary suspension of an axle box), 6 DOF."""
    name: str
    dofs: np.ndarray                  # (6,) the housing's DOFs
    stiffness: tuple                  # N/m in x, y, z
    damping: tuple                    # N·s/m in x, y, z
    rotational_stiffness: float       # N·m/rad, all three rotations
    support = True

    def K(self):
        return np.diag([*self.stiffness, *([self.rotational_stiffness] * 3)]).astype(float)

    def C(self):
        return np.diag([*self.damping, 0.0, 0.0, 0.0]).astype(float)
