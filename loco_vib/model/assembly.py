"""Global assembly: M, K, G (per shaft speed), C and the contact/mesh descriptions.

Equation of motion (model.md eq 25), all in SI:
    M q̈ + (C + Ω G) q̇ + K q + K_m(t)·(A q − e) A = f_ext(t) + f_contacts(q, q̇, t)
with Ω the motor speed (rad/s); G already carries each shaft's own speed ratio, so Ω·G holds
each shaft at its own speed. K holds shafts, housing supports and (optionally) mean mesh
stiffness; the bearing and wheel-rail contacts are nonlinear and linearised at the operating
point for modal analysis.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from ..config.schema import BearingSpec, GearSpec, WheelSpec
from .bearing_contact import BearingContact
from .gear_mesh import mesh_stiffness_model, mesh_vector
from .rigid_body import gear_blank_properties, rigid_body_matrices
from .shaft import timoshenko_element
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
class Mesh:
    name: str
    A: np.ndarray                     # (ndof,) line-of-action vector
    stiffness: object                 # MeshStiffness
    damping: float                    # N·s/m
    pinion_shaft: str
    pinion_teeth: int
    gear_teeth: int
    backlash: float
    transmission_error: float
    pinion_dofs: np.ndarray
    gear_dofs: np.ndarray
    pinion: GearSpec
    gear: GearSpec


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
            K += m.stiffness.mean * np.outer(m.A, m.A)
            C += m.damping * np.outer(m.A, m.A)
        return K, C

    def creep_damping(self, motor_speed):
        """Kalker linear creep damping matrix at a motor speed (rad/s); rolling speed floored at 1 m/s."""
        axle_ratio = abs(self.config.shafts[-1].speed_ratio) if self.config.shafts else 1.0
        wheels = self.wheel_rail
        if not wheels:
            return np.zeros_like(self.M)
        V = max(abs(motor_speed) * axle_ratio * wheels[0].radius, 1.0)
        return self.C_creep_unit / V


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


def build_model(cfg):
    """Assemble the TransmissionModel of a MachineConfig."""
    shafts = {}
    ndof = 0
    layouts = {}
    for shaft in cfg.shafts:
        xs, seg_of = _shaft_nodes(shaft)
        shafts[shaft.name] = ShaftNodes(shaft.name, xs, ndof, shaft.speed_ratio)
        layouts[shaft.name] = seg_of
        ndof += 6 * len(xs)
    housings = {}
    for shaft in cfg.shafts:
        for c in shaft.components:
            if isinstance(c, BearingSpec) and c.housing_mass > 0:
                housings[c.name] = np.arange(ndof, ndof + 6)
                ndof += 6

    M = np.zeros((ndof, ndof))
    K = np.zeros((ndof, ndof))
    G = np.zeros((ndof, ndof))
    C = np.zeros((ndof, ndof))
    Ksup = np.zeros((ndof, ndof))
    Ccreep = np.zeros((ndof, ndof))
    f_grav = np.zeros(ndof)
    f_sprung = np.zeros(ndof)
    g = cfg.operating.gravity
    labels = [''] * ndof

    component_dofs, shaft_dofs_of = {}, {}
    for shaft in cfg.shafts:
        sn = shafts[shaft.name]
        xs, seg_of = sn.x, layouts[shaft.name]
        for n in range(len(xs)):
            for k, dn in enumerate(sn.dofs(n)):
                labels[dn] = f'{shaft.name}@{xs[n]:.4f}m:{DOF_NAMES[k]}'
        for e in range(len(xs) - 1):
            seg = shaft.segments[seg_of[e]]
            mat = cfg.materials[seg.material or shaft.material]
            Me, Ke, Ge = timoshenko_element(xs[e + 1] - xs[e], seg.outer_diameter, seg.inner_diameter,
                                            mat.youngs_modulus, mat.shear_modulus, mat.density)
            idx = np.concatenate([sn.dofs(e), sn.dofs(e + 1)])
            ix = np.ix_(idx, idx)
            M[ix] += Me
            K[ix] += Ke
            G[ix] += Ge * shaft.speed_ratio
        for c in shaft.components:
            node = int(np.argmin(np.abs(xs - c.position)))
            dofs = sn.dofs(node)
            shaft_dofs_of[c.name] = dofs
            component_dofs[c.name] = dofs
            mass, ip, idia = c.mass, c.polar_inertia, c.diametral_inertia
            if isinstance(c, GearSpec) and mass == 0.0:
                seg = shaft.segments[seg_of[min(node, len(seg_of) - 1)]]
                mat = cfg.materials[seg.material or shaft.material]
                mass, ip, idia = gear_blank_properties(c.pitch_radius, c.face_width, seg.outer_diameter, mat.density,
                                                       c.module)
            if isinstance(c, BearingSpec):
                mass = ip = idia = 0.0
            if c.kind == 'torsional_inertia':        # torque-only coupling: no mass, no gyroscopic couple
                M[dofs[3], dofs[3]] += ip
                continue
            if mass or ip or idia:
                Mr, Gr = rigid_body_matrices(mass, ip, idia)
                ix = np.ix_(dofs, dofs)
                M[ix] += Mr
                G[ix] += Gr * shaft.speed_ratio
            if isinstance(c, BearingSpec) and c.name in housings:
                h = housings[c.name]
                component_dofs[c.name] = h
                ih = c.housing_inertia if c.housing_inertia > 0 else c.housing_mass * (c.pitch_diameter / 2) ** 2 / 2
                M[np.ix_(h, h)] += np.diag([c.housing_mass] * 3 + [ih] * 3)
                Ksup[np.ix_(h[:3], h[:3])] += np.diag(c.support_stiffness)
                C[np.ix_(h[:3], h[:3])] += np.diag(c.support_damping)
                Ksup[np.ix_(h[3:], h[3:])] += np.eye(3) * c.support_rotational_stiffness
                for k, dn in enumerate(h):
                    labels[dn] = f'{c.name}.housing:{DOF_NAMES[k]}'

    # gravity: f = −g·M·e_z with e_z the rigid vertical translation (consistent nodal weights)
    f_grav = -g * M[:, np.arange(2, ndof, 6)].sum(axis=1)

    # sprung load: the axle load minus the wheelset's own weight, carried down through the housings
    if cfg.wheel_rail is not None and g > 0:
        wheel_shafts = {cfg.component(w)[0].name for w in cfg.wheel_rail.wheels}
        unsprung_dofs, boxes = [], []
        for shaft in cfg.shafts:
            if shaft.name in wheel_shafts:
                unsprung_dofs.extend(range(shafts[shaft.name].first_dof, shafts[shaft.name].first_dof
                                           + 6 * len(shafts[shaft.name].x)))
                boxes.extend(housings[c.name] for c in shaft.components if c.name in housings)
                unsprung_dofs.extend(d for c in shaft.components if c.name in housings for d in housings[c.name])
        unsprung_weight = -f_grav[unsprung_dofs].sum()
        sprung = cfg.wheel_rail.axle_load - unsprung_weight
        if sprung < 0 or not boxes:
            from ..config.loader import ConfigError
            raise ConfigError(f'wheel_rail.axle_load: must exceed the wheelset weight {unsprung_weight:.0f} N '
                              f'and the wheelset needs axle boxes (bearings with housing_mass > 0), '
                              f'got {cfg.wheel_rail.axle_load:.0f} N')
        for h in boxes:
            f_sprung[h[2]] -= sprung / len(boxes)

    bearings = []
    for shaft in cfg.shafts:
        for c in shaft.components:
            if not isinstance(c, BearingSpec):
                continue
            inner = shaft_dofs_of[c.name]
            outer = housings.get(c.name)
            bc = BearingContact(name=c.name, inner_dofs=inner, outer_dofs=outer, rollers=c.rollers, rows=c.rows,
                                contact_angle=math.radians(c.contact_angle_deg), row_spacing=c.row_spacing,
                                pitch_radius=c.pitch_diameter / 2, roller_diameter=c.roller_diameter,
                                clearance=c.clearance, contact_stiffness=c.contact_stiffness,
                                contact_damping=c.contact_damping)
            bearings.append(bc)
            if c.contact_damping > 0:
                cd = c.contact_damping
                B = np.zeros((3, ndof))
                B[:, inner[:3]] = np.eye(3)
                if outer is not None:
                    B[:, outer[:3]] = -np.eye(3)
                C += cd * B.T @ B

    wheel_rail = []
    if cfg.wheel_rail is not None:
        wr = cfg.wheel_rail
        for wname in wr.wheels:
            _, wc = cfg.component(wname)
            dofs = shaft_dofs_of[wname]
            Gh = wr.hertz_G if wr.hertz_G is not None else hertz_constant(wc.radius)
            wheel_rail.append(WheelRailContact(wname, dofs, wc.radius, Gh, wr.contact_damping))
            if wr.contact_damping > 0:
                C[dofs[2], dofs[2]] += wr.contact_damping
            # Kalker creep: longitudinal slip velocity u̇_y + R θ̇_x, lateral u̇_x (times V in C_creep_unit)
            b = np.zeros(ndof)
            b[dofs[1]] = 1.0
            b[dofs[3]] = wc.radius
            Ccreep += wr.creep_longitudinal * np.outer(b, b)
            Ccreep[dofs[0], dofs[0]] += wr.creep_lateral

    meshes = []
    for m in cfg.meshes:
        sp, p = cfg.component(m.pinion)
        sg, gr = cfg.component(m.gear)
        A_p, A_g = mesh_vector((sp.y, sp.z), (sg.y, sg.z), p.base_radius, gr.base_radius, p.pitch_radius,
                               p.transverse_pressure_angle, p.base_helix_angle)
        A = np.zeros(ndof)
        A[shaft_dofs_of[m.pinion]] += A_p
        A[shaft_dofs_of[m.gear]] += A_g
        stiff = mesh_stiffness_model(m.mean_stiffness, m.shape)
        if m.damping is not None:
            cm = m.damping
        else:
            # c_m = 2ζ√(k_m·m_e), m_e the equivalent mass of the two gear inertias along the line of action
            Mp = M[np.ix_(shaft_dofs_of[m.pinion], shaft_dofs_of[m.pinion])]
            Mg = M[np.ix_(shaft_dofs_of[m.gear], shaft_dofs_of[m.gear])]
            jp, jg = Mp[3, 3], Mg[3, 3]
            me = 1.0 / (A_p[3] ** 2 / max(jp, 1e-12) + A_g[3] ** 2 / max(jg, 1e-12))
            cm = 2 * m.damping_ratio * math.sqrt(m.mean_stiffness * me)
        meshes.append(Mesh(m.name, A, stiff, cm, sp.name, p.teeth, gr.teeth, m.backlash, m.transmission_error,
                           shaft_dofs_of[m.pinion], shaft_dofs_of[m.gear], p, gr))

    # torque path: motor torque at the drive shaft's largest non-gear inertia, load torque at the wheels.
    # Balance on the rigid torsional motion (A_p,θ θ_p + A_g,θ θ_g = 0): T_out = T_in·A_g,θ/A_p,θ.
    torque_in, torque_out, ratio = None, [], 0.0
    drive = [s for s in cfg.shafts if abs(s.speed_ratio - 1.0) < 1e-12]
    if drive and meshes:
        comps = [c for c in drive[0].components if not isinstance(c, (BearingSpec, GearSpec))] or \
            [c for c in drive[0].components if not isinstance(c, BearingSpec)]
        if comps:
            rotor = max(comps, key=lambda c: c.polar_inertia)
            torque_in = int(shaft_dofs_of[rotor.name][3])
        torque_out = [int(shaft_dofs_of[c.name][3]) for _, c in cfg.components_of_kind('wheel')]
        m0 = meshes[0]
        ratio = float(m0.A[m0.gear_dofs[3]] / m0.A[m0.pinion_dofs[3]])

    points = {}
    if cfg.measurement_points:
        for mp in cfg.measurement_points:
            points[mp.name] = component_dofs[mp.component]
    else:
        for shaft in cfg.shafts:
            for c in shaft.components:
                if isinstance(c, WheelSpec) or (isinstance(c, BearingSpec) and c.name in housings):
                    points[c.name] = component_dofs[c.name]

    K += Ksup
    return TransmissionModel(config=cfg, ndof=ndof, M=M, K=K, K_supports=Ksup, G=G, C_fixed=C, C_creep_unit=Ccreep, shafts=shafts,
                             component_dofs=component_dofs, shaft_dofs_of=shaft_dofs_of, bearings=bearings,
                             wheel_rail=wheel_rail, meshes=meshes, f_gravity=f_grav, f_sprung=f_sprung,
                             torque_input_dof=torque_in, torque_output_dofs=torque_out,
                             torque_ratio=ratio, measurement_points=points, node_labels=labels)
