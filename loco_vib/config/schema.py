"""Machine description: dataclasses for the YAML config (SI units throughout).

Axis convention used by the whole package: x = axial (along the shafts), y = horizontal,
perpendicular to the shafts, z = vertical (up). Each shaft node has 6 DOF in the order
(u_x, u_y, u_z, θ_x, θ_y, θ_z): axial, lateral, vertical translation, torsion, and the two
bending rotations. "Lateral" in published data means y.
"""
from dataclasses import dataclass, field
from typing import Optional


@dataclass
class Material:
    name: str
    youngs_modulus: float     # Pa
    shear_modulus: float      # Pa
    density: float            # kg/m³


@dataclass
class Segment:
    length: float             # m
    outer_diameter: float     # m
    inner_diameter: float     # m
    elements: int
    material: Optional[str] = None   # defaults to the shaft's material


@dataclass
class Component:
    """Anything placed on a shaft at an axial position (m from the shaft's left end)."""
    kind: str                 # wheel | gear | bearing | disk | point_mass
    name: str
    position: float           # m
    mass: float = 0.0         # kg (for a bearing: see BearingSpec.housing_mass)
    polar_inertia: float = 0.0       # kg·m², about the shaft axis
    diametral_inertia: float = 0.0   # kg·m², about a diameter


@dataclass
class WheelSpec(Component):
    radius: float = 0.0       # m, rolling radius


@dataclass
class GearSpec(Component):
    teeth: int = 0
    module: float = 0.0               # m, normal module
    face_width: float = 0.0           # m
    helix_angle_deg: float = 0.0
    pressure_angle_deg: float = 20.0  # normal pressure angle
    eccentricity: float = 0.0         # m, mass eccentricity (unbalance)

    @property
    def pitch_radius(self):
        import math
        return self.module * self.teeth / (2.0 * math.cos(math.radians(self.helix_angle_deg)))

    @property
    def transverse_pressure_angle(self):
        import math
        return math.atan(math.tan(math.radians(self.pressure_angle_deg)) / math.cos(math.radians(self.helix_angle_deg)))

    @property
    def base_radius(self):
        import math
        return self.pitch_radius * math.cos(self.transverse_pressure_angle)

    @property
    def base_helix_angle(self):
        import math
        return math.atan(math.tan(math.radians(self.helix_angle_deg)) * math.cos(self.transverse_pressure_angle))


@dataclass
class BearingSpec(Component):
    """Rolling bearing between the shaft (inner ring) and a housing (outer ring).

    Contact per roller: Q = K_b·δ^(10/9) (line contact), δ = radial/axial approach minus clearance.
    housing_mass = 0 means the outer ring is fixed to ground (e.g. a rigid gearbox casing).
    """
    rollers: int = 0
    roller_diameter: float = 0.0      # m
    pitch_diameter: float = 0.0       # m
    contact_angle_deg: float = 0.0    # row contact angle; rows are mirrored (back-to-back)
    rows: int = 1
    row_spacing: float = 0.0          # m, axial distance between the two rows' load centres
    clearance: float = 0.0            # m, radial clearance (negative = preload)
    contact_stiffness: float = 0.0    # K_b, N/m^(10/9) per roller
    contact_damping: float = 0.0      # N·s/m, viscous damping of the bearing (linear, radial and axial)
    housing_mass: float = 0.0         # kg
    housing_inertia: float = 0.0      # kg·m² (all three axes)
    support_stiffness: tuple = (0.0, 0.0, 0.0)   # N/m housing→ground in x, y, z
    support_damping: tuple = (0.0, 0.0, 0.0)     # N·s/m housing→ground in x, y, z
    support_rotational_stiffness: float = 0.0    # N·m/rad housing→ground, all three rotations


@dataclass
class Shaft:
    name: str
    material: str
    segments: list
    speed_ratio: float = 1.0          # spin speed / motor speed (signed: meshing gears turn opposite)
    y: float = 0.0                    # m, position of the shaft axis in the y-z plane
    z: float = 0.0
    x_offset: float = 0.0             # m, axial position of the shaft's left end in the global frame
    components: list = field(default_factory=list)

    @property
    def length(self):
        return sum(s.length for s in self.segments)


@dataclass
class MeshStiffnessShape:
    kind: str = 'rectangular'         # rectangular | fourier | constant
    contact_ratio: float = 1.6        # for rectangular: fraction of the period with one more tooth pair
    amplitude: float = 0.1            # for fourier: relative amplitude of the harmonics
    harmonics: tuple = (1.0, 0.3, 0.1)  # for fourier: relative weights of harmonics 1..n
    smoothing_harmonics: int = 15     # rectangular wave as a Fourier series of this many terms


@dataclass
class GearMesh:
    name: str
    pinion: str                       # gear component names
    gear: str
    mean_stiffness: float             # N/m along the line of action
    damping_ratio: float = 0.05       # of the mesh's equivalent torsional mode; or damping given directly
    damping: Optional[float] = None   # N·s/m
    shape: MeshStiffnessShape = field(default_factory=MeshStiffnessShape)
    backlash: float = 0.0             # m, total backlash along the line of action (0 = none)
    transmission_error: float = 0.0   # m, amplitude of a sinusoidal static transmission error at f_m


@dataclass
class WheelRail:
    wheels: list                      # wheel component names
    axle_load: float                  # N, total vertical rail force of the wheelset
    hertz_G: Optional[float] = None   # m/N^(2/3); None → 4.57e-8·R^(-0.149)
    creep_longitudinal: float = 0.0   # N, Kalker f11 (linear creep coefficient)
    creep_lateral: float = 0.0        # N, Kalker f22
    contact_damping: float = 0.0      # N·s/m, vertical


@dataclass
class Damping:
    ratio: float = 0.02               # Rayleigh damping ratio at f_low and f_high
    f_low: float = 50.0               # Hz
    f_high: float = 3000.0            # Hz


@dataclass
class Excitation:
    random_force: float = 500.0       # N, paper's F = 500·rand
    random_force_bandwidth: float = 2000.0  # Hz, the random force is a band-limited (spline) signal
    track_irregularity: str = 'none'  # none | german_low | german_high
    mesh_stiffness_variation: bool = True
    roller_slip: float = 0.015        # rms fraction of the roller spacing: per-roller offsets and cage-phase jitter


@dataclass
class Operating:
    motor_speed_rpm: float = 3200.0
    torque: float = 2000.0            # N·m, motor torque
    gravity: float = 9.81             # m/s²


@dataclass
class MeasurementPoint:
    name: str
    component: str                    # a wheel or bearing (housing) component


SENSOR_MODELS = ('ideal', 'iepe')


@dataclass
class SensorSpec:
    """Measurement chain of one point: accelerometer + DAQ channel (see loco_vib.sim.sensors).

    Defaults are typical of an industrial IEPE accelerometer on an axle box (10 mV/g, ±500 g class,
    e.g. PCB 352C03 / IMI 603 series data sheets) read by a 24-bit delta-sigma DAQ (NI 9234 class);
    ``model = 'ideal'`` ignores them all and passes the true acceleration through.
    """
    model: str = 'ideal'                     # ideal | iepe
    sensitivity_tolerance: float = 0.05      # 1, half-width of the uniform sensitivity error (±5 %)
    noise_density_m_s2_rthz: float = 5.0e-5  # m/s²/√Hz, sensor + DAQ broadband noise (0.5 mg rms over 10 kHz)
    highpass_hz: float = 0.5                 # Hz, -3 dB corner of the AC coupling (1st order)
    resonance_hz: float = 50000.0            # Hz, mounted resonance (stud mount)
    resonance_damping: float = 0.02          # 1, damping ratio of the mounted resonance (Q = 25)
    antialias_fraction: float = 0.45         # alias-free bandwidth / sample rate (flat passband edge)
    antialias_taps: int = 65                 # FIR length; group delay (taps-1)/2 samples
    range_g: float = 500.0                   # g, full scale (±); beyond it the output clips
    adc_bits: int = 24                       # quantisation step 2·range / 2^bits
    dc_offset_m_s2: float = 0.03             # m/s², residual DAQ offset after the AC coupling


@dataclass
class MachineConfig:
    materials: dict
    shafts: list
    meshes: list = field(default_factory=list)
    wheel_rail: Optional[WheelRail] = None
    damping: Damping = field(default_factory=Damping)
    excitation: Excitation = field(default_factory=Excitation)
    operating: Operating = field(default_factory=Operating)
    measurement_points: list = field(default_factory=list)
    sensors: dict = field(default_factory=dict)    # point name -> SensorSpec (absent point: ideal)
    source: str = ''

    def component(self, name):
        """(shaft, component) for a component name; KeyError if absent."""
        for shaft in self.shafts:
            for comp in shaft.components:
                if comp.name == name:
                    return shaft, comp
        raise KeyError(name)

    def components_of_kind(self, kind):
        return [(s, c) for s in self.shafts for c in s.components if c.kind == kind]
