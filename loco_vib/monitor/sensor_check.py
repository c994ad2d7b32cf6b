"""The monitor's sensor check: is the channel telling the truth, before its bands are believed?

Per point, from the data alone (no ground truth), each finding with the rule that raises it:

- ``dropout`` (alarm): no block for ``dropout_timeout_s`` while the other points (or the wall
  clock, in the node) go on; (warn): blocks lost — a stamp gap — within the last window length;
- ``flatline`` (alarm): on some axis a run of exactly equal samples lasts ≥ ``flatline_min_s``
  (a stuck sensor or a frozen DAQ channel repeats its value; a live signal with sensor noise does
  not repeat one 24-bit value for 1000 samples); the other statistics are then not judged;
- ``clipping`` (warn): ≥ ``clip_samples`` samples of an axis sit exactly on its extreme value
  (a continuous signal reaches its maximum once; a clipped one plateaus there);
- ``spikes`` (warn): ≥ ``spike_count`` single displaced samples (``spike_count`` below gives the
  rule): an electrical spike is added after the anti-alias filter and moves one sample off its
  neighbours, so the second difference r shows (−A/2, A, −A/2); a mechanical impact (wheel flat,
  spall) arrives through the structure and the chain's filters, breaks the slope at one sample and
  rings, so its largest r has neighbours far from −r/2 (share of −r ≤ 0.22 on the FE faults in
  bench_sensors, 0.50 for the chain's spikes). Impacts are the machine, not a sensor finding. The
  spike must also stand k σ above the signal within ±``SPIKE_LOCAL_HALF_WIDTH`` samples (``local_sigma``):
  a window whose level rises inside it otherwise has Gaussian samples in the pattern by chance;
- ``bias`` (warn): |window mean| of an axis above ``bias_limit_m_s2`` and above
  ``bias_rms_fraction`` of its RMS (after the AC coupling of an IEPE channel the true mean is ~0;
  a DC level is electrical; an impulsive fault signal's 1-s mean is not exactly 0, hence the RMS part);
- ``gain`` (warn) and ``noise`` (warn): against the point's own healthy reference, learned over the
  first ``reference_windows`` windows per 5 % speed bin (needs such a learning period; the node
  and analyze learn it over ``baseline_windows``). Per axis the window's power in octave bands
  (``gain_bands``: octaves down from ``hf_band_fraction[0]``·fs to ``gain_band_low_hz``) is divided
  by the reference's (median over the reference windows); of the bands holding at least
  ``gain_band_min_share`` of the axis's reference power (≥ ``gain_min_bands`` = 4 of them, else
  gain is not judged; ``common_band_factor`` says why not 3),
  gain = the median ratio outside [1/gain_ratio, gain_ratio] (amplitude) AND every one of those
  bands within ±``gain_spread_db`` of that median. A sensitivity error scales the whole spectrum by
  one factor; a machine that vibrates more (a spall lifts the resonance and high bands far more
  than the mesh band, a wheel flat the low ones) changes its shape, which is not a sensor finding.
  The limit: in bench_sensors (README) the bands' largest deviation from their median was at most
  2.22 dB in a healthy window at 3200 rpm (4 points × 3 axes, 6 chain seeds) and 2.66 dB at
  4500 rpm (the largest of the operating points measured; a pure gain of 0.5 or 2 leaves the same
  spread), and on the mechanical faults wherever their median had moved beyond ±3 dB at least
  6.1 dB at 3200 rpm but 3.95 dB for a cracked tooth at 4500 rpm (the former 4 dB called that a
  gain in 2 of 16 windows). 3.3 dB lies midway between 2.66 and 3.95: a margin of only 0.65 dB
  either side. That rule sees one channel only, so a machine that vibrates more broadband (a rougher
  track, a growing fault) can pass it as one factor (×1.41–1.72 on three shipped scenarios); in
  a session with ≥ 3 points its finding is therefore a candidate (``gain_candidates``) that the
  transmissibility of the same window set confirms or rejects
  (``transfer_check.gain_confirmations``: a sensitivity moves that channel's transmissibility to
  every other point by its factor, a change of the source does not), reported one window later.
  Noise: the
  high-frequency floor (median bin power in ``hf_band_fraction`` of fs) up by more than
  ``noise_ratio`` beyond the broadband RMS ratio AND the signal in that band Gaussian (kurtosis ≤
  ``noise_max_kurtosis``): added loose-mount noise is Gaussian there (kurtosis ≤ 3.2 in
  bench_sensors), a bearing spall's impacts lift the same floor as bursts (kurtosis ≥ 30 wherever
  they met the floor condition). A window only half noisy has kurtosis ~6, so noise is found one
  window later than the floor alone would find it. Where the window's speed has no reference (a
  ramp beyond the learnt bins), noise is judged across points instead (``cross_point_noise``: the
  floor more than ``cross_noise_db`` above the other points' median, and Gaussian), and so is gain
  (``transfer_check.TransferGainCheck``: a point's transmissibility to the other points, at the
  frequencies coherent in the reference and the window, moved by more than ``cross_gain_db``);
- ``timing`` (warn): the point's block stamps are shifted against the median of the other points'
  by more than ``timing_tolerance_s`` (modulo the block period; the DAQ boards stamp the same
  block boundaries when their clocks agree).

What a band does while its sensor is faulty (the rule, documented in the README):
- dropout, flatline, spikes, clipping → the window's bands are WITHHELD: not evaluated, their
  persistence is frozen (the state stays what it was on trusted data), the point's message says why;
  such a window can never raise a bearing or gear state;
- bias, gain, noise, timing, polarity → the bands are evaluated (a DC level is removed by the de-meaning, the
  CFAR decisions are scale-free, a stamp shift moves no spectral line) but flagged unreliable:
  ``sensor.state`` says so next to them, and levels judged against thresholds or a baseline carry
  the gain error.
- ``polarity`` (warn, flagged): a sensor mounted upside down leaves every single-channel statistic
  unchanged, so it is judged across points, by the cross-spectral phase at the frequencies where
  two points' axes are coherent, against a reference of those phases that is not keyed on speed
  (``loco_vib.monitor.polarity``, where the rule and its numbers are). Needs ≥ 3 points and the
  reference.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from loco_vib.sim.settings import SettingSpec, SpecLimits

STATE_RANK = {'ok': 0, 'warn': 1, 'alarm': 2}
FAULT_NAMES = ('dropout', 'flatline', 'spikes', 'clipping', 'gain', 'bias', 'noise', 'timing', 'polarity')
WITHHOLDING = ('dropout', 'flatline', 'spikes', 'clipping')   # bands not evaluated while present
GAIN_MIN_BANDS = 4               # judged octave bands the gain rule needs (fewer: gain not judged)
SPIKE_NEIGHBOUR_TOLERANCE = 0.15  # each neighbour's r within ±this·|r| of −r/2 (spike_count)
SPIKE_LOCAL_HALF_WIDTH = 100     # samples each side of a spike candidate for its local σ (5 ms at 20 kHz)
# which finding an injected simulator fault (loco_vib.sim.settings, sensor.<point>.<kind>) should
# produce; sign_flip: none (see above)
EXPECTED_FINDING = {'dropout': 'dropout', 'block_loss_probability': 'dropout', 'stuck': 'flatline',
                    'spike_rate_hz': 'spikes', 'gain': 'gain', 'bias_m_s2': 'bias', 'extra_noise_m_s2': 'noise',
                    'time_offset_ms': 'timing', 'sign_flip': 'polarity'}


SENSOR_CHECK_PREFIX = 'sensor_check.'


def _limit(field_name, default, description, unit='', lo=None, hi=None):
    return SettingSpec(SENSOR_CHECK_PREFIX + field_name, default, description, unit, lo, hi)


# The sensor check's limits a user tunes to their sensors: the monitor node's ``sensor_check.<field>``
# parameters (start-up only) and the validation of SensorCheckSettings, one table. The ranges are
# physical: a limit beyond them finds nothing or everything (a kurtosis below Gaussian 3, a gain
# ratio of 1, a correlation |r| of 1).
SENSOR_CHECK_SPECS = (
    _limit('enabled', True, 'run the sensor check (false: every point ok, bands never withheld)'),
    _limit('dropout_timeout_s', 1.0, 'dropout alarm after this long without a block while the other points go on',
           's', 0.05, 60.0),
    _limit('flatline_min_s', 0.05, 'flatline alarm when an axis repeats one value for this long', 's',
           0.001, 10.0),
    _limit('clip_samples', 5, 'clipping warn at this many samples of an axis exactly on its extreme value', '',
           2, 100000),
    _limit('spike_k', 12.0, 'a spike stands this many robust sigmas above its local signal (second difference)',
           '1', 3.0, 100.0),
    _limit('spike_count', 2, 'spikes warn at this many displaced single samples per window', '', 1, 100000),
    _limit('bias_limit_m_s2', 0.5, 'bias warn when an axis\'s window mean exceeds this (and bias_rms_fraction '
           'of its RMS)', 'm/s^2', 0.001, 1000.0),
    _limit('bias_rms_fraction', 0.1, 'bias warn only when the mean also exceeds this fraction of the RMS', '1',
           0.0, 10.0),
    _limit('gain_ratio', 1.41, 'gain warn when the octave bands\' median ratio (amplitude) to the healthy '
           'reference is outside [1/this, this] (1.41: 3 dB)', '1', 1.01, 10.0),
    _limit('gain_spread_db', 3.3, 'gain judged only when every judged band lies within this of the bands\' '
           'median ratio', 'dB', 0.1, 40.0),
    _limit('noise_ratio', 10.0, 'noise warn when the high-frequency floor (amplitude) rose by this factor beyond '
           'the broadband RMS change (10: 20 dB)', '1', 1.01, 1.0e4),
    _limit('noise_max_kurtosis', 4.0, 'noise only when the high-frequency band is Gaussian: kurtosis at most '
           'this (Gaussian 3, impacts far above)', '1', 3.0, 1000.0),
    _limit('cross_noise_db', 32.0, 'where no reference: noise warn when the floor is this far above the other '
           'points\' median', 'dB', 1.0, 100.0),
    _limit('cross_gain_db', 3.0, 'where no reference: gain warn when a point\'s transmissibility to the other points '
           '(coherent frequencies) moved by more than this', 'dB', 0.1, 40.0),
    _limit('cross_gain_min_coherence', 0.9, 'where no reference: the gain across points judges the frequencies '
           'with at least this coherence, in the reference and the window', '1', 0.1, 0.999),
    _limit('cross_gain_min_cells', 8, 'where no reference: a point pair is judged on at least this many coherent '
           '(axis, frequency) cells', '', 1, 10000),
    _limit('cross_gain_min_agreement', 0.5, 'where no reference: gain across points only when at least this share '
           'of the point\'s coherent cells moved with its median shift (within 3 dB)', '1', 0.05, 1.0),
    _limit('timing_tolerance_s', 2.0e-4, 'timing warn when the block stamps are shifted by more than this '
           'against the other points', 's', 1.0e-6, 1.0),
    _limit('polarity_coherence', 0.8, 'polarity judged at the frequencies where two points\' axes have at least '
           'this coherence (gamma^2), in the window and the reference', '1', 0.3, 0.99),
    _limit('polarity_agreement', -0.15, 'polarity warn when an axis\'s cross-spectral phase agreement with every other '
           'point is below this (mean cosine of the phase change: healthy +1, turned -1)', '1', -0.95, 0.95),
)

# Limits of the check's internals (not parameters: their values are argued in the docstring above),
# validated by the same rule.
_INTERNAL_SPECS = (
    _limit('spike_neighbour_tolerance', SPIKE_NEIGHBOUR_TOLERANCE, 'spike neighbours within this of -r/2', '1',
           0.01, 0.45),
    _limit('gain_band_min_share', 1e-3, 'octave bands judged hold this share of the reference power', '1',
           1e-9, 0.5),
    _limit('gain_band_low_hz', 20.0, 'lowest octave band edge', 'Hz', 1.0, 10000.0),
    _limit('gain_min_bands', GAIN_MIN_BANDS, 'judged bands the gain rule needs', '', 3, 30),
)

_DEFAULT = {s.name[len(SENSOR_CHECK_PREFIX):]: s.default for s in SENSOR_CHECK_SPECS + _INTERNAL_SPECS}


@dataclass
class SensorCheckSettings(SpecLimits):
    """The sensor check's limits; the fields named in SENSOR_CHECK_SPECS (and _INTERNAL_SPECS) are
    checked against those ranges (SettingError, a ValueError, naming ``sensor_check.<field>`` and the
    limit); their defaults are the specs' (one definition)."""
    PREFIX = SENSOR_CHECK_PREFIX
    SPECS = SENSOR_CHECK_SPECS + _INTERNAL_SPECS

    enabled: bool = _DEFAULT['enabled']        # False: always ok, never withholds (the bench's "before")
    dropout_timeout_s: float = _DEFAULT['dropout_timeout_s']
    flatline_min_s: float = _DEFAULT['flatline_min_s']
    clip_samples: int = _DEFAULT['clip_samples']
    spike_k: float = _DEFAULT['spike_k']
    spike_count: int = _DEFAULT['spike_count']
    spike_neighbour_tolerance: float = _DEFAULT['spike_neighbour_tolerance']
    bias_limit_m_s2: float = _DEFAULT['bias_limit_m_s2']
    bias_rms_fraction: float = _DEFAULT['bias_rms_fraction']
    reference_windows: int = 0                 # 0: gain and noise not checked
    gain_ratio: float = _DEFAULT['gain_ratio']  # 1.41: ±3 dB
    gain_spread_db: float = _DEFAULT['gain_spread_db']
    gain_band_min_share: float = _DEFAULT['gain_band_min_share']
    gain_band_low_hz: float = _DEFAULT['gain_band_low_hz']
    gain_min_bands: int = _DEFAULT['gain_min_bands']   # ≥ 3: a shape to compare
    noise_ratio: float = _DEFAULT['noise_ratio']       # 10: +20 dB of HF floor beyond the broadband change
    noise_max_kurtosis: float = _DEFAULT['noise_max_kurtosis']
    hf_band_fraction: tuple = (0.35, 0.44)
    cross_noise_db: float = _DEFAULT['cross_noise_db']
    cross_gain_db: float = _DEFAULT['cross_gain_db']
    cross_gain_min_coherence: float = _DEFAULT['cross_gain_min_coherence']
    cross_gain_min_cells: int = _DEFAULT['cross_gain_min_cells']
    cross_gain_min_agreement: float = _DEFAULT['cross_gain_min_agreement']
    timing_tolerance_s: float = _DEFAULT['timing_tolerance_s']
    polarity_band_hz: tuple = (20.0, 5000.0)
    polarity_coherence: float = _DEFAULT['polarity_coherence']
    polarity_agreement: float = _DEFAULT['polarity_agreement']
    speed_step: float = 0.05

@dataclass
class SensorStatus:
    """The sensor check's verdict for a point: state ok|warn|alarm, the faults (names from
    FAULT_NAMES) and one line of detail per fault."""
    state: str = 'ok'
    faults: tuple = ()
    details: dict = field(default_factory=dict)

    @property
    def fault_text(self):
        """'none', one name, or a comma-separated list (the /diagnostics ``sensor.fault`` value)."""
        return ','.join(self.faults) if self.faults else 'none'

    @property
    def withholds(self):
        return any(f in WITHHOLDING for f in self.faults)

    @property
    def message(self):
        return '; '.join(f'{f}: {self.details[f]}' for f in self.faults)

    def to_dict(self):
        return {'state': self.state, 'fault': self.fault_text, 'faults': list(self.faults), 'details': dict(self.details)}


def _status(found, dead=False):
    faults = tuple(f for f in FAULT_NAMES if f in found)
    state = 'alarm' if dead or 'flatline' in faults else 'warn' if faults else 'ok'
    return SensorStatus(state, faults, {f: found[f] for f in faults})


def speed_bin(rpm, step):
    """The speed bin of a motor speed ``rpm`` > 0 on a logarithmic grid of relative width ``step``
    (0.05: 5 % bins): round(ln rpm / ln(1 + step)). The one bin rule of the sensor reference, the
    band baseline and the scoring twins."""
    return int(round(math.log(rpm) / math.log1p(step)))


def second_difference(x):
    """r (n,) = x[n] − (x[n−1] + x[n+1])/2 of x (n,), 0 at the ends: a displaced sample's pattern."""
    x = np.asarray(x, dtype=float)
    r = np.zeros_like(x)
    r[1:-1] = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    return r


def robust_sigma(r):
    """σ of r (n,) = 1.4826·MAD (its standard deviation when the MAD is 0)."""
    sigma = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return sigma if sigma > 0 else float(np.std(r))


def second_difference_outliers(x, k):
    """The candidates of the spikes rule in x (n,): (r, σ, indices). r (n,) = ``second_difference``,
    σ = ``robust_sigma`` of r, indices the samples at least 7 from either end with |r| > k·σ (none when
    x has fewer than 16 samples or σ = 0)."""
    r = second_difference(x)
    if r.size < 16:
        return r, 0.0, np.zeros(0, dtype=int)
    sigma = robust_sigma(r)
    if not sigma > 0:
        return r, sigma, np.zeros(0, dtype=int)
    cand = np.flatnonzero(np.abs(r) > k * sigma)
    return r, sigma, cand[(cand >= 7) & (cand < r.size - 7)]


def local_sigma(r, i, half_width):
    """Robust σ (1.4826·MAD) of r (n,) within ±half_width samples of index i, the three samples
    i−1 … i+1 left out (a spike's own pattern): the scale of the signal around one sample; 0 when
    no sample is left (half_width ≤ 1: no local condition, the rule of 3f32eda)."""
    seg = np.concatenate((r[max(i - half_width, 0):max(i - 1, 0)], r[i + 2:i + half_width + 1]))
    return 1.4826 * float(np.median(np.abs(seg - np.median(seg)))) if seg.size else 0.0


def spike_count(x, k, tolerance=SPIKE_NEIGHBOUR_TOLERANCE, local_half_width=SPIKE_LOCAL_HALF_WIDTH):
    """Single displaced samples in x (n,): the electrical spike, told from a mechanical impact.
    r = x[n] − (x[n−1] + x[n+1])/2 (σ = 1.4826·MAD of r). One sample displaced by A (an EMI spike or
    a bit error, added after the anti-alias filter) gives r = (−A/2, A, −A/2) and nothing around;
    a spike is a sample with |r| > k·σ whose two neighbours both have the opposite sign and lie
    within ±tolerance·|r| of −r/2, and whose |r| is three times every |r| 2 … 6 samples away, and
    above k times the robust σ of r within ±local_half_width samples (``local_sigma``).
    An impact through the structure and the chain's filters breaks the slope instead and rings:
    its two neighbours are far from equal (one near 0 or of r's own sign). In bench_sensors the
    smaller neighbour's share of −r was ≤ 0.22 on the wheel flat and inner-race spall (the FE
    signal; ≤ 0.04 through the IEPE chain) and 0.498–0.502 for the chain's spikes; the default
    tolerance 0.15 accepts 0.35–0.65, 0.35 about midway.
    The local σ: the window's σ presumes one level throughout. Where the level rises within the
    window (loose-mount noise switched on, in bench_sensors) thousands of samples of the loud part
    exceed k window-σ, and a few fall into the neighbour pattern by chance (Gaussian noise does: 3
    in the window across the onset of ``extra_noise_m_s2`` 1.0 in 4 of 6 trials, which withheld its
    bands); against the signal around them they are ordinary: 1.7–4.3 local σ (28 samples,
    bench_sensors), the chain's 200 m/s² spikes 935–11260 local σ (984 samples). k = 12 lies 2.8×
    above the first; on that loud noise itself a 200 m/s² spike is still about 170 σ.
    Returns the count. The conditions are tested cheapest first (the same samples pass them in any
    order): the neighbour pattern over the whole window at once, the local σ at the few samples with
    it, the window's σ (two medians of the whole window) only when one of them is left."""
    r = second_difference(x)
    if r.size < 16:
        return 0
    hits = [i for i in displaced_samples(r, tolerance).tolist() if abs(r[i]) > k * local_sigma(r, i, local_half_width)]
    if not hits:
        return 0
    sigma = robust_sigma(r)
    return sum(1 for i in hits if sigma > 0 and abs(r[i]) > k * sigma)


_AROUND = np.array([-6, -5, -4, -3, -2, 2, 3, 4, 5, 6])     # the samples a displaced one's |r| dominates


def displaced_samples(r, tolerance=SPIKE_NEIGHBOUR_TOLERANCE, at=None):
    """The indices of ``at`` (default: every i with 7 ≤ i < n − 7) at which the second difference
    r (n,) has one displaced sample's pattern: both neighbours within ±tolerance·|r[i]| of −r[i]/2,
    and every |r| 2 … 6 samples away at most |r[i]|/3 (``spike_count`` without its k σ conditions),
    for all of them at once."""
    if at is None:                                   # slices: no gathers over the whole window
        i, before, v, after = np.arange(7, r.size - 7), r[6:-8], r[7:-7], r[8:-6]
    else:
        i = np.asarray(at, dtype=np.intp).reshape(-1)
        before, v, after = r[i - 1], r[i], r[i + 1]
    limit = tolerance * np.abs(v)
    i = i[(np.abs(before + 0.5 * v) <= limit) & (np.abs(after + 0.5 * v) <= limit)]
    alone = np.abs(r[i[:, None] + _AROUND]).max(axis=1, initial=0.0) <= np.abs(r[i]) / 3
    return i[alone]


def displaced_sample(r, i, tolerance=SPIKE_NEIGHBOUR_TOLERANCE):
    """Whether the second difference r (n,) has one displaced sample's pattern at i (6 < i < n − 7):
    ``displaced_samples`` at that one index."""
    return bool(displaced_samples(r, tolerance, at=[i]).size)


def _longest_constant_run(x):
    """Length (samples) of the longest run of exactly equal consecutive samples."""
    same = np.concatenate(([False], np.diff(x) == 0, [False]))
    edges = np.flatnonzero(np.diff(same.astype(np.int8)))
    if edges.size == 0:
        return 1
    return int((edges[1::2] - edges[::2]).max()) + 1


def window_findings(a, fs, st: SensorCheckSettings):
    """Signal findings of one window a (3, n) m/s² at fs Hz: {fault: detail} for flatline, clipping,
    spikes, bias (gain and noise need a reference: ``SensorCheck``)."""
    found = {}
    min_run = max(2, int(round(st.flatline_min_s * fs)))
    repeating = np.flatnonzero(np.any(a[:, 1:] == a[:, :-1], axis=1))   # other axes: runs of 1 sample
    for axis in repeating.tolist():
        run = _longest_constant_run(a[axis])
        if run >= min_run:
            found['flatline'] = f'axis {axis} constant at {a[axis, -1]:.4g} m/s² for {run / fs:.2f} s'
    if found:
        return found         # a stuck channel's other statistics mean nothing
    top, bottom = a.max(axis=1), a.min(axis=1)
    at_max = np.count_nonzero(a == top[:, None], axis=1)
    at_min = np.count_nonzero(a == bottom[:, None], axis=1)
    means, stds = a.mean(axis=1), a.std(axis=1)
    for axis, x in enumerate(a):
        n_top, n_bottom = int(at_max[axis]), int(at_min[axis])
        if max(n_top, n_bottom) >= st.clip_samples:
            level = top[axis] if n_top >= n_bottom else bottom[axis]
            found.setdefault('clipping', f'axis {axis}: {max(n_top, n_bottom)} samples at {level:.4g} m/s²')
        n_sp = spike_count(x, st.spike_k, st.spike_neighbour_tolerance)
        if n_sp >= st.spike_count:
            found.setdefault('spikes', f'axis {axis}: {n_sp} single-sample spikes in {x.size / fs:.2g} s')
        mean = float(means[axis])
        limit = max(st.bias_limit_m_s2, st.bias_rms_fraction * float(stds[axis]))
        if abs(mean) > limit:
            found.setdefault('bias', f'axis {axis} mean {mean:+.3g} m/s² (limit ±{limit:.3g})')
    return found


def gain_bands(fs, st):
    """Edges (Hz, ascending) of the octave bands the gain rule compares: octaves down from the noise
    rule's high-frequency band (``hf_band_fraction[0]``·fs) while the lower edge stays ≥
    ``gain_band_low_hz`` (20 kHz: 27.3, 54.7, …, 3500, 7000 Hz, eight bands)."""
    top = st.hf_band_fraction[0] * fs
    n = max(1, int(math.floor(math.log2(top / st.gain_band_low_hz))))
    return top / 2.0 ** np.arange(n, -1, -1)


def _levels(a, fs, st):
    """The reference quantities of a window a (3, n) m/s² at fs Hz, per axis: broadband RMS (m/s²),
    high-frequency floor and the power in each ``gain_bands`` octave ((3, n_bands), m²/s⁴, from the
    periodogram of the de-meaned window: numpy's rfft, which scipy.signal.periodogram wraps at 5×
    the cost). The floor is the root of the median bin power of ``hf_band_fraction`` of fs (robust
    to the sparse lines and bursts a structure has up there, which make the band's total power
    vary tenfold between windows; white noise lifts every bin)."""
    x = a - a.mean(axis=1, keepdims=True)
    spec = np.abs(np.fft.rfft(x, axis=1)) ** 2
    f = np.fft.rfftfreq(a.shape[1], 1.0 / fs)
    lo, hi = st.hf_band_fraction
    sel = (f >= lo * fs) & (f <= hi * fs)
    idx = np.searchsorted(f, gain_bands(fs, st))
    cum = np.concatenate([np.zeros((3, 1)), np.cumsum(spec, axis=1, dtype=float)], axis=1)
    bands = (cum[:, idx[1:]] - cum[:, idx[:-1]]) * (2.0 / (fs * a.shape[1]))   # bins lo <= f < hi
    return x.std(axis=1), np.sqrt(np.median(spec[:, sel], axis=1) + 1e-300), bands


def median_levels(windows_levels):
    """The reference of a list of ``_levels`` results: the median over the windows of each quantity,
    (rms (3,), hf (3,), bands (3, n_bands))."""
    return tuple(np.median(np.array(q), axis=0) for q in zip(*windows_levels))


def common_band_factor(band_power, ref_band_power, min_share, min_bands=GAIN_MIN_BANDS):
    """How one axis's spectrum changed against its reference, per octave band: band_power and
    ref_band_power (n_bands,) m²/s⁴ (``_levels``). The judged bands are those holding at least
    min_share of the reference's total power (the others carry random low-frequency content or the
    sensor's noise floor, whose window-to-window scatter is several dB). Returns (factor, spread_db,
    n): the median of the judged bands' power ratios as an amplitude ratio, the largest deviation
    (dB) of a judged band's ratio from that median, and the number of judged bands; None when fewer
    than min_bands bands are judged. Why 4, not 3: of three bands the median is the middle one, so a
    machine that lifts them along a slope shows only half the slope as spread: a 50 mm wheel flat at
    1600 rpm lifts bearing_left's axial 219–1750 Hz octaves by 31, 35 and 38 dB (the other octaves
    by 27–48 dB), a spread of 3.6 dB, inside the former ±4 dB (a gain finding in every window,
    bench_sensors; 0.3 dB above today's 3.3 dB); with ≥ 4 judged bands the least spread of the
    mechanical faults at 1600 rpm was 5.7 dB."""
    ref = np.maximum(np.asarray(ref_band_power, dtype=float), 1e-300)
    judged = ref >= min_share * ref.sum()
    if np.count_nonzero(judged) < min_bands:
        return None
    ratio_db = 10.0 * np.log10(np.maximum(np.asarray(band_power, dtype=float)[judged], 1e-300) / ref[judged])
    common_db = float(np.median(ratio_db))
    return 10.0 ** (common_db / 20.0), float(np.max(np.abs(ratio_db - common_db))), int(ratio_db.size)


def hf_kurtosis(x, fs, st):
    """Kurtosis (Pearson, 3 for Gaussian) of x (n,) m/s² band-passed to ``hf_band_fraction`` of fs
    (4th-order Butterworth, forward-backward): whether what lifted the high-frequency floor is noise
    (Gaussian) or impacts (bursts)."""
    from scipy import signal, stats
    sos = signal.butter(4, [f * fs for f in st.hf_band_fraction], 'bandpass', fs=fs, output='sos')
    return float(stats.kurtosis(signal.sosfiltfilt(sos, np.asarray(x, dtype=float) - np.mean(x)), fisher=False))


class SensorCheck:
    """The sensor check of one point, fed by its PointMonitor (blocks, windows) and its owner (silence,
    timing). ``status()`` combines the latest window's findings with the stream findings."""

    def __init__(self, settings: SensorCheckSettings = None):
        self.settings = settings or SensorCheckSettings()
        self._window = {}
        self._gaps = []                 # data times (s) of stamp gaps
        self._silence = None            # detail text while no data arrives
        self._timing = None
        self._reference = {}            # speed bin -> list of _levels (rms (3,), hf (3,), bands (3, nb))
        self._reference_count = 0
        self._newest = None
        self._gap_memory_s = 1.0
        self._polarity = None
        self._cross_noise = None
        self._cross_gain = None
        self.last_levels = None         # ``_levels`` of the latest window, when it was computed
        self.unreferenced = False       # the latest window: learnt out, speed known, no reference for it
        # True while a session judges this point's transmissibility (``TransferGainCheck``): the
        # octave-band rule's gain is then a candidate it confirms or rejects, not a finding
        self.gain_cross_checked = False
        self.gain_candidates = {}       # the latest window's: axis -> (factor, spread dB, bands, detail)

    def _gap_finding(self):
        if not self._gaps:
            return None
        lost = sum(g for _, g in self._gaps)
        return (f'{len(self._gaps)} gap(s), {lost * 1e3:.0f} ms of data lost in the last '
                f'{self._gap_memory_s:g} s')

    @property
    def learning(self):
        return self._reference_count < self.settings.reference_windows

    def on_gap(self, t_s, gap_s):
        """A stamp gap of gap_s seconds before data time t_s (lost blocks)."""
        self._gaps.append((t_s, gap_s))

    def on_data(self, t_newest_s):
        """Newest sample time (s): gaps older than one reference window are forgotten."""
        self._newest = t_newest_s
        horizon = t_newest_s - self._gap_memory_s
        self._gaps = [(t, g) for t, g in self._gaps if t > horizon]

    def on_window(self, t_end_s, a, fs, rpm):
        """Findings of the window ending at t_end_s (s): a (3, n) m/s², fs Hz, motor rpm (nan: unknown)."""
        st = self.settings
        self._gap_memory_s = a.shape[1] / fs
        self.last_levels, self.unreferenced, self.gain_candidates = None, False, {}
        if not st.enabled:
            self._window = {}        # status() is ok whatever a window shows: nothing to compute
            return
        found = window_findings(a, fs, st)
        if st.reference_windows and not (set(found) & set(WITHHOLDING)):
            self._compare_reference(a, fs, rpm, found)
        self._window = found

    def _speed_bin(self, rpm):
        if not (rpm and math.isfinite(rpm) and rpm > 0):
            return None
        return speed_bin(rpm, self.settings.speed_step)

    def _reference_levels(self, speed_bin):
        """The reference of ``speed_bin`` (or of a neighbouring bin): ``median_levels`` of its
        learned windows, or None when none was learned there."""
        ref = (self._reference.get(speed_bin) or self._reference.get(speed_bin - 1)
               or self._reference.get(speed_bin + 1))
        return median_levels(ref) if ref else None

    def _compare_reference(self, a, fs, rpm, found):
        st = self.settings
        levels = _levels(a, fs, st)
        self.last_levels = levels
        b = self._speed_bin(rpm)
        if b is None:
            return
        if self.learning:
            self._reference.setdefault(b, []).append(levels)
            self._reference_count += 1
            return
        ref = self._reference_levels(b)
        if ref is not None:
            self._judge_levels(a, fs, b, levels, ref, found)
        else:
            self.unreferenced = True     # judged across points instead (cross_point_noise)

    def _judge_levels(self, a, fs, speed_bin, levels, ref, found):
        """The gain and noise rules: the window's (rms, hf, bands) ``levels`` of ``a`` (3, n) at ``fs`` Hz,
        in ``speed_bin``, against the reference levels ``ref``; findings go into ``found``."""
        st = self.settings
        ref_rms, ref_hf, ref_bands = ref
        rms, hf, bands = levels
        g = rms / np.maximum(ref_rms, 1e-300)
        h = hf / np.maximum(ref_hf, 1e-300)
        for axis in range(3):
            if h[axis] > st.noise_ratio * max(g[axis], 1.0):
                kurt = hf_kurtosis(a[axis], fs, st)
                if kurt <= st.noise_max_kurtosis:
                    found.setdefault('noise', f'axis {axis}: high-frequency floor ×{h[axis]:.2f} of the reference '
                                              f'(broadband ×{g[axis]:.2f}), Gaussian (kurtosis {kurt:.2f})')
                continue          # Gaussian: noise; bursts: impacts lifted the floor, not a sensor finding
            common = common_band_factor(bands[axis], ref_bands[axis], st.gain_band_min_share, st.gain_min_bands)
            if common is None:
                continue
            factor, spread_db, n = common
            # one factor in every band: the sensitivity; a changed shape: the machine (no finding)
            if not 1.0 / st.gain_ratio <= factor <= st.gain_ratio and spread_db <= st.gain_spread_db:
                detail = (f'axis {axis}: level ×{factor:.2f} of the reference in all {n} judged octave bands '
                          f'(within ±{spread_db:.1f} dB)')
                if self.gain_cross_checked:     # the session's transmissibility decides (gain_confirmations)
                    self.gain_candidates[axis] = (factor, spread_db, n, detail)
                else:
                    found.setdefault('gain', detail)

    def set_silence(self, silent_s):
        """Time without data (s), from the owner's clock; None or below the timeout clears it."""
        st = self.settings
        self._silence = None if silent_s is None or silent_s < st.dropout_timeout_s else \
            f'no data for {silent_s:.1f} s'

    def set_timing(self, offset_s):
        """Stamp shift against the other points (s, from ``timing_offsets``), or None."""
        ok = offset_s is None or abs(offset_s) <= self.settings.timing_tolerance_s
        self._timing = None if ok else f'stamps {offset_s * 1e3:+.3f} ms against the other points'

    def set_polarity(self, detail):
        """The cross-point polarity finding (text), or None."""
        self._polarity = detail

    def set_cross_noise(self, detail):
        """The cross-point noise finding (text, ``cross_point_noise``), or None."""
        self._cross_noise = detail

    def set_cross_gain(self, detail):
        """The cross-point gain finding (text, ``transfer_check.TransferGainCheck``: the transmissibility
        rule where no reference exists, or an octave-band candidate it confirmed), or None."""
        self._cross_gain = detail

    def status(self):
        if not self.settings.enabled:
            return SensorStatus()
        found = dict(self._window)
        gaps = self._gap_finding()
        if gaps:
            found['dropout'] = gaps
        if self._silence:
            found = {'dropout': self._silence}
        if self._timing:
            found['timing'] = self._timing
        if self._polarity:
            found['polarity'] = self._polarity
        if self._cross_noise and 'noise' not in found and 'dropout' not in found:
            found['noise'] = self._cross_noise
        if self._cross_gain and 'gain' not in found and 'dropout' not in found:
            found['gain'] = self._cross_gain
        return _status(found, dead=bool(self._silence))


def timing_offsets(stamps_ns, period_ns):
    """Per point, the shift (s) of its newest block stamp against the median of the other points',
    modulo the block period (so points need not be at the same block). stamps_ns: point -> stamp;
    period_ns: block period. Fewer than 3 points: None for each (no majority to compare with)."""
    if len(stamps_ns) < 3 or not period_ns:
        return {p: None for p in stamps_ns}
    ref = min(stamps_ns.values())
    phase = {p: ((s - ref + period_ns / 2) % period_ns) - period_ns / 2 for p, s in stamps_ns.items()}
    out = {}
    for p in stamps_ns:
        others = [v for q, v in phase.items() if q != p]
        med = float(np.median(others))
        d = ((phase[p] - med + period_ns / 2) % period_ns) - period_ns / 2
        out[p] = d * 1e-9
    return out


def cross_point_noise(checks, windows, fs, settings):
    """The noise rule where a point has no reference for the window's speed (a ramp beyond the learnt
    bins: the per-bin rule judges nothing there), judged against the other points instead: checks
    {point: SensorCheck} whose latest windows ``windows`` {point: (3, n) m/s²} end at the same grid
    time, fs Hz. A point whose latest window was ``unreferenced`` is a noise finding where on some
    axis its high-frequency floor (``_levels``) lies more than ``cross_noise_db`` above the median of
    the other points' floors on that axis AND the signal in that band is Gaussian (kurtosis ≤
    ``noise_max_kurtosis``, as the per-bin rule). Needs ≥ 3 points with levels. Returns
    {point: detail}.

    Why the other points' floor: added loose-mount noise is one channel's, the machine's own floor
    at 7–8.8 kHz rises and falls with speed and torque at every point of the axle. Healthy, a point's
    floor lay at most 24.3 dB above the others' median over acceleration_run after its learning
    windows (wheel_right at 4355 rpm under 4500 N·m) and 20.8 dB on the operating axis's records
    (bench_sensors ``cross``); with ``extra_noise_m_s2`` 1.0 on bearing_left during acceleration_run
    it lay 39.6 dB above in 95 % of the windows after the onset (median 46.1 dB). 32 dB is about
    midway. The learning windows at 10 rpm reached 32 dB on the wheels (measured before 374c5fc): one
    displaced sample at a re-basing (README Known limits), an impulse whose band kurtosis is far above 4. The same-bin
    rule keeps the windows that have a reference: it is 12 dB more sensitive (+20 dB against the
    point's own floor)."""
    names = [p for p in sorted(checks) if checks[p].last_levels is not None]
    if len(names) < 3:
        return {}
    floor_db = np.array([20.0 * np.log10(np.maximum(checks[p].last_levels[1], 1e-300)) for p in names])
    out = {}
    for i, p in enumerate(names):
        if not checks[p].unreferenced:
            continue
        above = floor_db[i] - np.median(np.delete(floor_db, i, axis=0), axis=0)
        for axis in np.flatnonzero(above > settings.cross_noise_db):
            kurt = hf_kurtosis(windows[p][axis], fs, settings)
            if kurt <= settings.noise_max_kurtosis:
                out[p] = (f'axis {axis}: high-frequency floor {above[axis]:+.1f} dB against the other points\' '
                          f'median (no reference at this speed), Gaussian (kurtosis {kurt:.2f})')
                break
    return out
