"""Run-time settings of the simulator: one table of names, units and limits.

This is the single source of truth for what can be steered at run time. The ROS simulator node
turns each ``SettingSpec`` into a declared parameter (descriptor, range, read-only flag); the CLI
turns them into options; the integrator reads the validated ``SimulationSettings``.
"""
import re
from dataclasses import dataclass, field, replace

from ..config.limits import BLOCK_SIZE, SAMPLE_RATE_HZ, SEED, finite_number

TRACK_IRREGULARITY_LEVELS = ('none', 'german_low', 'german_high')


@dataclass(frozen=True)
class SettingSpec:
    name: str            # parameter name (ROS style, dots for groups)
    default: object
    description: str
    unit: str = ''
    min: float = None
    max: float = None
    choices: tuple = None
    read_only: bool = False

    @property
    def shown_unit(self):
        """The unit as messages and descriptors show it: '' for none and for the dimensionless '1'
        ('0 to 1000', not '0 to 1000 1')."""
        return '' if self.unit in ('', '1') else self.unit


# Wheel polygonisation (periodic out-of-roundness): the tread radius deviates by A·cos(N·θ) at axle angle θ
# (loco_vib/model/wheel_rail.py, tread_gap). Chinese high-speed wheels show dominant orders 10-30 (wavelengths
# 90-288 mm, 100-178 mm the most severe) in a survey of 30 500 wheels ("Analysis of Polygonal Wear
# Characteristics of Chinese High-Speed Train Wheels", J. Southwest Jiaotong Univ.,
# doi:10.3969/j.issn.0258-2724.20210777; review: Tao, Wen, Jin, Yang, "Polygonisation of railway wheels: a
# critical review", Railway Engineering Science 28(4), 2020, doi:10.1007/s40534-020-00222-x). The default
# order 20 is from that range; the order limit 40 (wavelength 72 mm on the 920 mm wheel, ~5 contact-patch
# lengths: the point contact here has no contact filter) and the amplitude limit 0.3 mm (beyond the ~0.1 mm
# roughness of severe polygons) are assumed.
POLYGON_ORDER_RANGE = (1, 40)
POLYGON_AMPLITUDE_MAX_MM = 0.3


def _polygon_specs(wheel):
    """The polygon amplitude (a severity) and order (the worn wheel's shape) of ``wheel``."""
    side = wheel.split('_', 1)[1]
    return (
        SettingSpec(f'fault.{wheel}.polygon_amplitude_mm', 0.0,
                    f'Radius amplitude A of a polygonal (out-of-round) {side} wheel tread, A·cos(N·θ) (0 = round)',
                    'mm', 0.0, POLYGON_AMPLITUDE_MAX_MM),
        SettingSpec(f'fault.{wheel}.polygon_order', 20,
                    f'Order N of the {side} wheel\'s polygon: waves round the tread, excites N × wheel speed',
                    '1', *POLYGON_ORDER_RANGE),
    )


# Fault parameters: fault.<point>.<kind>; severity in physical units, 0 = no fault.
FAULT_SPECS = (
    SettingSpec('fault.bearing_left.outer_race_depth_mm', 0.0,
                'Outer-race spall depth on the left axle-box bearing (0 = healthy)', 'mm', 0.0, 0.5),
    SettingSpec('fault.bearing_left.inner_race_depth_mm', 0.0,
                'Inner-race spall depth on the left axle-box bearing (0 = healthy)', 'mm', 0.0, 0.5),
    SettingSpec('fault.bearing_left.roller_depth_mm', 0.0,
                'Roller spall depth on one roller of the left axle-box bearing (0 = healthy)', 'mm', 0.0, 0.5),
    SettingSpec('fault.bearing_right.outer_race_depth_mm', 0.0,
                'Outer-race spall depth on the right axle-box bearing (0 = healthy)', 'mm', 0.0, 0.5),
    SettingSpec('fault.bearing_right.inner_race_depth_mm', 0.0,
                'Inner-race spall depth on the right axle-box bearing (0 = healthy)', 'mm', 0.0, 0.5),
    SettingSpec('fault.bearing_right.roller_depth_mm', 0.0,
                'Roller spall depth on one roller of the right axle-box bearing (0 = healthy)', 'mm', 0.0, 0.5),
    SettingSpec('fault.bearing_left.defect_width_mm', 4.0,
                'Circumferential width of left-bearing defects', 'mm', 0.1, 30.0),
    SettingSpec('fault.bearing_right.defect_width_mm', 4.0,
                'Circumferential width of right-bearing defects', 'mm', 0.1, 30.0),
    SettingSpec('fault.gear.tooth_crack_loss', 0.0,
                'Mesh-stiffness loss of one cracked pinion tooth, fraction of that tooth\'s stiffness', '1',
                0.0, 0.9),
    SettingSpec('fault.wheel_left.flat_length_mm', 0.0, 'Length of a flat on the left wheel tread (0 = none)',
                'mm', 0.0, 100.0),
    SettingSpec('fault.wheel_right.flat_length_mm', 0.0, 'Length of a flat on the right wheel tread (0 = none)',
                'mm', 0.0, 100.0),
) + tuple(spec for side in ('left', 'right') for spec in _polygon_specs(f'wheel_{side}'))

# The fault parameters that shape a fault (a spall's width, a polygon's order); the others are a severity
# (0 = healthy).
FAULT_SHAPE_SUFFIXES = ('defect_width_mm', 'polygon_order')
FAULT_SEVERITY_SPECS = tuple(s for s in FAULT_SPECS if not s.name.endswith(FAULT_SHAPE_SUFFIXES))

# The measure and unit that end a fault parameter's name; what is left is the fault kind.
_FAULT_MEASURE = re.compile(r'_(depth|length|loss|amplitude)(_[a-z0-9]+)?$')


# Sensor and data faults as the scorer and the labels name them: the parameter's last part -> kind
# (no unit; ``spike_amplitude_m_s2`` only shapes the spike train and is no fault of its own).
SENSOR_FAULT_KINDS = {'dropout': 'dropout', 'stuck': 'stuck', 'spike_rate_hz': 'spikes', 'gain': 'gain',
                      'bias_m_s2': 'bias', 'extra_noise_m_s2': 'extra_noise',
                      'block_loss_probability': 'block_loss', 'time_offset_ms': 'time_offset',
                      'sign_flip': 'sign_flip'}


def fault_kind(parameter):
    """Fault kind of a fault parameter or ground-truth label, as the CLI and the scorer name it.

    Mechanical: the last part of the name without its measure and unit
    ('fault.bearing_left.outer_race_depth_mm' -> 'outer_race', 'gear.tooth_crack_loss' -> 'tooth_crack').
    Sensor: ``SENSOR_FAULT_KINDS`` ('sensor.wheel_right.block_loss_probability' -> 'block_loss').
    A name without such an ending is its own kind."""
    last = parameter.rsplit('.', 1)[-1]
    if last in SENSOR_FAULT_KINDS:
        return SENSOR_FAULT_KINDS[last]
    return _FAULT_MEASURE.sub('', last)


def fault_location(label):
    """The component or measurement point a fault parameter or ground-truth label belongs to:
    'fault.bearing_left.outer_race_depth_mm' and 'bearing_left.outer_race_depth_mm' -> 'bearing_left',
    'sensor.wheel_right.gain' -> 'wheel_right'; '' for a bare name."""
    parts = label.split('.')
    if parts[0] in ('fault', 'sensor') and len(parts) > 2:
        parts = parts[1:]
    return parts[0] if len(parts) > 1 else ''


# Sensor and data faults: sensor.<point>.<kind>, applied by the sensor chain (loco_vib.sim.sensors)
# after the integrator. Points are the measurement points of the shipped machine files.
SENSOR_POINTS = ('bearing_left', 'bearing_right', 'wheel_left', 'wheel_right')


def _sensor_specs(point):
    p = f'sensor.{point}.'
    return (
        SettingSpec(p + 'dropout', False, f'No messages on the {point} topic while true (broken cable)', ''),
        SettingSpec(p + 'stuck', False, f'The {point} output holds its last value (stuck sensor or DAQ channel)', ''),
        SettingSpec(p + 'spike_rate_hz', 0.0, f'Mean rate of EMI spikes on {point} (Poisson; 0 = none)', 'Hz',
                    0.0, 2000.0),
        SettingSpec(p + 'spike_amplitude_m_s2', 500.0, f'Height of each EMI spike on {point} (random sign)',
                    'm/s^2', 0.0, 1.0e5),
        SettingSpec(p + 'gain', 1.0, f'Gain of the {point} channel (1 = nominal; drifted sensitivity)', '1',
                    0.0, 10.0),
        SettingSpec(p + 'bias_m_s2', 0.0, f'DC offset added to the {point} channel', 'm/s^2', -1000.0, 1000.0),
        SettingSpec(p + 'extra_noise_m_s2', 0.0, f'RMS of white noise added to {point} (loose mount)', 'm/s^2',
                    0.0, 1000.0),
        SettingSpec(p + 'block_loss_probability', 0.0, f'Probability that a {point} message is lost', '1',
                    0.0, 1.0),
        SettingSpec(p + 'time_offset_ms', 0.0, f'Shift of the {point} stamps (clock skew between DAQ boards)',
                    'ms', -1000.0, 1000.0),
        SettingSpec(p + 'sign_flip', False, f'{point} sensor mounted upside down (lateral and vertical negated)',
                    ''),
    )


SENSOR_SPECS = tuple(spec for point in SENSOR_POINTS for spec in _sensor_specs(point))
SENSOR_NOMINAL = {'gain': 1.0}   # kinds whose "no fault" value is not 0/false

SETTING_SPECS = (
    SettingSpec('speed_rpm', 3200.0, 'Motor (pinion) shaft speed set-point', 'rpm', 0.0, 4500.0),
    SettingSpec('speed_ramp_rpm_per_s', 500.0, 'Rate at which the motor speed follows a new set-point',
                'rpm/s', 1.0, 20000.0),
    SettingSpec('torque_nm', 2000.0, 'Motor (input) torque; the axle carries torque x z2/z1', 'N*m', 0.0, 10000.0),
    SettingSpec('excitation.random_force_n', 500.0,
                'Amplitude F of the random vertical wheel-rail force F*rand (paper sec. 4.2); 0 = off', 'N',
                0.0, 20000.0),
    SettingSpec('excitation.track_irregularity', 'none',
                'Vertical track irregularity PSD entering the wheel-rail deformation', '',
                choices=TRACK_IRREGULARITY_LEVELS),
    SettingSpec('excitation.mesh_stiffness_variation', True,
                'Time-varying mesh stiffness k_m(t) on (False = mean stiffness only)', ''),
) + FAULT_SPECS + SENSOR_SPECS

SPECS_BY_NAME = {s.name: s for s in SETTING_SPECS}


class SettingError(ValueError):
    """A setting value outside its limits or of the wrong type; the message names both."""


def check_limits(spec, value):
    """``value`` (a number) if it lies within the spec's min and max, else SettingError naming the limit
    in the spec's unit (``torque_nm: -5 N*m is below the minimum 0 N*m``; a dimensionless '1' is not shown)."""
    unit = f' {spec.shown_unit}' if spec.shown_unit else ''
    if spec.min is not None and value < spec.min:
        raise SettingError(f'{spec.name}: {value:g}{unit} is below the minimum {spec.min:g}{unit}')
    if spec.max is not None and value > spec.max:
        raise SettingError(f'{spec.name}: {value:g}{unit} is above the maximum {spec.max:g}{unit}')
    return value


def check_spec_value(spec, value):
    """``value`` converted to the type of ``spec.default`` (bool, int, float, str) and within its
    min/max and choices, else SettingError naming the spec and the limit. The one rule of every
    SettingSpec table: the simulator's settings, the nodes' own parameters and the monitor's sensor
    check (``loco_vib.monitor.sensor_check.SENSOR_CHECK_SPECS``) whether set as a ROS parameter or
    in code."""
    name, default = spec.name, spec.default
    if isinstance(default, bool):   # before int: bool is an int subclass
        if not isinstance(value, bool):
            raise SettingError(f'{name}: must be true or false, got {value!r}')
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingError(f'{name}: must be an integer, got {value!r}')
    elif isinstance(default, float):
        kind = f'a number in {spec.shown_unit}' if spec.shown_unit else 'a number'
        value = finite_number(name, value, kind=kind, error=SettingError)
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise SettingError(f'{name}: must be a string, got {value!r}')
        if spec.choices and value not in spec.choices:
            raise SettingError(f'{name}: must be one of {"|".join(spec.choices)}, got {value!r}')
        return value
    else:
        raise SettingError(f'{name}: unsupported type')
    return check_limits(spec, value)


class SpecLimits:
    """Base of a dataclass of limits whose fields are the SettingSpecs ``SPECS`` named ``PREFIX<field>``
    (the monitor's ``sensor_check.*`` and ``long_record.*``): each spec'd field is checked by
    check_spec_value at construction (SettingError naming ``PREFIX<field>`` and the limit; frozen
    dataclasses too), and ``from_parameters`` builds one from ROS-style parameter values. One rule
    for every such table, whether set as a parameter or in code."""

    PREFIX = ''
    SPECS = ()

    def __post_init__(self):
        n = len(self.PREFIX)
        for spec in self.SPECS:
            name = spec.name[n:]
            object.__setattr__(self, name, check_spec_value(spec, getattr(self, name)))

    @classmethod
    def from_parameters(cls, values):
        """Settings from {``PREFIX<field>``: value} (a node's parameters, a command's options); other
        names are ignored, the rest keep their defaults."""
        from dataclasses import fields
        names = {f.name for f in fields(cls)}
        n = len(cls.PREFIX)
        return cls(**{k[n:]: v for k, v in values.items() if k.startswith(cls.PREFIX) and k[n:] in names})


RELIABLE_DEPTH = 50          # history depth of the node's streams with reliable_streams


def node_specs(config_default, seed_default=0):
    """Parameters of the simulator node itself, not simulation settings (so not scriptable in a
    scenario); here, without ROS, so that the scenario loader can say so."""
    return (
        SettingSpec('real_time_factor', 1.0,
                    'Simulation time per wall-clock time; 0 = as fast as possible', '1', 0.0, 1000.0),
        SettingSpec('sample_rate_hz', 20000.0, 'Output sample rate (start-up only)', 'Hz', SAMPLE_RATE_HZ.lo,
                    SAMPLE_RATE_HZ.hi, read_only=True),
        SettingSpec('block_size', 1000, 'Samples per published block (start-up only)', 'samples', BLOCK_SIZE.lo,
                    BLOCK_SIZE.hi, read_only=True),
        SettingSpec('seed', seed_default, 'Seed of the random excitation, used at start-up and by ~/reset', '',
                    SEED.lo, SEED.hi),
        SettingSpec('publish_clock', False, 'Publish the simulation time on /clock', ''),
        SettingSpec('reliable_streams', False,
                    'Stream QoS: false = sensor data (best effort, depth 5), true = reliable depth '
                    f'{RELIABLE_DEPTH} (start-up only)', '', read_only=True),
        SettingSpec('config', config_default, 'Model configuration file (YAML), start-up only', '',
                    read_only=True),
        SettingSpec('scenario', '', 'Scenario file (YAML) played from the first block; empty = none '
                    '(start-up only)', '', read_only=True),
        SettingSpec('scenario_loop', False, 'At the end of the scenario start it again (seed + pass) '
                    'instead of holding its final state', ''),
    )


def node_parameter_note(name):
    """Why ``name``, a parameter of the simulator node itself, is no simulation setting; None when it
    is none of the node's parameters (`loco-vib param list` shows them beside the settings)."""
    spec = {s.name: s for s in node_specs('')}.get(name)
    if spec is None:
        return None
    if spec.read_only:
        return 'read-only (start-up) parameter of the simulator, not a run-time setting'
    return 'a parameter of the simulator node, not a simulation setting'


def unknown_setting(name):
    """Why ``name`` is not in the settings table: one text for scenarios, `simulate --set` and dataset
    SPECs."""
    return node_parameter_note(name) or 'unknown setting'


def validate_setting(name, value):
    """Return the value converted to the spec's type, or raise SettingError naming the limit."""
    spec = SPECS_BY_NAME.get(name)
    if spec is None:
        raise SettingError(f'{name}: {unknown_setting(name)}')
    return check_spec_value(spec, value)


@dataclass(frozen=True)
class SimulationSettings:
    """Validated run-time settings (all SI except the rpm/mm user-facing names, which keep their unit)."""

    values: dict = field(default_factory=lambda: {s.name: s.default for s in SETTING_SPECS})

    def __getitem__(self, name):
        return self.values[name]

    def updated(self, **changes):
        """A copy with ``changes`` (names with dots written as in SETTING_SPECS, passed via **{...})."""
        new = dict(self.values)
        for k, v in changes.items():
            new[k] = validate_setting(k, v)
        return replace(self, values=new)

    def active_faults(self):
        """Faults with non-zero severity: list of dicts {point, kind, parameter, value, unit}."""
        out = []
        for spec in FAULT_SEVERITY_SPECS:
            v = self.values[spec.name]
            if v:
                _, point, kind = spec.name.split('.', 2)
                out.append({'point': point, 'kind': kind, 'parameter': spec.name, 'value': v, 'unit': spec.unit})
        return out

    def active_sensor_faults(self):
        """Sensor and data faults away from nominal: list of dicts {point, kind, parameter, value, unit,
        label}; ``label`` is the parameter name. A spike train counts only with rate and amplitude > 0."""
        out = []
        for spec in SENSOR_SPECS:
            _, point, kind = spec.name.split('.', 2)
            v = self.values[spec.name]
            if kind == 'spike_amplitude_m_s2' or v == SENSOR_NOMINAL.get(kind, spec.default):
                continue
            if kind == 'spike_rate_hz' and not self.values[f'sensor.{point}.spike_amplitude_m_s2']:
                continue
            out.append({'point': point, 'kind': kind, 'parameter': spec.name, 'value': v, 'unit': spec.unit,
                        'label': spec.name})
        return out


GROUND_TRUTH_SETTINGS = ('excitation.random_force_n', 'excitation.track_irregularity',
                         'excitation.mesh_stiffness_variation', 'speed_rpm', 'torque_nm')


def ground_truth(settings, block=None):
    """(message, values) describing the injected faults and excitation: the published ground truth.

    ``block`` (a SampleBlock) supplies the faults and excitation actually simulated in it; without one
    the settings are used. Values are plain scalars keyed by setting name (plus ``<point>.<kind>.onset_s``).
    """
    faults = block.faults if block is not None and block.faults else settings.active_faults()
    sensor_faults = block.sensor_faults if block is not None else settings.active_sensor_faults()
    faults = list(faults) + list(sensor_faults)
    values = {spec.name: settings[spec.name] for spec in FAULT_SPECS + SENSOR_SPECS}
    for name in GROUND_TRUTH_SETTINGS:
        values[name] = settings[name]
    if block is not None:
        for k, v in (block.excitation or {}).items():
            values[f'block.excitation.{k}'] = v
        for point, info in (block.sensor_state or {}).items():
            for k, v in info.items():
                values[f'sensor.{point}.chain.{k}'] = v
    parts = []
    for f in faults:
        label = f.get('label') or f"{f.get('point', '?')}.{f.get('kind', '?')}"
        sev = f.get('value', f.get('severity', ''))
        parts.append(f"{label}={sev:g} {f.get('unit', '')}".strip()
                     if isinstance(sev, (int, float)) and not isinstance(sev, bool)
                     else f'{label}={sev}')
        if 'onset_s' in f:
            values[f'{label}.onset_s'] = f['onset_s']
    message = ('active: ' + ', '.join(parts)) if parts else 'no faults'
    return message, values
