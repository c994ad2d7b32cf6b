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
± k·f_axle (gear faults). Wheel flat: one impact per wheel (= axle) revolution.
"""
import math
from dataclasses import dataclass, field

BAND_NAMES = (
    'gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x', 'gear_sidebands',
    'bearing_outer_race', 'bearing_inner_race', 'bearing_roller', 'bearing_cage',
    'bearing_resonance', 'wheel_flat',
)
DETERMINISTIC_BANDS = ('gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x')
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
        if int(self.rollers) != self.rollers or self.rollers < 3:
            raise ValueError(f'BearingGeometry.rollers must be an integer >= 3, got {self.rollers!r}')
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
            v = getattr(self, name)
            if int(v) != v or v < 5:
                raise ValueError(f'GearGeometry.{name} must be an integer >= 5, got {v!r}')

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
    motor_to_axle_ratio: axle speed / motor speed; default z1/z2 (a direct drive).
    """

    bearing: BearingGeometry = field(default_factory=BearingGeometry)
    gear: GearGeometry = field(default_factory=GearGeometry)
    bearing_resonance_hz: float = 7717.0 / (2 * math.pi)
    resonance_bandwidth_hz: float = 800.0
    wheel_impacts_per_rev: int = 1
    motor_to_axle_ratio: float = None

    def __post_init__(self):
        if not self.bearing_resonance_hz > 0:
            raise ValueError(f'bearing_resonance_hz must be > 0, got {self.bearing_resonance_hz!r}')
        if not self.resonance_bandwidth_hz > 0:
            raise ValueError(f'resonance_bandwidth_hz must be > 0, got {self.resonance_bandwidth_hz!r}')
        if self.motor_to_axle_ratio is not None and not self.motor_to_axle_ratio > 0:
            raise ValueError(f'motor_to_axle_ratio must be > 0, got {self.motor_to_axle_ratio!r}')

    @property
    def axle_per_motor(self):
        return self.gear.ratio if self.motor_to_axle_ratio is None else float(self.motor_to_axle_ratio)


@dataclass(frozen=True)
class Term:
    """One spectral line searched for a band: centre in axle orders and the slip tolerance that applies."""

    order: float
    slips: bool = True      # bearing kinematics slip (search ±tolerance); shaft-locked lines do not


@dataclass(frozen=True)
class BandSpec:
    name: str
    domain: str             # 'spectrum' (order spectrum), 'envelope' (squared-envelope spectrum), 'band'
    order: float            # characteristic order (axle orders) reported as freq_hz
    terms: tuple = ()       # lines combined for detection


def band_specs(inputs: CatalogueInputs, harmonics=3):
    """The catalogue in axle orders: name -> BandSpec (speed independent)."""
    b, g = inputs.bearing, inputs.gear
    gmf, fp = g.mesh_order, g.pinion_order
    ftf, bpfo, bpfi, bsf = b.ftf_order, b.bpfo_order, b.bpfi_order, b.bsf_order
    specs = {
        'gear_mesh': BandSpec('gear_mesh', 'spectrum', gmf, (Term(gmf, False),)),
        'gear_mesh_2x': BandSpec('gear_mesh_2x', 'spectrum', 2 * gmf, (Term(2 * gmf, False),)),
        'gear_mesh_3x': BandSpec('gear_mesh_3x', 'spectrum', 3 * gmf, (Term(3 * gmf, False),)),
        # sidebands: the pinion family (m·GMF ± k·fp) and the gear family (m·GMF ± k·1), k = 1..3
        'gear_sidebands': BandSpec('gear_sidebands', 'spectrum', fp, tuple(
            Term(m * gmf + s * k * fam, False) for fam in (fp, 1.0) for m in (1, 2, 3)
            for k in (1, 2, 3) for s in (-1, 1))),
        'bearing_outer_race': BandSpec('bearing_outer_race', 'envelope', bpfo, tuple(
            Term(h * bpfo) for h in range(1, harmonics + 1))),
        'bearing_inner_race': BandSpec('bearing_inner_race', 'envelope', bpfi, tuple(
            Term(h * bpfi) for h in range(1, harmonics + 1)) + tuple(
            Term(h * bpfi + s) for h in (1, 2) for s in (-1.0, 1.0))),
        'bearing_roller': BandSpec('bearing_roller', 'envelope', 2 * bsf, (
            Term(bsf), Term(2 * bsf), Term(4 * bsf), Term(2 * bsf - ftf), Term(2 * bsf + ftf))),
        'bearing_cage': BandSpec('bearing_cage', 'envelope', ftf, tuple(
            Term(h * ftf) for h in range(1, harmonics + 1))),
        'bearing_resonance': BandSpec('bearing_resonance', 'band', 0.0),
        'wheel_flat': BandSpec('wheel_flat', 'spectrum', float(inputs.wheel_impacts_per_rev)),
    }
    return specs


def band_frequencies(inputs: CatalogueInputs, axle_hz: float):
    """Characteristic frequency of every band in Hz at the given axle speed (resonance: its centre)."""
    out = {}
    for name, spec in band_specs(inputs).items():
        out[name] = inputs.bearing_resonance_hz if name == 'bearing_resonance' else spec.order * axle_hz
    return out


def catalogue_inputs_from_config(machine_config, bearing='axle_box', **overrides):
    """Build CatalogueInputs from the project's machine configuration.

    Accepts the config dataclass of ``loco_vib.config.schema`` or a plain nested dict (e.g. the YAML
    mapping). Reads the axle-box bearing geometry (rollers, roller_diameter, pitch_diameter,
    contact_angle_deg, rows), the gear teeth and, when the config gives them, the bearing resonance.
    ``overrides`` are passed to CatalogueInputs (e.g. resonance_bandwidth_hz).
    """
    from loco_vib.monitor.config_adapter import read_catalogue_fields
    fields = read_catalogue_fields(machine_config, bearing=bearing)
    fields.update(overrides)
    return CatalogueInputs(**fields)
