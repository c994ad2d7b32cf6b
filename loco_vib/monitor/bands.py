"""Band catalogue: the characteristic frequencies of the drivetrain from shaft speeds and geometry.

Everything here is in *orders of the axle* (the wheelset shaft carrying the gear, the wheels and
the inner rings of the axle-box bearings) and converted to Hz with the axle speed. The monitor
resamples each window in axle angle, so an order is a fixed spectral line however the speed
varies.

Bearing kinematics (outer ring stationary in the axle box, inner ring on the axle at f_r):
    FTF  = f_r/2 · (1 − d/D·cos α)        cage
    BPFO = N · FTF                         outer race (= varying-compliance frequency N·f_cage)
    BPFI = N f_r/2 · (1 + d/D·cos α)       inner race
    BSF  = D f_r/(2d) · (1 − (d/D·cos α)²) roller spin; a roller defect hits both races → 2×BSF
Gears: mesh GMF = z1·f_pinion = z2·f_axle; sidebands at m·GMF ± k·f_pinion (pinion faults) and
± k·f_axle (gear faults). Wheel flat: one impact per wheel (= axle) revolution. Wheel polygon (periodic
out-of-roundness of order N): a line at N axle orders, N searched over ``polygon_orders``.
"""
import math
from dataclasses import dataclass, field

from loco_vib.config.limits import GEAR_TEETH, ROLLERS

BAND_NAMES = (
    'gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x', 'gear_sidebands',
    'bearing_outer_race', 'bearing_inner_race', 'bearing_roller', 'bearing_cage',
    'bearing_resonance', 'wheel_flat', 'wheel_polygon',
)
DETERMINISTIC_BANDS = ('gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x')
# Bands whose lines a healthy machine holds too, judged only against thresholds or a healthy baseline: the
# mesh harmonics, and the integer axle orders a polygon is searched on (a healthy run carries synchronous
# lines there, z up to ~100 over the floor at 3200 rpm).
BASELINE_ONLY_BANDS = DETERMINISTIC_BANDS + ('wheel_polygon',)
ENVELOPE_BANDS = ('bearing_outer_race', 'bearing_inner_race', 'bearing_roller', 'bearing_cage')


@dataclass(frozen=True)
class BearingGeometry:
    """Rolling-element bearing geometry (per row; rows only matter for documentation/contact models).

    roller_diameter_m: (mean) roller diameter d; pitch_diameter_m: pitch diameter D (for tapered rollers
    at roller mid-length); contact_angle_deg: α (cup/outer-raceway angle for tapered rollers).
    """

    rollers: int = 17
    roller_diameter_m: float = 0.034
    pitch_diameter_m: float = 0.225
    contact_angle_deg: float = 0.0
    rows: int = 2

    def __post_init__(self):
        ROLLERS.check('BearingGeometry.rollers', self.rollers)
        if not (0 < self.roller_diameter_m < self.pitch_diameter_m):
            raise ValueError('BearingGeometry needs 0 < roller_diameter_m < pitch_diameter_m, got '
                             f'd={self.roller_diameter_m!r}, D={self.pitch_diameter_m!r}')
        if not (0 <= self.contact_angle_deg < 90):
            raise ValueError(f'BearingGeometry.contact_angle_deg must be in [0, 90), got {self.contact_angle_deg!r}')
        if int(self.rows) != self.rows or self.rows < 1:
            raise ValueError(f'BearingGeometry.rows must be a positive integer, got {self.rows!r}')

    @property
    def _ratio(self):
        return self.roller_diameter_m / self.pitch_diameter_m * math.cos(math.radians(self.contact_angle_deg))

    # orders per revolution of the inner ring (outer ring fixed)
    @property
    def ftf_order(self):
        return 0.5 * (1.0 - self._ratio)

    @property
    def bpfo_order(self):
        return self.rollers * self.ftf_order

    @property
    def bpfi_order(self):
        return 0.5 * self.rollers * (1.0 + self._ratio)

    @property
    def bsf_order(self):
        return self.pitch_diameter_m / (2.0 * self.roller_diameter_m) * (1.0 - self._ratio ** 2)


@dataclass(frozen=True)
class GearGeometry:
    pinion_teeth: int = 14
    gear_teeth: int = 63

    def __post_init__(self):
        for name in ('pinion_teeth', 'gear_teeth'):
            GEAR_TEETH.check(f'GearGeometry.{name}', getattr(self, name))

    @property
    def ratio(self):
        """Axle speed / pinion (motor) speed = z1/z2."""
        return self.pinion_teeth / self.gear_teeth

    @property
    def pinion_order(self):
        """Pinion shaft rate in axle orders = z2/z1."""
        return self.gear_teeth / self.pinion_teeth

    @property
    def mesh_order(self):
        """Mesh frequency in axle orders = z2."""
        return float(self.gear_teeth)

    @property
    def common_period_revs(self):
        """Axle revolutions after which pinion and axle are both back in phase (z1/gcd(z1, z2))."""
        return self.pinion_teeth // math.gcd(self.pinion_teeth, self.gear_teeth)


@dataclass(frozen=True)
class CatalogueInputs:
    """Everything the band catalogue needs besides the speed.

    bearing_resonance_hz / resonance_bandwidth_hz: the structural resonance excited by bearing impacts
    (paper: ω_n = 7717 rad/s = 1228 Hz) and the demodulation bandwidth used around it.
    wheel_impacts_per_rev: impacts per wheel revolution for the wheel-flat band (1 = one flat).
    polygon_orders: (lowest, highest) polygon order searched by the wheel-polygon band (integers; 10-40 by
    default: dominant orders of high-speed wheels are 10-30, lower ones sit among the gear's own lines).
    motor_to_axle_ratio: axle speed / motor speed; default z1/z2 (a direct drive).
    """

    bearing: BearingGeometry = field(default_factory=BearingGeometry)
    gear: GearGeometry = field(default_factory=GearGeometry)
    bearing_resonance_hz: float = 7717.0 / (2 * math.pi)
    resonance_bandwidth_hz: float = 800.0
    wheel_impacts_per_rev: int = 1
    polygon_orders: tuple = (10, 40)
    motor_to_axle_ratio: float = None

    def __post_init__(self):
        if not self.bearing_resonance_hz > 0:
            raise ValueError(f'bearing_resonance_hz must be > 0, got {self.bearing_resonance_hz!r}')
        if not self.resonance_bandwidth_hz > 0:
            raise ValueError(f'resonance_bandwidth_hz must be > 0, got {self.resonance_bandwidth_hz!r}')
        lo, hi = self.polygon_orders
        if not (isinstance(lo, int) and isinstance(hi, int) and 2 <= lo < hi):
            raise ValueError(f'polygon_orders must be integers 2 <= lo < hi, got {self.polygon_orders!r}')
        if self.motor_to_axle_ratio is not None and not self.motor_to_axle_ratio > 0:
            raise ValueError(f'motor_to_axle_ratio must be > 0, got {self.motor_to_axle_ratio!r}')

    @property
    def axle_per_motor(self):
        return self.gear.ratio if self.motor_to_axle_ratio is None else float(self.motor_to_axle_ratio)


@dataclass(frozen=True)
class Term:
    """One spectral line searched for a band, at h × (band order) + shift (axle orders).

    slips: bearing kinematics slip (the h × order part is searched within ±tolerance); shaft-locked
    lines (gears, wheel, sideband spacings at shaft rate) do not slip.
    """

    h: float
    shift: float = 0.0
    slips: bool = True

    def order(self, fundamental):
        return self.h * fundamental + self.shift


@dataclass(frozen=True)
class BandSpec:
    name: str
    domain: str             # 'spectrum' (order spectrum), 'envelope' (squared-envelope spectrum), 'band', 'comb'
    order: float            # characteristic order (axle orders) reported as freq_hz
    terms: tuple = ()       # lines combined for detection


def band_specs(inputs: CatalogueInputs, harmonics=3):
    """The catalogue in axle orders: name -> BandSpec (speed independent).

    gear_sidebands is given for the pinion family (spacing = pinion order); the monitor also tests
    the gear (axle) family with spacing 1 (see ``sideband_families``).
    """
    b, g = inputs.bearing, inputs.gear
    gmf, fp = g.mesh_order, g.pinion_order
    ftf, bpfo, bpfi, bsf = b.ftf_order, b.bpfo_order, b.bpfi_order, b.bsf_order
    return {
        'gear_mesh': BandSpec('gear_mesh', 'spectrum', gmf, (Term(1, 0, False),)),
        'gear_mesh_2x': BandSpec('gear_mesh_2x', 'spectrum', 2 * gmf, (Term(1, 0, False),)),
        'gear_mesh_3x': BandSpec('gear_mesh_3x', 'spectrum', 3 * gmf, (Term(1, 0, False),)),
        'gear_sidebands': BandSpec('gear_sidebands', 'spectrum', fp, sideband_terms(gmf)),
        'bearing_outer_race': BandSpec('bearing_outer_race', 'envelope', bpfo, tuple(
            Term(h) for h in range(1, harmonics + 1))),
        # inner race: harmonics and the ± shaft-rate sidebands of the load-zone modulation
        'bearing_inner_race': BandSpec('bearing_inner_race', 'envelope', bpfi, tuple(
            Term(h) for h in range(1, harmonics + 1)) + tuple(
            Term(h, s, True) for h in (1, 2) for s in (-1.0, 1.0))),
        # roller: 2×BSF (both races), BSF, 4×BSF and the ± FTF sidebands (load zone at cage rate)
        'bearing_roller': BandSpec('bearing_roller', 'envelope', 2 * bsf, (
            Term(0.5), Term(1), Term(2), Term(1, -ftf), Term(1, ftf))),
        'bearing_cage': BandSpec('bearing_cage', 'envelope', ftf, tuple(
            Term(h) for h in range(1, harmonics + 1))),
        'bearing_resonance': BandSpec('bearing_resonance', 'band', 0.0),
        'wheel_flat': BandSpec('wheel_flat', 'comb', float(inputs.wheel_impacts_per_rev)),
        # the orders polygon_orders are searched (pipeline); a window reports the strongest one's frequency,
        # the catalogue the lowest one's
        'wheel_polygon': BandSpec('wheel_polygon', 'spectrum', float(inputs.polygon_orders[0])),
    }


def sideband_terms(gmf, mesh_harmonics=(1, 2, 3), ks=(1, 2, 3)):
    """Sideband lines m·GMF ± k·spacing as Terms of a band whose fundamental is the spacing."""
    return tuple(Term(s * k, m * gmf, False) for m in mesh_harmonics for k in ks for s in (-1, 1))


def sideband_families(inputs: CatalogueInputs):
    """(family name, spacing order): pinion family (pinion faults) and gear family (gear faults)."""
    return (('pinion', inputs.gear.pinion_order), ('gear', 1.0))


def band_frequencies(inputs: CatalogueInputs, axle_hz: float):
    """Characteristic frequency of every band in Hz at the given axle speed (resonance: its centre)."""
    out = {}
    for name, spec in band_specs(inputs).items():
        out[name] = inputs.bearing_resonance_hz if name == 'bearing_resonance' else spec.order * axle_hz
    return out


def _get(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def catalogue_inputs_from_config(machine_config, bearing=None, **overrides):
    """CatalogueInputs from the machine configuration (``loco_vib.config.schema.MachineConfig``, or
    the equivalent nested dict).

    bearing: the bearing component to monitor (name); default: the first bearing on the axle (the
    shaft carrying the wheels, else the one carrying the mesh's gear). Reads rollers,
    roller_diameter, pitch_diameter, contact_angle_deg, rows; the teeth of the first mesh's pinion
    and gear; and the speed ratio axle/motor from the shafts' speed_ratio (sign ignored).
    ``overrides``: further CatalogueInputs fields (bearing_resonance_hz, resonance_bandwidth_hz, ...).
    A measurement point name is accepted for ``bearing`` when its component is a bearing.
    """
    shafts = list(_get(machine_config, 'shafts', []) or [])
    if not shafts:
        raise ValueError('machine config has no shafts')
    meshes = list(_get(machine_config, 'meshes', []) or [])
    pinion = gear = gear_shaft = None
    if meshes:
        _, pinion = _find_component(shafts, _get(meshes[0], 'pinion'))
        gear_shaft, gear = _find_component(shafts, _get(meshes[0], 'gear'))
    axle = next((sh for sh in shafts if any(_get(c, 'kind') == 'wheel' for c in _components(sh))), gear_shaft)
    if axle is None:
        raise ValueError('machine config: no shaft carries a wheel or the mesh gear (cannot tell the axle)')
    comp = _monitored_bearing(machine_config, shafts, axle, bearing)
    geom = BearingGeometry(rollers=int(_get(comp, 'rollers')), roller_diameter_m=float(_get(comp, 'roller_diameter')),
                           pitch_diameter_m=float(_get(comp, 'pitch_diameter')),
                           contact_angle_deg=float(_get(comp, 'contact_angle_deg', 0.0) or 0.0),
                           rows=int(_get(comp, 'rows', 1) or 1))
    if pinion is not None and gear is not None:
        gg = GearGeometry(pinion_teeth=int(_get(pinion, 'teeth')), gear_teeth=int(_get(gear, 'teeth')))
    else:
        gg = GearGeometry()
    motor = next((sh for sh in shafts if abs(float(_get(sh, 'speed_ratio', 1.0))) == 1.0), shafts[0])
    ratio = abs(float(_get(axle, 'speed_ratio', 1.0))) / abs(float(_get(motor, 'speed_ratio', 1.0)))
    fields = {'bearing': geom, 'gear': gg}
    if abs(ratio - gg.ratio) > 1e-9 * gg.ratio:
        fields['motor_to_axle_ratio'] = ratio
    fields.update(overrides)
    return CatalogueInputs(**fields)


def _components(shaft):
    return list(_get(shaft, 'components', []) or [])


def _find_component(shafts, name):
    """(shaft, component) of the component called ``name``, or (None, None)."""
    for sh in shafts:
        for c in _components(sh):
            if _get(c, 'name') == name:
                return sh, c
    return None, None


def _monitored_bearing(machine_config, shafts, axle, bearing):
    """The bearing component to monitor: ``bearing`` by component or measurement-point name, or the
    axle's first bearing when None; ValueError when there is none."""
    if bearing is None:
        comp = next((c for c in _components(axle) if _get(c, 'kind') == 'bearing'), None)
        if comp is None:
            raise ValueError('machine config: the axle carries no bearing component')
        return comp
    name = bearing
    for mp in _get(machine_config, 'measurement_points', []) or []:
        if _get(mp, 'name') == name:
            name = _get(mp, 'component')
            break
    _, comp = _find_component(shafts, name)
    if comp is None or _get(comp, 'kind') != 'bearing':
        raise ValueError(f'machine config: no bearing component named {bearing!r}')
    return comp
