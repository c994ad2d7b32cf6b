"""The measurement chain: what an accelerometer and a DAQ make of the true acceleration.

Applied after the integrator, to every block the node publishes and ``loco-vib simulate`` writes
(one path: ``SensorChain.for_simulator``), deterministic per seed. Per point, in signal order:

1. mounting: ``sensor.<p>.sign_flip`` (upside down = rotated 180° about the axle: lateral and
   vertical negated, axial kept);
2. loose mount: ``sensor.<p>.extra_noise_m_s2`` white noise (RMS) added;
3. sensitivity: the actual sensitivity differs from the nominal one the DAQ divides by, by an error
   drawn once per seed uniformly in ±``sensitivity_tolerance``; times ``sensor.<p>.gain``;
4. broadband sensor + DAQ noise, ``noise_density_m_s2_rthz`` over 0 … fs/2;
5. mounted resonance and anti-alias filter: an in-band resonance (below the alias-free edge) as a
   second-order IIR section (bilinear, pre-warped at the resonance); a resonance above it only
   through its in-band magnitude rise, merged into the anti-alias FIR (linear phase, flat to
   ``antialias_fraction``·fs, group delay (taps−1)/2 samples as in a delta-sigma DAQ);
6. AC coupling: first-order Butterworth high-pass at ``highpass_hz``;
7. DC offset of the DAQ plus ``sensor.<p>.bias_m_s2``;
8. EMI: single-sample spikes of ±``spike_amplitude_m_s2`` at Poisson times, rate ``spike_rate_hz``
   (the same spike on the three axes: common-mode pick-up in the shared cable);
9. range: clipping at ±``range_g``; 10. ADC quantisation: step 2·range / 2^``adc_bits``;
11. ``sensor.<p>.stuck``: the output holds the last value it had before the fault.

Data faults leave the samples alone and act on publication: ``dropout`` (no message while true),
``block_loss_probability`` (each message lost at random), ``time_offset_ms`` (stamps shifted).

The ``ideal`` model skips 3–6, 7's DAQ offset, 9 and 10 (no tolerance, noise, filters, range or
quantisation), but the faults still apply, so they can be tested on the true signal.

The simulated acceleration holds nothing above fs/2 (modes are cut at fs/2), so the anti-alias
filter cannot show aliasing here; it shapes the top of the band and adds the DAQ's delay.
"""
from dataclasses import replace

import numpy as np
from scipy import signal

from loco_vib.config.schema import SensorSpec

G = 9.80665   # m/s² per g
_STREAMS = ('tolerance', 'noise', 'loose', 'spikes', 'loss')


class _PointChain:
    """Filters, random streams and held value of one point's chain (state carried across blocks)."""

    def __init__(self, spec: SensorSpec, sample_rate_hz: float, seed_seq: np.random.SeedSequence):
        self.spec = spec
        self.fs = float(sample_rate_hz)
        self.rng = dict(zip(_STREAMS, (np.random.default_rng(s) for s in seed_seq.spawn(len(_STREAMS)))))
        self.ideal = spec.model == 'ideal'
        self.sensitivity_error = 0.0 if self.ideal else \
            float(self.rng['tolerance'].uniform(-1.0, 1.0)) * spec.sensitivity_tolerance
        self.held = None          # output value held by a stuck sensor, (3,)
        self.last = np.zeros(3)   # last output sample
        self._fir = self._sos_res = self._hp = None
        self._zi_fir = self._zi_res = self._zi_hp = None
        if not self.ideal:
            self._design()

    def _design(self):
        s, fs = self.spec, self.fs
        edge = s.antialias_fraction * fs
        nyq = 0.5 * fs
        f = np.linspace(0.0, nyq, 513)
        gain = np.ones_like(f)
        taper = f > edge
        gain[taper] = 0.5 * (1.0 + np.cos(np.pi * (f[taper] - edge) / max(nyq - edge, 1e-9)))
        if s.resonance_hz >= edge:
            r = f / s.resonance_hz
            gain *= 1.0 / np.sqrt((1.0 - r ** 2) ** 2 + (2.0 * s.resonance_damping * r) ** 2)
        else:
            self._sos_res = signal.zpk2sos(*self._prewarped_resonance(2.0 * np.pi * s.resonance_hz, fs))
        self._fir = signal.firwin2(s.antialias_taps, f, gain, fs=fs)
        if s.highpass_hz > 0:
            # first order: one (b, a) pair through lfilter (sosfilt's axis handling cost three times its filtering)
            self._hp = signal.butter(1, s.highpass_hz, 'highpass', fs=fs)
        # every filter starts at rest (see _filter), three axes
        self._zi_fir = np.zeros((len(self._fir) - 1, 3))
        if self._sos_res is not None:
            self._zi_res = np.zeros((self._sos_res.shape[0], 2, 3))
        if self._hp is not None:
            self._zi_hp = np.zeros((max(len(self._hp[0]), len(self._hp[1])) - 1, 3))

    def _prewarped_resonance(self, w, fs):
        """Analog ω²/(s² + 2ζωs + ω²) by the bilinear transform, pre-warped so the peak stays at ω."""
        wa = 2.0 * fs * np.tan(w / (2.0 * fs))
        zeta = self.spec.resonance_damping
        return signal.bilinear_zpk([], np.roots([1.0, 2.0 * zeta * wa, wa * wa]), wa * wa, fs=fs)

    @property
    def full_scale_m_s2(self):
        return self.spec.range_g * G

    @property
    def delay_samples(self):
        """Group delay of the linear-phase anti-alias FIR, samples (0 for the ideal chain)."""
        return 0 if self.ideal else (self.spec.antialias_taps - 1) // 2

    def _filter(self, x):
        """Stages 5 and 6 on an (n, 3) block, state carried; at start every filter is at rest (_design).

        At rest, not settled on the first sample: the simulator starts from the static state, whose
        true acceleration is 0, as if the sensor had been powered long before. A vibration's first
        sample is not its DC level: settled on it, the AC coupling turned that sample (−150 m/s² on
        the left box when a run starts with a 0.1 mm spall) into a DC offset decaying with the
        high-pass time constant (1/(2π·0.5 Hz) = 0.32 s), a window mean of +130 m/s² over the first
        0.1 s, which the sensor check rightly called a bias. The FIR runs as np.convolve over the
        block with the last taps−1 inputs in front (0.05 ms per point and block of 1000 against
        lfilter's 0.08 ms); its state is those inputs, zeros at start."""
        if self._sos_res is not None:
            x, self._zi_res = signal.sosfilt(self._sos_res, x, axis=0, zi=self._zi_res)
        padded = np.concatenate((self._zi_fir, x))
        self._zi_fir = padded[len(x):]
        x = np.stack([np.convolve(padded[:, j], self._fir, 'valid') for j in range(3)], axis=1)
        if self._hp is not None:
            x, self._zi_hp = signal.lfilter(*self._hp, x, axis=0, zi=self._zi_hp)
        return x

    def process(self, accel, fault):
        """One block: true acceleration (n, 3) m/s² → measured (n, 3) m/s². ``fault``: {kind: value}
        of this point's sensor settings. The sensor noise stream advances by the same amount whatever
        the faults, so a fault switched on later does not change the sensor noise drawn; the loose
        mount's own stream is drawn only while that fault is on."""
        s = self.spec
        n = len(accel)
        x = np.array(accel, dtype=float)
        if fault['sign_flip']:
            x[:, 1:] *= -1.0
        if fault['extra_noise_m_s2']:
            x += fault['extra_noise_m_s2'] * self.rng['loose'].standard_normal((n, 3))
        x *= (1.0 + self.sensitivity_error) * fault['gain']
        if not self.ideal:
            x += s.noise_density_m_s2_rthz * np.sqrt(0.5 * self.fs) * self.rng['noise'].standard_normal((n, 3))
            x = self._filter(x)
            x += s.dc_offset_m_s2
        x += fault['bias_m_s2']
        n_spikes = self.rng['spikes'].poisson(fault['spike_rate_hz'] * n / self.fs)
        if n_spikes:                  # (drawing none consumes nothing: the stream is the same either way)
            where = self.rng['spikes'].integers(0, n, n_spikes)
            sign = self.rng['spikes'].choice((-1.0, 1.0), n_spikes)
            if fault['spike_amplitude_m_s2']:
                x[where] += (fault['spike_amplitude_m_s2'] * sign)[:, None]
        if not self.ideal:
            fs_m_s2 = self.full_scale_m_s2
            q = 2.0 * fs_m_s2 / 2.0 ** s.adc_bits
            x = np.round(np.clip(x, -fs_m_s2, fs_m_s2 - q) / q) * q
        if fault['stuck']:
            if self.held is None:
                self.held = self.last.copy()
            x[:] = self.held
        else:
            self.held = None
        self.last = x[-1].copy()
        return x

    def lost(self, probability):
        """Whether this block's message is lost (one draw per block, whatever the probability)."""
        return bool(self.rng['loss'].random() < probability)


def _point_faults(settings, point):
    prefix = f'sensor.{point}.'
    return {name[len(prefix):]: value for name, value in settings.values.items() if name.startswith(prefix)}


NO_FAULT = {'dropout': False, 'stuck': False, 'spike_rate_hz': 0.0, 'spike_amplitude_m_s2': 0.0, 'gain': 1.0,
            'bias_m_s2': 0.0, 'extra_noise_m_s2': 0.0, 'block_loss_probability': 0.0, 'time_offset_ms': 0.0,
            'sign_flip': False}


class SensorChain:
    """The sensor chains of all points of a simulator, applied block by block.

    specs: point -> SensorSpec (points not listed: ideal); sample_rate_hz: Hz; seed: the run's seed
    (the chain's random streams are derived from it and the point's index, independent of the
    integrator's).
    """

    def __init__(self, points, specs, sample_rate_hz, seed=0):
        self.points = list(points)
        self.specs = {p: specs.get(p, SensorSpec()) for p in self.points}
        self.sample_rate_hz = float(sample_rate_hz)
        self.reset(seed)

    @classmethod
    def for_simulator(cls, sim, seed=0):
        """The chain of a simulator (its config's ``sensors:`` section; ideal without one)."""
        config = getattr(sim, 'config', None)
        return cls(sim.points, getattr(config, 'sensors', None) or {}, sim.sample_rate_hz, seed)

    def reset(self, seed=None):
        """Restart filters and random streams (same seed → same sensors, same noise)."""
        if seed is not None:
            self.seed = int(seed)
        root = np.random.SeedSequence([self.seed, 0x5E4503])
        self._chains = {p: _PointChain(self.specs[p], self.sample_rate_hz, ss)
                        for p, ss in zip(self.points, root.spawn(len(self.points)))}
        self._onsets = {}

    def delay_samples(self, point):
        return self._chains[point].delay_samples

    def measure(self, blk, settings):
        """The block as the DAQ delivers it: accelerations through each point's chain, ``published``
        and ``stamp_offset_ns`` per point, ``sensor_faults`` (ground truth, with onset_s) and
        ``sensor_state``. ``settings``: the SimulationSettings in force for the block."""
        accel, published, offsets, state = {}, {}, {}, {}
        for p in self.points:
            chain = self._chains[p]
            fault = dict(NO_FAULT, **_point_faults(settings, p))
            accel[p] = chain.process(blk.accel[p], fault)
            lost = chain.lost(fault['block_loss_probability'])
            published[p] = not (fault['dropout'] or lost)
            offsets[p] = int(round(fault['time_offset_ms'] * 1e6))
            state[p] = {'model': chain.spec.model, 'sensitivity_error': chain.sensitivity_error,
                        'delay_samples': chain.delay_samples}
        active = settings.active_sensor_faults()
        names = {f['parameter'] for f in active}
        self._onsets = {k: v for k, v in self._onsets.items() if k in names}
        for name in names:
            self._onsets.setdefault(name, blk.t0_s)
        faults = [dict(f, onset_s=self._onsets[f['parameter']]) for f in active]
        return replace(blk, accel=accel, published=published, stamp_offset_ns=offsets, sensor_faults=faults,
                       sensor_state=state)
