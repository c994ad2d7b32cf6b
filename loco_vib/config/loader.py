"""Load and validate the YAML machine description; errors name the field path and the limit."""
import os
import re

import yaml

from . import limits as L
from . import schema as S


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads 2.1e11 as a float (YAML 1.1 would need 2.1e+11) and refuses a key given
    twice in one mapping (PyYAML keeps the last one silently: `duration_s: 2 ... duration_s: 3`)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == 'tag:yaml.org,2002:merge':      # `<<:` merges may be overridden, by design
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:                                   # unhashable: the base class says so
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(None, None, f'duplicate key {key!r}', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


def yaml_load(text_or_stream):
    """yaml.safe_load with scientific notation without a dot/sign read as float."""
    return yaml.load(text_or_stream, Loader=_Loader)


class ConfigError(ValueError):
    """A broken config file: the message is ``<field path>: <what is wrong>``."""


_PLAIN_KEY = re.compile(r'[A-Za-z0-9_.\-]+')
_show = L.shown


def field_name(key):
    """A YAML key as it appears in an error path: plain names as they are, anything else quoted
    (a key holding a newline or 5000 characters must not break the one-line message)."""
    return key if isinstance(key, str) and _PLAIN_KEY.fullmatch(key) else _show(key)


def _check(limit, path, value):
    try:
        return limit.check(path, value)
    except L.LimitError as exc:
        raise ConfigError(str(exc)) from None


class _Node:
    """A mapping in the YAML tree together with its path, for error messages."""

    def __init__(self, data, path):
        if not isinstance(data, dict):
            raise ConfigError(f'{path or "<top>"}: must be a mapping, got {type(data).__name__}')
        self.data = data
        self.path = path
        self.used = set()

    def _p(self, key):
        key = field_name(key)
        return f'{self.path}.{key}' if self.path else key

    def has(self, key):
        return key in self.data and self.data[key] is not None

    def get(self, key, kind=float, default=None, required=False, positive=False, nonneg=False,
            minimum=None, maximum=None, choices=None, limit=None):
        self.used.add(key)
        path = self._p(key)
        if key not in self.data or self.data[key] is None:
            if required:
                raise ConfigError(f'{path}: required field is missing')
            return default
        v = self.data[key]
        if kind is float:
            v = L.finite_number(path, v, error=ConfigError)
        elif kind is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(f'{path}: must be an integer, got {_show(v)}')
        elif kind is bool:
            if not isinstance(v, bool):
                raise ConfigError(f'{path}: must be true or false, got {_show(v)}')
        elif kind is str:
            if not isinstance(v, str) or not v:
                raise ConfigError(f'{path}: must be a non-empty string, got {_show(v)}')
        elif kind is list:
            if not isinstance(v, list):
                raise ConfigError(f'{path}: must be a list, got {type(v).__name__}')
        elif kind is dict:
            if not isinstance(v, dict):
                raise ConfigError(f'{path}: must be a mapping, got {type(v).__name__}')
        if positive and not v > 0:
            raise ConfigError(f'{path}: must be > 0, got {_show(v)}')
        if nonneg and v < 0:
            raise ConfigError(f'{path}: must be >= 0, got {_show(v)}')
        if minimum is not None and v < minimum:
            raise ConfigError(f'{path}: must be >= {minimum}, got {_show(v)}')
        if maximum is not None and v > maximum:
            raise ConfigError(f'{path}: must be <= {maximum}, got {_show(v)}')
        if choices is not None and v not in choices:
            raise ConfigError(f'{path}: must be one of {"|".join(str(c) for c in choices)}, got {_show(v)}')
        if limit is not None:
            _check(limit, path, v)
        return v

    def vector3(self, key, default=(0.0, 0.0, 0.0), nonneg=True):
        self.used.add(key)
        path = self._p(key)
        v = self.data.get(key)
        if v is None:
            return tuple(default)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [L.finite_number(path, v, error=ConfigError)] * 3
        if not isinstance(v, list) or len(v) != 3 or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise ConfigError(f'{path}: must be a number or a list of 3 numbers [x, y, z], got {_show(v)}')
        v = [L.finite_number(f'{path}[{i}]', x, error=ConfigError) for i, x in enumerate(v)]
        if nonneg and any(x < 0 for x in v):
            raise ConfigError(f'{path}: entries must be >= 0, got {_show(v)}')
        return tuple(v)

    def child(self, key, required=False):
        self.used.add(key)
        if key not in self.data or self.data[key] is None:
            if required:
                raise ConfigError(f'{self._p(key)}: required section is missing')
            return None
        return _Node(self.data[key], self._p(key))

    def numbers(self, key, default, limit):
        """A list of numbers (floats) whose length lies within ``limit``."""
        v = self.get(key, kind=list, default=list(default))
        path = self._p(key)
        _check(limit, f'{path} (length)', len(v))
        return tuple(L.finite_number(f'{path}[{i}]', x, error=ConfigError) for i, x in enumerate(v))

    def items(self, key, required=False):
        """List of _Node for a list-of-mappings field."""
        self.used.add(key)
        v = self.data.get(key)
        if v is None:
            if required:
                raise ConfigError(f'{self._p(key)}: required list is missing')
            return []
        if not isinstance(v, list):
            raise ConfigError(f'{self._p(key)}: must be a list, got {type(v).__name__}')
        return [_Node(x, f'{self._p(key)}[{i}]') for i, x in enumerate(v)]

    def check_unknown(self):
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            raise ConfigError(f'{self._p(unknown[0])}: unknown field (known: {", ".join(sorted(self.used))})')


def _material(name, n):
    m = S.Material(name=name,
                   youngs_modulus=n.get('youngs_modulus', required=True, positive=True),
                   shear_modulus=n.get('shear_modulus', required=True, positive=True),
                   density=n.get('density', required=True, positive=True))
    n.check_unknown()
    return m


def _segment(n):
    seg = S.Segment(length=n.get('length', required=True, positive=True),
                    outer_diameter=n.get('outer_diameter', required=True, positive=True),
                    inner_diameter=n.get('inner_diameter', default=0.0, nonneg=True),
                    elements=n.get('elements', kind=int, default=4, limit=L.ELEMENTS_PER_SEGMENT),
                    material=n.get('material', kind=str))
    if seg.inner_diameter >= seg.outer_diameter:
        raise ConfigError(f'{n.path}.inner_diameter: must be < outer_diameter ({seg.outer_diameter}), '
                          f'got {seg.inner_diameter}')
    n.check_unknown()
    return seg


_COMMON = dict(mass=dict(nonneg=True, default=0.0), polar_inertia=dict(nonneg=True, default=0.0),
               diametral_inertia=dict(nonneg=True, default=0.0))


def _common(n):
    kw = dict(name=n.get('name', kind=str, required=True), position=n.get('position', required=True, nonneg=True))
    for k, opts in _COMMON.items():
        kw[k] = n.get(k, **opts)
    return kw


def _wheel(n, kind, kw):
    c = S.WheelSpec(kind=kind, radius=n.get('radius', required=True, positive=True), **kw)
    if c.mass <= 0:
        raise ConfigError(f'{n.path}.mass: must be > 0 for a wheel, got {c.mass}')
    return c


def _gear(n, kind, kw):
    return S.GearSpec(kind=kind, teeth=n.get('teeth', kind=int, required=True, limit=L.GEAR_TEETH),
                      module=n.get('module', required=True, positive=True),
                      face_width=n.get('face_width', required=True, positive=True),
                      helix_angle_deg=n.get('helix_angle_deg', default=0.0, minimum=0.0, maximum=45.0),
                      pressure_angle_deg=n.get('pressure_angle_deg', default=20.0, minimum=10.0, maximum=35.0),
                      eccentricity=n.get('eccentricity', default=0.0, nonneg=True), **kw)


def _bearing(n, kind, kw):
    c = S.BearingSpec(
        kind=kind,
        rollers=n.get('rollers', kind=int, required=True, limit=L.ROLLERS),
        roller_diameter=n.get('roller_diameter', required=True, positive=True),
        pitch_diameter=n.get('pitch_diameter', required=True, positive=True),
        contact_angle_deg=n.get('contact_angle_deg', default=0.0, minimum=0.0, maximum=45.0),
        rows=n.get('rows', kind=int, default=1, choices=(1, 2)),
        row_spacing=n.get('row_spacing', default=0.0, nonneg=True),
        clearance=n.get('clearance', default=0.0),
        contact_stiffness=n.get('contact_stiffness', required=True, positive=True),
        contact_damping=n.get('contact_damping', default=0.0, nonneg=True),
        housing_mass=n.get('housing_mass', default=0.0, nonneg=True),
        housing_inertia=n.get('housing_inertia', default=0.0, nonneg=True),
        support_stiffness=n.vector3('support_stiffness'),
        support_damping=n.vector3('support_damping'),
        support_rotational_stiffness=n.get('support_rotational_stiffness', default=0.0, nonneg=True),
        **kw)
    _check_bearing_geometry(n, c)
    return c


def _check_bearing_geometry(n, c):
    """The rules between a bearing's fields (each field alone was checked as it was read)."""
    if c.roller_diameter >= c.pitch_diameter:
        raise ConfigError(f'{n.path}.roller_diameter: must be < pitch_diameter ({c.pitch_diameter}), '
                          f'got {c.roller_diameter}')
    if abs(c.clearance) > 0.1 * c.roller_diameter:
        raise ConfigError(f'{n.path}.clearance: |clearance| must be < 10 % of the roller diameter, '
                          f'got {c.clearance}')
    if c.housing_mass > 0 and min(c.support_stiffness) <= 0:
        raise ConfigError(f'{n.path}.support_stiffness: a housing with mass needs a support stiffness > 0 '
                          f'in x, y and z, got {list(c.support_stiffness)}')
    if c.rows == 2 and c.row_spacing <= 0:
        raise ConfigError(f'{n.path}.row_spacing: must be > 0 for a two-row bearing')


def _torsional_inertia(n, kind, kw):
    c = S.Component(kind=kind, **kw)
    if c.polar_inertia <= 0:
        raise ConfigError(f'{n.path}.polar_inertia: must be > 0 for a torsional_inertia, got {c.polar_inertia}')
    if c.mass or c.diametral_inertia:
        raise ConfigError(f'{n.path}: a torsional_inertia carries only polar_inertia (it hangs on a '
                          f'torque-only coupling); put mass on a disk component')
    return c


def _mass_component(n, kind, kw):
    """A disk or point_mass: only the common fields, and it must weigh something."""
    c = S.Component(kind=kind, **kw)
    if c.mass <= 0:
        raise ConfigError(f'{n.path}.mass: must be > 0 for a {kind}, got {c.mass}')
    return c


_COMPONENT_KINDS = {'wheel': _wheel, 'gear': _gear, 'bearing': _bearing, 'disk': _mass_component,
                    'point_mass': _mass_component, 'torsional_inertia': _torsional_inertia}


def _check_rigid_inertia(n, c):
    if c.kind in ('wheel', 'gear', 'disk') and c.polar_inertia > 2.0 * c.diametral_inertia * (1 + 1e-6) \
            and c.diametral_inertia > 0:
        raise ConfigError(f'{n.path}.polar_inertia: a rigid body has I_p <= 2·I_d ({2 * c.diametral_inertia:g} '
                          f'kg·m²), got {c.polar_inertia:g}; use a torsional_inertia for a coupled rotor')


def _component(n, shaft_name, shaft_length):
    kind = n.get('type', kind=str, required=True, choices=tuple(_COMPONENT_KINDS))
    kw = _common(n)
    if kw['position'] > shaft_length + 1e-12:
        raise ConfigError(f'{n.path}.position: must be within the shaft length {shaft_length:g} m of '
                          f'{shaft_name}, got {kw["position"]:g}')
    c = _COMPONENT_KINDS[kind](n, kind, kw)
    _check_rigid_inertia(n, c)
    n.check_unknown()
    return c


def _shaft(n, materials):
    name = n.get('name', kind=str, required=True)
    mat = n.get('material', kind=str, required=True)
    if mat not in materials:
        defined = ', '.join(field_name(k) for k in materials)
        raise ConfigError(f'{n.path}.material: unknown material {_show(mat)} (defined: {defined})')
    seg_nodes = n.items('segments', required=True)
    _check(L.SEGMENTS_PER_SHAFT, f'{n.path}.segments (count)', len(seg_nodes))
    segs = [_segment(s) for s in seg_nodes]
    for i, s in enumerate(segs):
        if s.material is not None and s.material not in materials:
            raise ConfigError(f'{n.path}.segments[{i}].material: unknown material {_show(s.material)}')
    shaft = S.Shaft(name=name, material=mat, segments=segs,
                    speed_ratio=n.get('speed_ratio', default=1.0),
                    y=n.get('y', default=0.0), z=n.get('z', default=0.0),
                    x_offset=n.get('x_offset', default=0.0))
    comp_nodes = n.items('components')
    _check(L.COMPONENTS_PER_SHAFT, f'{n.path}.components (count)', len(comp_nodes))
    shaft.components = [_component(c, name, shaft.length) for c in comp_nodes]
    n.check_unknown()
    return shaft


_SENSOR_FIELDS = dict(
    sensitivity_tolerance=dict(minimum=0.0, maximum=0.5),
    noise_density_m_s2_rthz=dict(nonneg=True, maximum=1.0),
    highpass_hz=dict(nonneg=True, maximum=1000.0),
    resonance_hz=dict(positive=True),
    resonance_damping=dict(positive=True, maximum=1.0),
    antialias_fraction=dict(minimum=0.1, maximum=0.5),
    antialias_taps=dict(kind=int, minimum=3, maximum=1001),
    range_g=dict(positive=True),
    adc_bits=dict(kind=int, minimum=8, maximum=32),
    dc_offset_m_s2=dict(minimum=-1000.0, maximum=1000.0),
)


def _sensor_fields(n, base):
    """A SensorSpec from the fields of mapping ``n`` over ``base`` (unknown fields refused)."""
    from dataclasses import replace
    kw = {'model': n.get('model', kind=str, default=base.model, choices=S.SENSOR_MODELS)}
    for key, opts in _SENSOR_FIELDS.items():
        kw[key] = n.get(key, default=getattr(base, key), **opts)
    if kw['antialias_taps'] % 2 == 0:
        raise ConfigError(f'{n._p("antialias_taps")}: must be odd (a linear-phase FIR of any gain at '
                          f'Nyquist), got {kw["antialias_taps"]}')
    return replace(base, **kw)


def _sensors(n, point_names):
    """``sensors:`` section → {point: SensorSpec}: top-level fields are the default of every point,
    ``points: {<name>: {...}}`` overrides per point."""
    if n is None:
        return {p: S.SensorSpec() for p in point_names}
    overrides = n.child('points')
    default = _sensor_fields(n, S.SensorSpec())
    n.check_unknown()
    out = {p: default for p in point_names}
    if overrides is not None:
        for key in list(overrides.data):
            overrides.used.add(key)
            if key not in point_names:
                raise ConfigError(f'{overrides._p(key)}: not a measurement point (known: {", ".join(point_names)})')
            child = _Node(overrides.data[key], overrides._p(key))
            out[key] = _sensor_fields(child, default)
            child.check_unknown()
    return out


def _materials(mats):
    """``materials:`` mapping → {name: Material}; at least one."""
    materials = {}
    for key in list(mats.data):
        mats.used.add(key)
        materials[key] = _material(key, _Node(mats.data[key], f'materials.{field_name(key)}'))
    if not materials:
        raise ConfigError('materials: define at least one material')
    return materials


def _shafts(shaft_nodes, materials):
    """The shafts, within the count and total-element limits, with unique names."""
    _check(L.SHAFTS, 'shafts (count)', len(shaft_nodes))
    shafts = [_shaft(s, materials) for s in shaft_nodes]
    _check(L.TOTAL_ELEMENTS, 'shafts (elements of all segments)',
           sum(seg.elements for s in shafts for seg in s.segments))
    names = set()
    for i, s in enumerate(shafts):
        if s.name in names:
            raise ConfigError(f'shafts[{i}].name: duplicate shaft name {_show(s.name)}')
        names.add(s.name)
    return shafts


def _components_by_name(shafts):
    """{component name: (shaft, component)} over all shafts; names must be unique machine-wide,
    since meshes, wheel_rail and measurement points refer to components by name alone."""
    comp_names = {}
    for i, s in enumerate(shafts):
        for j, c in enumerate(s.components):
            if c.name in comp_names:
                raise ConfigError(f'shafts[{i}].components[{j}].name: duplicate component name {_show(c.name)}')
            comp_names[c.name] = (s, c)
    return comp_names


def _optional(n, build, absent):
    """``build(n)`` of an optional section, its unknown fields refused; ``absent`` when it is missing."""
    if n is None:
        return absent
    value = build(n)
    n.check_unknown()
    return value


def _mesh_shape(shape_n):
    return S.MeshStiffnessShape(
        kind=shape_n.get('kind', kind=str, default='rectangular', choices=('rectangular', 'fourier', 'constant')),
        contact_ratio=shape_n.get('contact_ratio', default=1.6, minimum=1.0, maximum=5.0),
        amplitude=shape_n.get('amplitude', default=0.1, minimum=0.0, maximum=0.9),
        harmonics=shape_n.numbers('harmonics', (1.0, 0.3, 0.1), L.MESH_HARMONICS),
        smoothing_harmonics=shape_n.get('smoothing_harmonics', kind=int, default=15,
                                        limit=L.SMOOTHING_HARMONICS))


def _check_mesh_pair(m, mesh, shafts, comp_names):
    """Pinion and gear are gears on different shafts that can mesh, and the gear shaft's
    speed_ratio follows from the pinion shaft's through the tooth counts."""
    for role in ('pinion', 'gear'):
        cname = getattr(mesh, role)
        if cname not in comp_names or comp_names[cname][1].kind != 'gear':
            raise ConfigError(f'{m.path}.{role}: {_show(cname)} is not a gear component')
    sp, p = comp_names[mesh.pinion]
    sg, g = comp_names[mesh.gear]
    if sp is sg:
        raise ConfigError(f'{m.path}.gear: pinion and gear must sit on different shafts')
    if abs(p.module - g.module) > 1e-12 or abs(p.helix_angle_deg - g.helix_angle_deg) > 1e-9 \
            or abs(p.pressure_angle_deg - g.pressure_angle_deg) > 1e-9:
        raise ConfigError(f'{m.path}: pinion and gear must share module, helix and pressure angle')
    expected = -sp.speed_ratio * p.teeth / g.teeth
    if abs(sg.speed_ratio - expected) > 1e-9 * max(1.0, abs(expected)):
        raise ConfigError(f'shafts[{shafts.index(sg)}].speed_ratio: must be {expected:.10g} '
                          f'(= -{sp.speed_ratio:g}·{p.teeth}/{g.teeth} through {mesh.name}), got {sg.speed_ratio}')


def _mesh(m, index, shafts, comp_names):
    shape = _optional(m.child('shape'), _mesh_shape, S.MeshStiffnessShape())
    mesh = S.GearMesh(name=m.get('name', kind=str, default=f'mesh{index}'),
                      pinion=m.get('pinion', kind=str, required=True),
                      gear=m.get('gear', kind=str, required=True),
                      mean_stiffness=m.get('mean_stiffness', required=True, positive=True),
                      damping_ratio=m.get('damping_ratio', default=0.05, nonneg=True, maximum=1.0),
                      damping=m.get('damping', nonneg=True),
                      shape=shape,
                      backlash=m.get('backlash', default=0.0, nonneg=True),
                      transmission_error=m.get('transmission_error', default=0.0, nonneg=True))
    _check_mesh_pair(m, mesh, shafts, comp_names)
    m.check_unknown()
    return mesh


def _wheel_rail(wr, comp_names):
    wheel_rail = S.WheelRail(wheels=wr.get('wheels', kind=list, required=True),
                             axle_load=wr.get('axle_load', required=True, positive=True),
                             hertz_G=wr.get('hertz_G', positive=True),
                             creep_longitudinal=wr.get('creep_longitudinal', default=0.0, nonneg=True),
                             creep_lateral=wr.get('creep_lateral', default=0.0, nonneg=True),
                             contact_damping=wr.get('contact_damping', default=0.0, nonneg=True))
    for i, w in enumerate(wheel_rail.wheels):
        if not isinstance(w, str) or w not in comp_names or comp_names[w][1].kind != 'wheel':
            raise ConfigError(f'wheel_rail.wheels[{i}]: {_show(w)} is not a wheel component')
    return wheel_rail


def _damping(d):
    damping = S.Damping(ratio=d.get('ratio', default=0.02, nonneg=True, maximum=0.5),
                        f_low=d.get('f_low', default=50.0, positive=True),
                        f_high=d.get('f_high', default=3000.0, positive=True))
    if damping.f_high <= damping.f_low:
        raise ConfigError(f'damping.f_high: must be > f_low ({damping.f_low}), got {damping.f_high}')
    return damping


def _excitation(e):
    return S.Excitation(
        random_force=e.get('random_force', default=500.0, nonneg=True),
        random_force_bandwidth=e.get('random_force_bandwidth', default=2000.0, positive=True),
        track_irregularity=e.get('track_irregularity', kind=str, default='none',
                                 choices=('none', 'german_low', 'german_high')),
        mesh_stiffness_variation=e.get('mesh_stiffness_variation', kind=bool, default=True),
        roller_slip=e.get('roller_slip', default=0.015, nonneg=True, maximum=0.1))


def _operating(o):
    return S.Operating(motor_speed_rpm=o.get('motor_speed_rpm', default=3200.0, nonneg=True, maximum=4500.0),
                       torque=o.get('torque', default=2000.0, nonneg=True),
                       gravity=o.get('gravity', default=9.81, nonneg=True))


def _measurement_point(p, comp_names):
    mp = S.MeasurementPoint(name=p.get('name', kind=str, required=True),
                            component=p.get('component', kind=str, required=True))
    if mp.component not in comp_names or comp_names[mp.component][1].kind not in ('wheel', 'bearing'):
        raise ConfigError(f'{p.path}.component: {_show(mp.component)} is not a wheel or bearing component')
    p.check_unknown()
    return mp


def parse_config(data, source=''):
    """Validate a YAML-loaded dict and return a MachineConfig. Raises ConfigError."""
    top = _Node(data, '')
    # dependency order (shafts name materials; meshes, wheel_rail and points name components),
    # which also decides which of several errors in one file is reported
    materials = _materials(top.child('materials', required=True))
    shafts = _shafts(top.items('shafts', required=True), materials)
    comp_names = _components_by_name(shafts)
    meshes = [_mesh(m, i, shafts, comp_names) for i, m in enumerate(top.items('meshes'))]
    wheel_rail = _optional(top.child('wheel_rail'), lambda wr: _wheel_rail(wr, comp_names), None)
    damping = _optional(top.child('damping'), _damping, S.Damping())
    excitation = _optional(top.child('excitation'), _excitation, S.Excitation())
    operating = _optional(top.child('operating'), _operating, S.Operating())
    points = [_measurement_point(p, comp_names) for p in top.items('measurement_points')]
    sensors = _sensors(top.child('sensors'), [p.name for p in points])
    top.check_unknown()
    return S.MachineConfig(materials=materials, shafts=shafts, meshes=meshes, wheel_rail=wheel_rail,
                           damping=damping, excitation=excitation, operating=operating,
                           measurement_points=points, sensors=sensors, source=source)


def yaml_error_text(exc):
    """' (line L, column C): problem' of a PyYAML error, on one line (PyYAML's own text spans several)."""
    mark = getattr(exc, 'problem_mark', None)
    where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
    if isinstance(exc, yaml.reader.ReaderError):
        return f' (offset {exc.position}): {exc.reason} character {_show(exc.character)}'
    problem = getattr(exc, 'problem', None) or str(exc)
    return f'{where}: ' + ' '.join(str(problem).split())


def _read_text(path):
    """The file's text (UTF-8), refused before reading it all when it exceeds the size limit."""
    with open(path, 'rb') as f:
        raw = f.read(L.CONFIG_FILE_BYTES.hi + 1)
    L.CONFIG_FILE_BYTES.check(path, len(raw))
    return raw.decode('utf-8')


def read_yaml_file(path, error=ConfigError):
    """The YAML document of file ``path`` (this module's dialect: 1e-3 is a number), or ``error`` with
    one line naming the file: not found, a directory, unreadable, over the size limit, not UTF-8, not
    YAML, empty. The one reader of the machine file, scenario and dataset SPEC loaders."""
    path = os.fspath(path)
    try:
        data = yaml_load(_read_text(path))
    except L.LimitError as exc:
        raise error(str(exc)) from None
    except FileNotFoundError:
        raise error(f'{path}: file not found') from None
    except IsADirectoryError:
        raise error(f'{path}: is a directory, not a YAML file') from None
    except UnicodeDecodeError as exc:
        raise error(f'{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset '
                    f'{exc.start})') from None
    except OSError as exc:
        raise error(f'{path}: cannot read: {exc.strerror or exc}') from None
    except yaml.YAMLError as exc:
        raise error(f'{path}: not valid YAML{yaml_error_text(exc)}') from None
    except RecursionError:
        raise error(f'{path}: not valid YAML: nested too deeply') from None
    except ValueError as exc:            # PyYAML's constructors (e.g. an integer of 5000 digits)
        raise error(f'{path}: not valid YAML: ' + ' '.join(str(exc).split())) from None
    if data is None:
        raise error(f'{path}: file is empty')
    return data


def load_config(path):
    """Read and validate a YAML machine file. Raises ConfigError with the field path on any problem."""
    path = os.fspath(path)
    return parse_config(read_yaml_file(path), source=path)


def default_config_path():
    """Path of config/crh_default.yaml: the source tree's, else the installed share directory."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, '..', '..', 'config', 'crh_default.yaml')]
    import sys
    candidates.append(os.path.join(sys.prefix, 'share', 'loco_vib', 'config', 'crh_default.yaml'))
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(os.path.join(prefix, 'share', 'loco_vib', 'config', 'crh_default.yaml'))
    for c in candidates:
        if os.path.exists(c):
            return os.path.normpath(c)
    raise ConfigError('config/crh_default.yaml: not found in the source tree or the installed share directory')
