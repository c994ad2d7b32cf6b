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
* wheel flat: one impact per axle revolution (no slip) exciting several structural modes.
* gear mesh harmonics 1–3× and shaft 1× lines (healthy background), white Gaussian noise,
  optional random single shocks (rail joints).

SNR convention: snr_db = 10·log10(P_fault / P_noise) on the vertical axis over the full band
(0 … fs/2), P the mean square of the fault component alone (for the cracked tooth: of the
difference between the faulty and the healthy gear signal) and of the white noise.
"""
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


def synthesize(duration_s, sample_rate_hz=20000.0, speed_rpm=3200.0, faults=(), inputs=None, snr_db=None,
               noise_rms=0.5, mesh_amplitudes=(2.0, 0.8, 0.4), shaft_amplitudes=(0.3, 0.2),
               resonance_hz=None, damping_ratio=0.05, flat_modes_hz=(350.0, 900.0, 1228.0),
               shocks_per_s=0.0, shock_amplitude=20.0, speed_rate_hz=100.0, t0=0.0, seed=0):
    """Generate a test signal. speed_rpm: motor speed, a constant, a callable rpm(t) or (t, rpm) arrays.

    Returns a SyntheticSignal whose ``truth`` holds, per fault: kind, band, order (axle orders),
    freq_hz at the mean speed, severity, onset_s and, for impact faults, impact_times (s) and
    impact_amplitudes (relative); plus the noise rms, the realised snr_db and the mean speeds.
    """
    rng = np.random.default_rng(seed)
    inputs = inputs or CatalogueInputs()
    faults = [f if isinstance(f, Fault) else Fault(**f) for f in faults]
    fs = float(sample_rate_hz)
    n = int(round(duration_s * fs))
    t = t0 + np.arange(n) / fs
    if callable(speed_rpm):
        rpm = np.asarray(speed_rpm(t), dtype=float) * np.ones(n)
    elif isinstance(speed_rpm, (tuple, list)) and len(speed_rpm) == 2 and np.ndim(speed_rpm[0]) == 1:
        rpm = np.interp(t, np.asarray(speed_rpm[0], float), np.asarray(speed_rpm[1], float))
    else:
        rpm = np.full(n, float(speed_rpm))
    if np.any(rpm <= 0):
        raise ValueError('synthesize: the speed must stay positive')
    ratio = inputs.axle_per_motor
    w_motor = rpm * 2 * math.pi / 60.0
    w_axle = w_motor * ratio
    theta = np.concatenate(([0.0], np.cumsum(0.5 * (w_axle[1:] + w_axle[:-1]) / fs)))
    theta_p = theta / ratio
    z1 = inputs.gear.pinion_teeth
    b = inputs.bearing
    f_res = inputs.bearing_resonance_hz if resonance_hz is None else float(resonance_hz)
    h = _impulse_response(fs, f_res, damping_ratio)
    h /= np.sqrt(np.sum(h * h) * 1.0)

    # healthy gear background
    phis = rng.uniform(0, 2 * math.pi, 8)
    gear = np.zeros(n)
    for m, X in enumerate(mesh_amplitudes, start=1):
        gear += X * np.cos(m * z1 * theta_p + phis[m])
    gear += shaft_amplitudes[0] * np.cos(theta_p + phis[5]) + shaft_amplitudes[1] * np.cos(theta + phis[6])

    components = []
    truth_faults = []
    for f in faults:
        band = FAULT_BANDS[f.kind]
        active = t >= f.onset_s
        if f.kind == 'gear_crack':
            alpha = f.severity
            beta = alpha if f.phase_mod_rad is None else f.phase_mod_rad
            pitch = 2 * math.pi / z1
            psi = np.mod(theta_p - phis[7] + 0.5 * pitch, 2 * math.pi) - 0.5 * pitch
            w = np.where(np.abs(psi) < 0.5 * pitch, 0.5 * (1 + np.cos(2 * math.pi * psi / pitch)), 0.0)
            faulty = np.zeros(n)
            for m, X in enumerate(mesh_amplitudes, start=1):
                faulty += X * (1 - alpha * w) * np.cos(m * z1 * theta_p + phis[m] + beta * w)
            healthy = np.zeros(n)
            for m, X in enumerate(mesh_amplitudes, start=1):
                healthy += X * np.cos(m * z1 * theta_p + phis[m])
            comp = np.where(active, faulty - healthy, 0.0)
            order = inputs.gear.pinion_order
            components.append(comp)
            truth_faults.append({'kind': f.kind, 'band': band, 'order': order, 'severity': alpha,
                                 'phase_mod_rad': beta, 'onset_s': f.onset_s})
            continue
        if f.kind == 'wheel_flat':
            order = float(inputs.wheel_impacts_per_rev)
            ang = _impact_angles(theta[-1], order, 0.0, 0.0, rng)
            times = np.interp(ang, theta, t)
            amps = np.full(times.size, 1.0)
            hs = sum(_impulse_response(fs, fm, damping_ratio, duration_s=7.0 / (damping_ratio * 2 * math.pi * 350))
                     [:int(0.05 * fs)] for fm in flat_modes_hz)
            hs /= np.sqrt(np.sum(hs * hs))
            kernel = hs
        else:
            if f.kind == 'outer_race':
                order = b.bpfo_order
            elif f.kind == 'inner_race':
                order = b.bpfi_order
            elif f.kind == 'roller':
                order = 2 * b.bsf_order
            else:
                order = b.ftf_order
            ang = _impact_angles(theta[-1], order, f.slip, f.mean_slip, rng)
            times = np.interp(ang, theta, t)
            if f.kind == 'inner_race':
                psi = ang + rng.uniform(0, 2 * math.pi)       # defect angle relative to the load zone
            elif f.kind == 'roller':
                psi = b.ftf_order * ang + rng.uniform(0, 2 * math.pi)
            else:
                psi = None
            if psi is None or f.load_zone == 'none':
                amps = np.ones(times.size)
            elif f.load_zone == 'cosine':
                amps = 1.0 + f.modulation_depth * np.cos(psi)
            else:
                amps = _stribeck(psi)
            kernel = h
        amps = np.where(times >= f.onset_s, amps, 0.0)
        train = _place_impulses(n, fs, times, amps, t0)
        comp = signal.oaconvolve(train, kernel)[:n]
        rms = math.sqrt(np.mean(comp[active] ** 2)) if np.any(active) else 0.0
        if rms > 0:
            comp *= f.severity / rms     # severity = rms of the fault component while active
        components.append(comp)
        truth_faults.append({'kind': f.kind, 'band': band, 'order': order, 'severity': f.severity,
                             'slip': f.slip if f.kind != 'wheel_flat' else 0.0,
                             'mean_slip': f.mean_slip if f.kind != 'wheel_flat' else 0.0, 'onset_s': f.onset_s,
                             'impact_times': times[times >= f.onset_s], 'impact_amplitudes': amps[times >= f.onset_s]})

    fault_sig = np.sum(components, axis=0) if components else np.zeros(n)
    p_fault = float(np.mean(fault_sig ** 2))
    if snr_db is not None and p_fault > 0:
        noise_rms = math.sqrt(p_fault / 10 ** (snr_db / 10.0))
    noise = rng.standard_normal((n, 3)) * noise_rms
    if shocks_per_s > 0:
        k = rng.poisson(shocks_per_s * duration_s)
        st = rng.uniform(t[0], t[-1], k)
        shocks = signal.oaconvolve(_place_impulses(n, fs, st, np.full(k, 1.0), t0), h)[:n] * shock_amplitude
    else:
        shocks = np.zeros(n)
    vert = gear + fault_sig + shocks
    accel = np.empty((n, 3))
    accel[:, 2] = vert + noise[:, 2]
    accel[:, 1] = 0.5 * vert + noise[:, 1]
    accel[:, 0] = 0.3 * vert + noise[:, 0]

    # speed samples
    ns = max(2, int(round(duration_s * speed_rate_hz)) + 1)
    tsp = t0 + np.arange(ns) / speed_rate_hz
    tsp = tsp[tsp <= t[-1] + 1e-12]
    speeds = {
        't': tsp,
        'motor_shaft': np.interp(tsp, t, w_motor),
        'axle': np.interp(tsp, t, w_axle),
        'axle_angle': np.interp(tsp, t, theta),
    }
    axle_hz = float(np.mean(w_axle)) / (2 * math.pi)
    for tf in truth_faults:
        tf['freq_hz'] = tf['order'] * axle_hz
    truth = {
        'faults': truth_faults,
        'noise_rms': noise_rms,
        'fault_power': p_fault,
        'snr_db': (10 * math.log10(p_fault / noise_rms ** 2) if p_fault > 0 and noise_rms > 0 else None),
        'motor_rpm_mean': float(np.mean(rpm)),
        'axle_hz_mean': axle_hz,
        'bands': sorted({tf['band'] for tf in truth_faults}),
    }
    return SyntheticSignal(t=t, sample_rate_hz=fs, accel=accel, speeds=speeds, truth=truth)
