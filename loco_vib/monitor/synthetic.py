"""Independent test-signal generator with ground truth (not the simulator: plain signal models).

Models (condition_monitoring.md §5; McFadden & Smith 1984; Antoni & Randall 2003):

* localized bearing fault: impacts A_k·h(t − t_k) with h(t) = e^{−ζω_n t} sin(ω_d t) (a damped
  resonance, default 1228 Hz, ζ = 0.05). Impacts are generated in the axle-angle domain: the
  k-th spacing is 2π/o · (1 + mean_slip + slip·ε_k), ε_k ~ N(0, 1) (cumulative random slip), and
  mapped to time through θ(t), so speed profiles are handled. o = BPFO (outer race, constant A),
  BPFI (inner race, A_k from the load zone at the shaft angle of the impact: Stribeck
  q(ψ) = cos(ψ)₊^{10/9}, or 1 + m·cos ψ), 2·BSF (roller, A_k from the load zone at the cage angle,
  i.e. modulated at FTF), FTF (cage, one impact per cage revolution).
* cracked pinion tooth: x_g = Σ_m X_m [1 + a(θ_p)] cos(m z1 θ_p + φ_m + b(θ_p)), a = −α·w, b = β·w,
  w a Hann window one tooth pitch wide, once per pinion revolution.
* wheel flat: one impact per axle revolution (no slip) exciting the wheel on its wheel-rail contact
  (√(k_H/m_w), from the machine config and the model's Hertz law: ``wheel_rail_contact_hz``), the
  coupled axle-box mode (about 900 Hz) and the bearing resonance.
* gear mesh harmonics 1–3× and shaft 1× lines (healthy background), white Gaussian noise,
  optional random single shocks (rail joints).

SNR convention: snr_db = 10·log10(P_fault / P_noise) on the vertical axis over the full band
(0 … fs/2), P the mean square of the fault component alone (for the cracked tooth: of the
difference between the faulty and the healthy gear signal) and of the white noise.
"""
import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from loco_vib.monitor.bands import CatalogueInputs

FAULT_BANDS = {
    'outer_race': 'bearing_outer_race',
    'inner_race': 'bearing_inner_race',
    'roller': 'bearing_roller',
    'cage': 'bearing_cage',
    'gear_crack': 'gear_sidebands',
    'wheel_flat': 'wheel_flat',
}


@dataclass
class Fault:
    """One injected fault. severity: RMS of the fault's vibration in m/s² while active (bearing
    faults, wheel flat; the noise is scaled to it when snr_db is given), or the crack's amplitude
    modulation α (gear_crack; phase modulation β = phase_mod_rad, default α)."""

    kind: str
    severity: float = 1.0
    onset_s: float = 0.0
    slip: float = 0.015
    mean_slip: float = 0.0
    load_zone: str = 'stribeck'        # 'stribeck' | 'cosine' | 'none'
    modulation_depth: float = 0.8      # for load_zone='cosine'
    phase_mod_rad: float = None        # gear_crack: β (default = α)

    def __post_init__(self):
        if self.kind not in FAULT_BANDS:
            raise ValueError(f'unknown fault kind {self.kind!r}; expected one of {sorted(FAULT_BANDS)}')


@dataclass
class SyntheticSignal:
    t: np.ndarray               # sample times, s
    sample_rate_hz: float
    accel: np.ndarray           # (n, 3) axial, lateral, vertical, m/s²
    speeds: dict                # {'t', 'motor_shaft', 'axle', 'axle_angle'} at speed_rate_hz
    truth: dict = field(default_factory=dict)

    def blocks(self, block_size):
        """Yield (t0_s, accel block, speeds dict restricted to the block span) for streaming tests."""
        n = self.t.size
        st = self.speeds['t']
        for i in range(0, n, block_size):
            j = min(n, i + block_size)
            t0, t1 = self.t[i], self.t[j - 1]
            m = (st >= t0 - 0.02) & (st <= t1 + 1e-9)
            yield t0, self.accel[i:j], {k: v[m] for k, v in self.speeds.items()}


def _stribeck(psi):
    c = np.cos(psi)
    return np.where(c > 0, np.abs(c) ** (10.0 / 9.0), 0.0)


def _impulse_response(fs, f_n, zeta, duration_s=None):
    wn = 2 * math.pi * f_n
    if duration_s is None:
        duration_s = 7.0 / (zeta * wn)
    tt = np.arange(int(math.ceil(duration_s * fs))) / fs
    wd = wn * math.sqrt(1 - zeta * zeta)
    return np.exp(-zeta * wn * tt) * np.sin(wd * tt)


def _place_impulses(n, fs, times, amps, t0):
    """Impulse train on the sample grid with linear fractional-delay split."""
    x = np.zeros(n + 2)
    pos = (np.asarray(times) - t0) * fs
    ok = (pos >= 0) & (pos < n - 1)
    pos, amps = pos[ok], np.asarray(amps)[ok]
    i = np.floor(pos).astype(int)
    u = pos - i
    np.add.at(x, i, amps * (1 - u))
    np.add.at(x, i + 1, amps * u)
    return x[:n]


def _impact_angles(theta_end, order, slip, mean_slip, rng, phase0=None):
    """Cumulative impact angles from 0 to theta_end for an event order (events per axle rev)."""
    spacing = 2 * math.pi / order
    n_max = int(theta_end / spacing * 1.2) + 10
    steps = spacing * (1.0 + mean_slip + slip * rng.standard_normal(n_max))
    steps = np.maximum(steps, 0.2 * spacing)
    start = rng.uniform(0, spacing) if phase0 is None else phase0
    ang = start + np.concatenate(([0.0], np.cumsum(steps[:-1])))
    return ang[ang < theta_end]


@dataclass(frozen=True)
class _Drive:
    """The drive's kinematics on the sample grid; every array has shape (n,)."""

    t: np.ndarray               # sample times, s
    t0: float                   # first sample time, s
    fs: float                   # sample rate, Hz
    rpm: np.ndarray             # motor speed, rpm
    w_motor: np.ndarray         # motor shaft speed, rad/s
    w_axle: np.ndarray          # axle speed, rad/s
    theta: np.ndarray           # axle angle, rad, 0 at the first sample
    theta_p: np.ndarray         # pinion (motor shaft) angle, rad


def _motor_rpm(speed_rpm, t):
    """Motor speed (rpm, shape (n,)) at the sample times ``t`` (s, shape (n,)) from a constant, a
    callable rpm(t) or (t, rpm) arrays (linearly interpolated, held at the ends)."""
    n = t.size
    if callable(speed_rpm):
        rpm = np.asarray(speed_rpm(t), dtype=float) * np.ones(n)
    elif isinstance(speed_rpm, (tuple, list)) and len(speed_rpm) == 2 and np.ndim(speed_rpm[0]) == 1:
        rpm = np.interp(t, np.asarray(speed_rpm[0], float), np.asarray(speed_rpm[1], float))
    else:
        rpm = np.full(n, float(speed_rpm))
    if np.any(rpm <= 0):
        raise ValueError('synthesize: the speed must stay positive')
    return rpm


def _drive(t, fs, t0, speed_rpm, axle_per_motor):
    """_Drive for the sample times ``t`` (s, (n,)) at ``fs`` Hz; axle_per_motor: axle/motor speed."""
    rpm = _motor_rpm(speed_rpm, t)
    w_motor = rpm * 2 * math.pi / 60.0
    w_axle = w_motor * axle_per_motor
    theta = np.concatenate(([0.0], np.cumsum(0.5 * (w_axle[1:] + w_axle[:-1]) / fs)))
    return _Drive(t=t, t0=t0, fs=fs, rpm=rpm, w_motor=w_motor, w_axle=w_axle, theta=theta,
                  theta_p=theta / axle_per_motor)


def _unit_energy(x):
    """x / sqrt(Σ x²): the kernel's RMS over the signal then follows from the severity scaling alone."""
    return x / np.sqrt(np.sum(x * x))


def _mesh_harmonics(theta_p, z1, amplitudes, phases, amplitude_loss=0.0, phase_shift=0.0):
    """Σ_m X_m (1 − amplitude_loss) cos(m z1 θ_p + φ_m + phase_shift), m = 1 … len(amplitudes).

    theta_p: pinion angle, rad, (n,); amplitudes X_m: m/s²; phases: φ_m = phases[m], rad;
    amplitude_loss, phase_shift (rad): scalars or (n,) arrays (a cracked tooth's modulation).
    Returns m/s², (n,).
    """
    x = np.zeros(theta_p.size)
    for m, X in enumerate(amplitudes, start=1):
        x += X * (1 - amplitude_loss) * np.cos(m * z1 * theta_p + phases[m] + phase_shift)
    return x


def _tooth_window(theta_p, z1, tooth_angle):
    """Hann window one tooth pitch wide centred on the pinion angle ``tooth_angle`` (rad), repeating
    once per pinion revolution; theta_p: pinion angle, rad, (n,). Returns values in [0, 1], (n,)."""
    pitch = 2 * math.pi / z1
    psi = np.mod(theta_p - tooth_angle + 0.5 * pitch, 2 * math.pi) - 0.5 * pitch
    return np.where(np.abs(psi) < 0.5 * pitch, 0.5 * (1 + np.cos(2 * math.pi * psi / pitch)), 0.0)


def _gear_crack(fault, drive, inputs, mesh_amplitudes, phases, healthy_mesh):
    """(vertical component, m/s², (n,); truth dict) of a cracked pinion tooth: the faulty minus the
    healthy mesh signal (``healthy_mesh``, m/s², (n,)) from the onset on."""
    alpha = fault.severity
    beta = alpha if fault.phase_mod_rad is None else fault.phase_mod_rad
    z1 = inputs.gear.pinion_teeth
    w = _tooth_window(drive.theta_p, z1, phases[7])
    faulty = _mesh_harmonics(drive.theta_p, z1, mesh_amplitudes, phases, alpha * w, beta * w)
    comp = np.where(drive.t >= fault.onset_s, faulty - healthy_mesh, 0.0)
    truth = {'kind': fault.kind, 'band': FAULT_BANDS[fault.kind], 'order': inputs.gear.pinion_order,
             'severity': alpha, 'phase_mod_rad': beta, 'onset_s': fault.onset_s}
    return comp, truth


def _impact_order(kind, inputs):
    """Impacts per axle revolution (axle orders) of an impact fault."""
    # stated here from the kinematics rather than read from band_specs: a band given the wrong order
    # in the catalogue then fails the tests that use this generator instead of moving the impacts
    b = inputs.bearing
    if kind == 'outer_race':
        return b.bpfo_order
    if kind == 'inner_race':
        return b.bpfi_order
    if kind == 'roller':
        return 2 * b.bsf_order
    if kind == 'cage':
        return b.ftf_order
    return float(inputs.wheel_impacts_per_rev)


def _load_zone_amplitudes(fault, angles, ftf_order, rng):
    """Relative impact amplitudes, shape of ``angles`` (axle angle of each impact, rad).

    Only a defect that moves through the load zone is modulated: the inner race with the shaft, a
    roller with the cage (ftf_order: cage orders). Draws the defect's random angle from ``rng``
    for those two kinds whatever the load_zone.
    """
    if fault.kind == 'inner_race':
        psi = angles + rng.uniform(0, 2 * math.pi)       # defect angle relative to the load zone
    elif fault.kind == 'roller':
        psi = ftf_order * angles + rng.uniform(0, 2 * math.pi)
    else:
        psi = None
    if psi is None or fault.load_zone == 'none':
        return np.ones(angles.size)
    if fault.load_zone == 'cosine':
        return 1.0 + fault.modulation_depth * np.cos(psi)
    return _stribeck(psi)


def _impact_times(fault, drive, inputs, rng):
    """(order, impact times s, relative amplitudes) of an impact fault over the whole signal
    (amplitudes zero before the onset)."""
    order = _impact_order(fault.kind, inputs)
    if fault.kind == 'wheel_flat':
        angles = _impact_angles(drive.theta[-1], order, 0.0, 0.0, rng)     # a flat rolls without slip
        amps = np.full(angles.size, 1.0)
    else:
        angles = _impact_angles(drive.theta[-1], order, fault.slip, fault.mean_slip, rng)
        amps = _load_zone_amplitudes(fault, angles, inputs.bearing.ftf_order, rng)
    times = np.interp(angles, drive.theta, drive.t)
    return order, times, np.where(times >= fault.onset_s, amps, 0.0)


# The coupled axle-box mode of the FE model: the healthy bearing spectrum's broad band near 900 Hz
# (README, "loco-vib simulate"), the bending modes with 11-18 % of their strain energy in the bearings at
# 857-914 Hz (`loco-vib modal --speed 335`), below the 1-DOF bearing resonance √(k/m_b) = 1228 Hz.
AXLE_BOX_MODE_HZ = 900.0


@functools.lru_cache(maxsize=8)
def wheel_rail_contact_hz(config_path=None):
    """The wheel's natural frequency on its wheel-rail contact, Hz: √(k_H/m_w)/2π, m_w the mass of
    the machine's first wheel and k_H the tangent stiffness of the model's Hertz contact
    (WheelRailContact.stiffness_at_load, with the model's G) at the static wheel load, axle_load
    over the wheels. config_path: a machine YAML (default: the package's: 305 kg on 1.23 GN/m at
    73.6 kN, 319 Hz).

    The wheel's counterpart of the bearing resonance √(k_yy/m_b) (1228 Hz, paper §4.2), and like it
    a one-mass estimate: the FE model's wheelset modes on the two contacts, in which the axle, gear
    and boxes move with the wheels, lie lower (191 and 219 Hz at 3200 rpm, ``loco-vib modal``). The
    rail of this model is rigid, so a flat excites no P2 resonance (the unsprung mass on the track
    stiffness, 30-100 Hz on real track, Jenkins et al. 1974); k_H plays the role of the contact
    spring of the P1 resonance (there with the rail's mass too, 500-1000+ Hz)."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.model.assembly import build_model
    cfg = load_config(config_path or default_config_path())
    contacts = build_model(cfg).wheel_rail
    if not contacts:
        raise ValueError(f'{config_path or default_config_path()}: no wheel_rail contacts')
    contact = contacts[0]
    _, wheel = cfg.component(contact.name)
    k = contact.stiffness_at_load(cfg.wheel_rail.axle_load / len(cfg.wheel_rail.wheels))
    return math.sqrt(k / wheel.mass) / (2 * math.pi)


def _wheel_flat_kernel(fs, modes_hz, damping_ratio):
    """Unit-energy response (50 ms at ``fs`` Hz, each mode cut where the lowest has decayed by e⁻⁷ or
    at 50 ms, whichever comes first) of the structural modes (Hz) a wheel flat excites."""
    duration_s = 7.0 / (damping_ratio * 2 * math.pi * min(modes_hz))
    return _unit_energy(sum(_impulse_response(fs, fm, damping_ratio, duration_s=duration_s)[:int(0.05 * fs)]
                            for fm in modes_hz))


def _impact_fault(fault, drive, inputs, kernel, rng):
    """(vertical component, m/s², (n,); truth dict) of an impact fault: the impact train convolved
    with ``kernel`` (unit energy) and scaled so its RMS from the onset on is the severity."""
    n = drive.t.size
    order, times, amps = _impact_times(fault, drive, inputs, rng)
    comp = signal.oaconvolve(_place_impulses(n, drive.fs, times, amps, drive.t0), kernel)[:n]
    active = drive.t >= fault.onset_s
    rms = math.sqrt(np.mean(comp[active] ** 2)) if np.any(active) else 0.0
    if rms > 0:
        comp *= fault.severity / rms
    flat = fault.kind == 'wheel_flat'
    shown = times >= fault.onset_s
    truth = {'kind': fault.kind, 'band': FAULT_BANDS[fault.kind], 'order': order, 'severity': fault.severity,
             'slip': 0.0 if flat else fault.slip, 'mean_slip': 0.0 if flat else fault.mean_slip,
             'onset_s': fault.onset_s, 'impact_times': times[shown], 'impact_amplitudes': amps[shown]}
    return comp, truth


def _shocks(rng, drive, duration_s, shocks_per_s, amplitude, kernel):
    """Random single shocks (rail joints), m/s², (n,): a Poisson number of impacts at uniform times,
    each ``amplitude`` × the unit-energy ``kernel``."""
    n = drive.t.size
    if not shocks_per_s > 0:
        return np.zeros(n)
    k = rng.poisson(shocks_per_s * duration_s)
    times = rng.uniform(drive.t[0], drive.t[-1], k)
    return signal.oaconvolve(_place_impulses(n, drive.fs, times, np.full(k, 1.0), drive.t0), kernel)[:n] * amplitude


def _three_axes(vertical, noise):
    """(n, 3) axial, lateral, vertical acceleration, m/s²: the vertical signal (n,) seen at 0.3, 0.5
    and 1 on the three axes, plus each axis' column of ``noise`` (n, 3)."""
    accel = np.empty((vertical.size, 3))
    accel[:, 2] = vertical + noise[:, 2]
    accel[:, 1] = 0.5 * vertical + noise[:, 1]
    accel[:, 0] = 0.3 * vertical + noise[:, 0]
    return accel


def _speed_samples(drive, duration_s, speed_rate_hz):
    """The shaft-speed stream at ``speed_rate_hz``: {'t' s, 'motor_shaft' rad/s, 'axle' rad/s,
    'axle_angle' rad}, each (ns,), within the signal's span."""
    ns = max(2, int(round(duration_s * speed_rate_hz)) + 1)
    tsp = drive.t0 + np.arange(ns) / speed_rate_hz
    tsp = tsp[tsp <= drive.t[-1] + 1e-12]
    return {
        't': tsp,
        'motor_shaft': np.interp(tsp, drive.t, drive.w_motor),
        'axle': np.interp(tsp, drive.t, drive.w_axle),
        'axle_angle': np.interp(tsp, drive.t, drive.theta),
    }


def _truth(truth_faults, drive, noise_rms, p_fault):
    """The signal's ground truth; adds freq_hz (at the mean axle speed) to each fault's dict.
    noise_rms: m/s²; p_fault: mean square of the summed fault components, (m/s²)²."""
    axle_hz = float(np.mean(drive.w_axle)) / (2 * math.pi)
    for tf in truth_faults:
        tf['freq_hz'] = tf['order'] * axle_hz
    return {
        'faults': truth_faults,
        'noise_rms': noise_rms,
        'fault_power': p_fault,
        'snr_db': (10 * math.log10(p_fault / noise_rms ** 2) if p_fault > 0 and noise_rms > 0 else None),
        'motor_rpm_mean': float(np.mean(drive.rpm)),
        'axle_hz_mean': axle_hz,
        'bands': sorted({tf['band'] for tf in truth_faults}),
    }


def synthesize(duration_s, sample_rate_hz=20000.0, speed_rpm=3200.0, faults=(), inputs=None, snr_db=None,
               noise_rms=0.5, mesh_amplitudes=(2.0, 0.8, 0.4), shaft_amplitudes=(0.3, 0.2),
               resonance_hz=None, damping_ratio=0.05, flat_modes_hz=None,
               shocks_per_s=0.0, shock_amplitude=20.0, speed_rate_hz=100.0, t0=0.0, seed=0):
    """Generate a test signal. speed_rpm: motor speed, a constant, a callable rpm(t) or (t, rpm) arrays.

    Returns a SyntheticSignal whose ``truth`` holds, per fault: kind, band, order (axle orders),
    freq_hz at the mean speed, severity, onset_s and, for impact faults, impact_times (s) and
    impact_amplitudes (relative); plus the noise rms, the realised snr_db and the mean speeds.
    resonance_hz: the bearing resonance (default: the catalogue's); flat_modes_hz: the modes (Hz) a
    wheel flat rings, default (wheel_rail_contact_hz(), AXLE_BOX_MODE_HZ, the bearing resonance).
    """
    # the random draws come in a fixed order (gear phases, each fault in turn, noise, shocks):
    # a given seed gives the same signal
    rng = np.random.default_rng(seed)
    inputs = inputs or CatalogueInputs()
    faults = [f if isinstance(f, Fault) else Fault(**f) for f in faults]
    fs = float(sample_rate_hz)
    t = t0 + np.arange(int(round(duration_s * fs))) / fs
    drive = _drive(t, fs, t0, speed_rpm, inputs.axle_per_motor)
    f_res = inputs.bearing_resonance_hz if resonance_hz is None else float(resonance_hz)
    h = _unit_energy(_impulse_response(fs, f_res, damping_ratio))

    phases = rng.uniform(0, 2 * math.pi, 8)
    mesh = _mesh_harmonics(drive.theta_p, inputs.gear.pinion_teeth, mesh_amplitudes, phases)
    background = mesh + (shaft_amplitudes[0] * np.cos(drive.theta_p + phases[5])
                         + shaft_amplitudes[1] * np.cos(drive.theta + phases[6]))
    components, truth_faults = [], []
    for f in faults:
        if f.kind == 'gear_crack':
            comp, tf = _gear_crack(f, drive, inputs, mesh_amplitudes, phases, mesh)
        else:
            kernel = _wheel_flat_kernel(fs, flat_modes_hz or (wheel_rail_contact_hz(), AXLE_BOX_MODE_HZ, f_res),
                                        damping_ratio) if f.kind == 'wheel_flat' else h
            comp, tf = _impact_fault(f, drive, inputs, kernel, rng)
        components.append(comp)
        truth_faults.append(tf)

    fault_sig = np.sum(components, axis=0) if components else np.zeros(t.size)
    p_fault = float(np.mean(fault_sig ** 2))
    if snr_db is not None and p_fault > 0:
        noise_rms = math.sqrt(p_fault / 10 ** (snr_db / 10.0))
    noise = rng.standard_normal((t.size, 3)) * noise_rms
    shocks = _shocks(rng, drive, duration_s, shocks_per_s, shock_amplitude, h)
    accel = _three_axes(background + fault_sig + shocks, noise)
    return SyntheticSignal(t=t, sample_rate_hz=fs, accel=accel, speeds=_speed_samples(drive, duration_s, speed_rate_hz),
                           truth=_truth(truth_faults, drive, noise_rms, p_fault))
