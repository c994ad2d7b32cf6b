"""Global assembly: M, K, G (per shaft speed), C and the contact/mesh descriptions.

Equation of motion (model.md eq 25), all in SI:
    M q̈ + (C + Ω G) q̇ + K q + K_m(t)·(A q − e) A = f_ext(t) + f_contacts(q, q̇, t)
with Ω the motor speed (rad/s); G already carries each shaft's own speed ratio, so Ω·G holds
each shaft at its own speed. K holds shafts, housing supports and (optionally) mean mesh
stiffness; the bearing and wheel-rail contacts are nonlinear and linearised at the operating
point for modal analysis.

The model is a list of elements, each owning its matrices over its global DOFs (elements.py: shaft
elements, disks, torsional inertias, housings, suspensions; bearing_contact.BearingContact and
wheel_rail.WheelRailContact, which also own their contact laws; gear_mesh.Mesh with its mesh law):
``build_model`` lays the DOFs out (``dof_layout``), makes the config's elements and sums them
(``assemble``).
"""
import math
from dataclasses import dataclass, field

import numpy as np

from ..config.schema import BearingSpec, GearSpec, WheelSpec
from .bearing_contact import BearingContact
from .elements import (DiskElement, HousingElement, ShaftElement, SuspensionElement, TorsionalInertiaElement,
                       add_block)
from .gear_mesh import Mesh  # noqa: F401 - model.meshes hold gear_mesh.Mesh (importable from here as before)
from .wheel_rail import WheelRailContact, hertz_constant

DOF_NAMES = ('ux', 'uy', 'uz', 'rx', 'ry', 'rz')
DOF_ALIASES = {'x': 0, 'axial': 0, 'ux': 0, 'y': 1, 'lateral': 1, 'uy': 1, 'z': 2, 'vertical': 2, 'uz': 2,
               'rx': 3, 'torsion': 3, 'ry': 4, 'rz': 5}


@dataclass
class ShaftNodes:
    name: str
    x: np.ndarray                     # axial positions (m, from the shaft's left end)
    first_dof: int
    speed_ratio: float

    def dofs(self, node):
        return np.arange(self.first_dof + 6 * node, self.first_dof + 6 * node + 6)


@dataclass
class TransmissionModel:
    config: object
    ndof: int
    M: np.ndarray
    K: np.ndarray                     # shafts + supports (no contacts, no mesh)
    K_supports: np.ndarray            # the housing-to-ground (suspension) part of K
    G: np.ndarray                     # gyroscopic, per rad/s of motor speed (speed ratios included)
    C_fixed: np.ndarray               # supports, bearing, contact damping (no Rayleigh, no mesh, no creep)
    C_creep_unit: np.ndarray          # Kalker creep damping × V (divide by the rolling speed in m/s)
    shafts: dict
    component_dofs: dict              # component name -> 6 DOF indices (housing DOFs for bearings)
    shaft_dofs_of: dict               # component name -> 6 DOF indices of its shaft node
    bearings: list
    wheel_rail: list
    meshes: list
    f_gravity: np.ndarray
    f_sprung: np.ndarray
    torque_input_dof: int
    torque_output_dofs: list
    torque_ratio: float               # output torque / input torque
    measurement_points: dict          # point name -> 6 DOF indices
    node_labels: list = field(default_factory=list)
    elements: list = field(default_factory=list)   # the structural elements (elements.py) of M, K, C, G

    def dof(self, point, direction):
        """Global DOF index of ``point`` (component or measurement point) and a direction name/index."""
        if isinstance(direction, str):
            if direction not in DOF_ALIASES:
                raise KeyError(f'unknown DOF {direction!r} (use one of {", ".join(DOF_ALIASES)})')
            direction = DOF_ALIASES[direction]
        dofs = self.measurement_points.get(point)
        if dofs is None:
            dofs = self.component_dofs.get(point)
        if dofs is None:
            raise KeyError(f'unknown point {point!r} (known: {", ".join(sorted(self.component_dofs))})')
        return int(dofs[direction])

    def external_static_force(self, torque):
        """Gravity + sprung loads + motor torque (N·m) and the balancing load torque at the wheels."""
        f = self.f_gravity + self.f_sprung
        if self.torque_input_dof is not None:
            f[self.torque_input_dof] += torque
            for d in self.torque_output_dofs:
                f[d] += torque * self.torque_ratio / len(self.torque_output_dofs)
        return f

    def rayleigh_coefficients(self, K_ref):
        """(α, β) so that α M + β K_ref has the configured ratio at f_low and f_high."""
        d = self.config.damping
        w1, w2 = 2 * math.pi * d.f_low, 2 * math.pi * d.f_high
        alpha = 2 * d.ratio * w1 * w2 / (w1 + w2)
        beta = 2 * d.ratio / (w1 + w2)
        return alpha, beta

    def mesh_matrices(self, mean_only=True):
        """Σ k_mean AᵀA and Σ c_m AᵀA over the meshes (linear parts)."""
        K = np.zeros((self.ndof, self.ndof))
        C = np.zeros((self.ndof, self.ndof))
        for m in self.meshes:
            add_block(K, m.dofs, m.K())
            add_block(C, m.dofs, m.C())
        return K, C

    def rolling_speed(self, motor_speed):
        """The speed (m/s) the Kalker creep damping divides by at motor speed(s) ``motor_speed`` (rad/s,
        scalar or array): the wheels' rolling speed, floored at 1 m/s (1 without wheels)."""
        axle_ratio = abs(self.config.shafts[-1].speed_ratio) if self.config.shafts else 1.0
        radius = self.wheel_rail[0].radius if self.wheel_rail else 0.0
        return np.maximum(np.abs(motor_speed) * axle_ratio * radius, 1.0)

    def creep_damping(self, motor_speed):
        """Kalker linear creep damping matrix at a motor speed (rad/s): C_creep_unit / rolling_speed."""
        if not self.wheel_rail:
            return np.zeros_like(self.M)
        return self.C_creep_unit / float(self.rolling_speed(motor_speed))


def _shaft_nodes(shaft):
    """Node positions: segment ends, even subdivision, plus every component position inserted exactly."""
    xs = [0.0]
    seg_of_element = []
    x = 0.0
    for si, seg in enumerate(shaft.segments):
        for k in range(1, seg.elements + 1):
            xs.append(x + seg.length * k / seg.elements)
        x += seg.length
    pts = set(np.round(xs, 12))
    for c in shaft.components:
        pts.add(round(c.position, 12))
    xs = np.array(sorted(pts))
    # segment of each element (by midpoint)
    bounds = np.cumsum([0.0] + [s.length for s in shaft.segments])
    mids = 0.5 * (xs[:-1] + xs[1:])
    seg_of_element = np.clip(np.searchsorted(bounds, mids) - 1, 0, len(shaft.segments) - 1)
    return xs, seg_of_element


@dataclass
class DofLayout:
    """Global DOF numbering: the nodes of every shaft (6 DOF each, shaft by shaft in config order),
    then one 6-DOF body per bearing housing."""
    ndof: int
    shafts: dict                      # shaft name -> ShaftNodes
    element_segments: dict            # shaft name -> segment index of each of its elements
    housings: dict                    # bearing name -> its housing's 6 DOF indices
    component_node: dict              # component name -> node index on its shaft
    shaft_dofs_of: dict               # component name -> 6 DOF indices of its shaft node
    component_dofs: dict              # component name -> 6 DOF indices (the housing's for a bearing with one)
    labels: list                      # a name per DOF


def dof_layout(cfg):
    """The DofLayout of a MachineConfig; a component sits at the shaft node nearest its position."""
    shafts, segments, ndof = {}, {}, 0
    for shaft in cfg.shafts:
        xs, seg_of = _shaft_nodes(shaft)
        shafts[shaft.name] = ShaftNodes(shaft.name, xs, ndof, shaft.speed_ratio)
        segments[shaft.name] = seg_of
        ndof += 6 * len(xs)
    housings = {}
    for shaft in cfg.shafts:
        for c in shaft.components:
            if isinstance(c, BearingSpec) and c.housing_mass > 0:
                housings[c.name] = np.arange(ndof, ndof + 6)
                ndof += 6
    labels = [''] * ndof
    component_node, shaft_dofs_of, component_dofs = {}, {}, {}
    for shaft in cfg.shafts:
        sn = shafts[shaft.name]
        for n in range(len(sn.x)):
            for k, dn in enumerate(sn.dofs(n)):
                labels[dn] = f'{shaft.name}@{sn.x[n]:.4f}m:{DOF_NAMES[k]}'
        for c in shaft.components:
            node = int(np.argmin(np.abs(sn.x - c.position)))
            component_node[c.name] = node
            shaft_dofs_of[c.name] = component_dofs[c.name] = sn.dofs(node)
            if c.name in housings:
                component_dofs[c.name] = housings[c.name]
                for k, dn in enumerate(housings[c.name]):
                    labels[dn] = f'{c.name}.housing:{DOF_NAMES[k]}'
    return DofLayout(ndof, shafts, segments, housings, component_node, shaft_dofs_of, component_dofs, labels)


def _material_at(cfg, shaft, segment_index):
    seg = shaft.segments[segment_index]
    return seg, cfg.materials[seg.material or shaft.material]


def structural_elements(cfg, layout):
    """Shaft elements and the bodies on each shaft, shaft by shaft in config order (the summation order)."""
    for shaft in cfg.shafts:
        sn, seg_of = layout.shafts[shaft.name], layout.element_segments[shaft.name]
        for e in range(len(sn.x) - 1):
            seg, mat = _material_at(cfg, shaft, seg_of[e])
            yield ShaftElement(np.concatenate([sn.dofs(e), sn.dofs(e + 1)]), sn.x[e + 1] - sn.x[e],
                               seg.outer_diameter, seg.inner_diameter, mat.youngs_modulus, mat.shear_modulus,
                               mat.density, shaft.speed_ratio)
        for c in shaft.components:
            yield from _component_elements(cfg, shaft, c, layout)


def _component_elements(cfg, shaft, c, layout):
    """The elements of one component: a body on its node, or for a bearing its housing and suspension
    (the bearing's contact is a BearingContact of its own)."""
    dofs = layout.shaft_dofs_of[c.name]
    if isinstance(c, BearingSpec):
        h = layout.housings.get(c.name)
        if h is not None:
            ih = c.housing_inertia if c.housing_inertia > 0 else c.housing_mass * (c.pitch_diameter / 2) ** 2 / 2
            yield HousingElement(c.name, h, c.housing_mass, ih)
            yield SuspensionElement(c.name, h, c.support_stiffness, c.support_damping, c.support_rotational_stiffness)
    elif c.kind == 'torsional_inertia':          # torque-only coupling: no mass, no gyroscopic couple
        yield TorsionalInertiaElement(c.name, dofs[3:4], c.polar_inertia)
    elif isinstance(c, GearSpec) and c.mass == 0.0:
        seg_of = layout.element_segments[shaft.name]     # the gear's bore is the shaft under its node
        seg, mat = _material_at(cfg, shaft, seg_of[min(layout.component_node[c.name], len(seg_of) - 1)])
        yield DiskElement.of_gear(c.name, dofs, c, seg.outer_diameter, mat.density, shaft.speed_ratio)
    elif c.mass or c.polar_inertia or c.diametral_inertia:
        yield DiskElement(c.name, dofs, c.mass, c.polar_inertia, c.diametral_inertia, shaft.speed_ratio)


def bearing_contacts(cfg, layout):
    """A BearingContact per bearing, shaft by shaft."""
    return [BearingContact(name=c.name, inner_dofs=layout.shaft_dofs_of[c.name], outer_dofs=layout.housings.get(c.name),
                           rollers=c.rollers, rows=c.rows, contact_angle=math.radians(c.contact_angle_deg),
                           row_spacing=c.row_spacing, pitch_radius=c.pitch_diameter / 2,
                           roller_diameter=c.roller_diameter, clearance=c.clearance,
                           contact_stiffness=c.contact_stiffness, contact_damping=c.contact_damping)
            for shaft in cfg.shafts for c in shaft.components if isinstance(c, BearingSpec)]


def wheel_rail_contacts(cfg, layout):
    """A WheelRailContact per wheel of ``wheel_rail`` (none without it)."""
    wr = cfg.wheel_rail
    if wr is None:
        return []
    contacts = []
    for wname in wr.wheels:
        _, wc = cfg.component(wname)
        Gh = wr.hertz_G if wr.hertz_G is not None else hertz_constant(wc.radius)
        contacts.append(WheelRailContact(wname, layout.shaft_dofs_of[wname], wc.radius, Gh, wr.contact_damping,
                                         wr.creep_longitudinal, wr.creep_lateral))
    return contacts


def assemble(elements, ndof):
    """Global (M, K, K_supports, C, G), ndof × ndof, summed from the elements' local matrices in list
    order; K includes K_supports (the ``support`` elements' K)."""
    M, K, Ksup, C, G = (np.zeros((ndof, ndof)) for _ in range(5))
    for el in elements:
        d = el.dofs
        add_block(M, d, el.M())
        add_block(Ksup if el.support else K, d, el.K())
        add_block(C, d, el.C())
        add_block(G, d, el.G())
    K += Ksup
    return M, K, Ksup, C, G


def sprung_load(cfg, layout, f_gravity):
    """Static force (ndof,), N: the axle load minus the wheelset's own weight, carried down through the
    axle boxes (the housings on the wheel shafts) in equal shares; zeros without wheel_rail or gravity."""
    f = np.zeros(layout.ndof)
    if cfg.wheel_rail is None or cfg.operating.gravity <= 0:
        return f
    wheel_shafts = {cfg.component(w)[0].name for w in cfg.wheel_rail.wheels}
    unsprung_dofs, boxes = [], []
    for shaft in cfg.shafts:
        if shaft.name in wheel_shafts:
            sn = layout.shafts[shaft.name]
            unsprung_dofs.extend(range(sn.first_dof, sn.first_dof + 6 * len(sn.x)))
            boxes.extend(layout.housings[c.name] for c in shaft.components if c.name in layout.housings)
            unsprung_dofs.extend(d for c in shaft.components if c.name in layout.housings
                                 for d in layout.housings[c.name])
    unsprung_weight = -f_gravity[unsprung_dofs].sum()
    sprung = cfg.wheel_rail.axle_load - unsprung_weight
    if sprung < 0 or not boxes:
        from ..config.loader import ConfigError
        raise ConfigError(f'wheel_rail.axle_load: must exceed the wheelset weight {unsprung_weight:.0f} N '
                          f'and the wheelset needs axle boxes (bearings with housing_mass > 0), '
                          f'got {cfg.wheel_rail.axle_load:.0f} N')
    for h in boxes:
        f[h[2]] -= sprung / len(boxes)
    return f


def torque_path(cfg, shaft_dofs_of, meshes):
    """(input DOF, output DOFs, output/input torque ratio): the motor torque at the drive shaft's largest
    non-gear inertia, the load torque shared by the wheels. Balance on the rigid torsional motion
    (A_p,θ θ_p + A_g,θ θ_g = 0): T_out = T_in·A_g,θ/A_p,θ. (None, [], 0) without a drive shaft or mesh."""
    drive = [s for s in cfg.shafts if abs(s.speed_ratio - 1.0) < 1e-12]
    if not (drive and meshes):
        return None, [], 0.0
    torque_in = None
    comps = [c for c in drive[0].components if not isinstance(c, (BearingSpec, GearSpec))] or \
        [c for c in drive[0].components if not isinstance(c, BearingSpec)]
    if comps:
        rotor = max(comps, key=lambda c: c.polar_inertia)
        torque_in = int(shaft_dofs_of[rotor.name][3])
    torque_out = [int(shaft_dofs_of[c.name][3]) for _, c in cfg.components_of_kind('wheel')]
    m0 = meshes[0]
    return torque_in, torque_out, float(m0.A[m0.gear_dofs[3]] / m0.A[m0.pinion_dofs[3]])


def measurement_points(cfg, layout):
    """Point name -> 6 DOF indices: the config's points, or every wheel and axle box."""
    if cfg.measurement_points:
        return {mp.name: layout.component_dofs[mp.component] for mp in cfg.measurement_points}
    return {c.name: layout.component_dofs[c.name] for shaft in cfg.shafts for c in shaft.components
            if isinstance(c, WheelSpec) or (isinstance(c, BearingSpec) and c.name in layout.housings)}


def build_model(cfg):
    """Assemble the TransmissionModel of a MachineConfig: lay out the DOFs, make the elements, sum them."""
    layout = dof_layout(cfg)
    ndof = layout.ndof
    elements = list(structural_elements(cfg, layout))
    bearings = bearing_contacts(cfg, layout)
    wheel_rail = wheel_rail_contacts(cfg, layout)
    M, K, Ksup, C, G = assemble(elements + bearings + wheel_rail, ndof)
    C_creep_unit = np.zeros((ndof, ndof))
    for w in wheel_rail:
        add_block(C_creep_unit, w.dofs, w.C_creep_unit())
    meshes = [Mesh.from_config(m, cfg, layout.shaft_dofs_of, M) for m in cfg.meshes]
    # gravity: f = −g·M·e_z with e_z the rigid vertical translation (consistent nodal weights)
    f_grav = -cfg.operating.gravity * M[:, np.arange(2, ndof, 6)].sum(axis=1)
    torque_in, torque_out, ratio = torque_path(cfg, layout.shaft_dofs_of, meshes)
    return TransmissionModel(config=cfg, ndof=ndof, M=M, K=K, K_supports=Ksup, G=G, C_fixed=C,
                             C_creep_unit=C_creep_unit, shafts=layout.shafts, component_dofs=layout.component_dofs,
                             shaft_dofs_of=layout.shaft_dofs_of, bearings=bearings, wheel_rail=wheel_rail,
                             meshes=meshes, f_gravity=f_grav, f_sprung=sprung_load(cfg, layout, f_grav),
                             torque_input_dof=torque_in, torque_output_dofs=torque_out, torque_ratio=ratio,
                             measurement_points=measurement_points(cfg, layout), node_labels=layout.labels,
                             elements=elements)
