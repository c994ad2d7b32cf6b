"""Settings and results of the condition monitor: MonitorSettings (what is tuned), BandResult (one
band in one window), PointReport (one point in one window), parse_demod_band."""
from dataclasses import dataclass, field, fields

import numpy as np

from loco_vib.config.limits import MONITOR_UPDATE_PERIOD_S, MONITOR_WINDOW_S
from loco_vib.monitor import detection
from loco_vib.monitor.bands import BAND_NAMES
from loco_vib.monitor.long_record import LongRecordSettings
from loco_vib.monitor.sensor_check import SensorCheckSettings, SensorStatus

STATE_LEVEL = {'ok': 0, 'warn': 1, 'alarm': 2}


def parse_demod_band(text):
    """'kurtogram' | 'resonance' | 'lo_hz,hi_hz' (text from a parameter or the command line) → the
    ``MonitorSettings.demod_band`` value. Raises ValueError naming the accepted forms."""
    if text in ('kurtogram', 'resonance'):
        return text
    try:
        return tuple(float(v) for v in text.split(','))
    except ValueError:
        raise ValueError(f"must be 'kurtogram', 'resonance' or 'lo_hz,hi_hz', got {text!r}") from None


class DemodBandError(Exception):
    """An explicit demod_band that reaches past the Nyquist frequency of the stream it is to demodulate:
    ``demod_band: <lo>-<hi> Hz: ...``. Not a ValueError: it is raised while a block is pushed (when a
    stream's rate becomes known), where a ValueError means a malformed block."""

    def __init__(self, detail):
        super().__init__(f'demod_band: {detail}')
        self.detail = detail              # the message without the setting's name, for a flag's own


@dataclass
class MonitorSettings:
    """Tunable parameters of the pipeline (SI; thresholds in m/s²)."""

    window_s: float = 1.0
    update_period_s: float = 0.5
    false_alarm_probability: float = 1e-3
    axis: int = 2                               # 0 axial, 1 lateral, 2 vertical
    slip_tolerance: float = 0.02                # ± fraction searched around bearing lines
    harmonics: int = 3
    demod_band: object = 'kurtogram'            # 'kurtogram' | 'resonance' | (lo_hz, hi_hz)
    demod_search_hz: tuple = (400.0, None)      # kurtogram search range (None: 0.4·fs, ≤ 12 kHz)
    min_demod_bandwidth_hz: float = 200.0
    flat_band_hz: tuple = (50.0, 4000.0)
    min_revs: float = 2.0                       # fewer axle revolutions per window: not evaluated
    removal_threshold: float = 10.0             # z above which neighbours of synchronous lines are removed
    persistence_k: int = 3
    persistence_n: int = 5
    alarm_margin_db: float = 3.0                # statistic/threshold margin for alarm (no thresholds/baseline)
    thresholds: dict = field(default_factory=dict)   # band -> (warn_level, alarm_level), m/s²
    baseline_windows: int = 0                   # learn a healthy baseline over the first N windows
    baseline_warn_ratio: float = 2.0            # level / baseline (+6 dB)
    baseline_alarm_ratio: float = 4.0           # (+12 dB)
    baseline_speed_step: float = 0.05           # speed bins of 5 % for the baseline
    baseline_quantile: float = 0.9              # a band's baseline level: this quantile of its healthy levels
    max_plot_points: int = 2048
    sensor: SensorCheckSettings = field(default_factory=SensorCheckSettings)
    long_record: LongRecordSettings = field(default_factory=LongRecordSettings)   # a second spall beside the outer race

    def __post_init__(self):
        if not (0 < self.false_alarm_probability < 0.5):
            raise ValueError(f'false_alarm_probability must be in (0, 0.5), got {self.false_alarm_probability!r}')
        MONITOR_WINDOW_S.check('window_s', self.window_s)
        MONITOR_UPDATE_PERIOD_S.check('update_period_s', self.update_period_s)
        if not 0 < self.baseline_quantile < 1:
            raise ValueError(f'baseline_quantile must be in (0, 1), got {self.baseline_quantile!r}')
        if self.axis not in (0, 1, 2):
            raise ValueError(f'axis must be 0, 1 or 2, got {self.axis!r}')
        if not (0 <= self.slip_tolerance < 0.2):
            raise ValueError(f'slip_tolerance must be in [0, 0.2), got {self.slip_tolerance!r}')
        if not (isinstance(self.demod_band, str) and self.demod_band in ('kurtogram', 'resonance')):
            try:
                lo, hi = (float(v) for v in self.demod_band)
            except (TypeError, ValueError):
                raise ValueError("demod_band must be 'kurtogram', 'resonance' or (lo_hz, hi_hz), got "
                                 f'{self.demod_band!r}') from None
            if not (0 < lo < hi):
                raise ValueError(f'demod_band needs 0 < lo < hi, got {self.demod_band!r}')
            self.demod_band = (lo, hi)
        for name, th in dict(self.thresholds).items():
            if name not in BAND_NAMES:
                raise ValueError(f'thresholds: unknown band {name!r}')
            warn, alarm = th
            if not (0 < warn <= alarm):
                raise ValueError(f'thresholds.{name}: need 0 < warn <= alarm, got {th!r}')
        detection.Persistence(self.persistence_k, self.persistence_n)

    def check_sample_rate(self, sample_rate_hz):
        """Raise DemodBandError when an explicit demod_band's top is past the Nyquist frequency of a
        ``sample_rate_hz`` (Hz) stream: the band would be cut there without a word."""
        if isinstance(self.demod_band, str):
            return
        lo, hi = self.demod_band
        nyquist = 0.5 * float(sample_rate_hz)
        if hi > nyquist:
            raise DemodBandError(f'{lo:g}-{hi:g} Hz: the top must be <= the Nyquist frequency, '
                                 f'{nyquist:g} Hz for a {float(sample_rate_hz):g} Hz stream')


@dataclass
class BandResult:
    freq_hz: float
    level: float = float('nan')     # m/s² (see docs/monitor.md for the definition per band)
    snr_db: float = float('nan')
    detected: bool = False
    state: str = 'ok'
    statistic: float = float('nan')
    threshold: float = float('nan')
    evaluated: bool = False
    severity: int = 0               # raw severity of this window (0/1/2) before persistence
    explained_by: str = ''          # detection attributed to another band's signal model

    def to_dict(self):
        # the fields are scalars: no deep copy (dataclasses.asdict's recursion cost 1 ms per report)
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class PointReport:
    point: str
    t_s: float                      # time of the last sample of the window
    window_s: float
    evaluated: bool
    note: str
    speed_rpm: float                # motor (pinion) shaft
    axle_hz: float
    axis: int
    rms: float
    peak: float
    crest_factor: float
    kurtosis: float
    bands: dict
    level: str = 'ok'               # worst band state
    message: str = ''
    axes_rms: tuple = ()
    demod_band_hz: tuple = ()
    demod_sk: float = float('nan')
    learning: bool = False
    spectrum_hz: np.ndarray = None
    spectrum: np.ndarray = None     # amplitude, m/s²
    envelope_hz: np.ndarray = None
    envelope: np.ndarray = None     # squared-envelope spectrum, (m/s²)²
    order_spectrum: dict = None     # {'order', 'amplitude'} of the order-tracked window (optional)
    sensor: SensorStatus = field(default_factory=SensorStatus)   # the sensor check of this window

    def flagged(self):
        return {n: b.state for n, b in self.bands.items() if b.state != 'ok'}

    def diagnostic_values(self):
        """The key/value list of the /diagnostics status (values as Python numbers/bools/strings):
        speed_rpm, rms, peak, crest_factor, kurtosis, then B.freq_hz, B.level, B.snr_db, B.detected,
        B.state for every band B, sensor.state and sensor.fault (none | a fault | a comma list)."""
        v = {'speed_rpm': self.speed_rpm, 'rms': self.rms, 'peak': self.peak, 'crest_factor': self.crest_factor,
             'kurtosis': self.kurtosis, 'sensor.state': self.sensor.state, 'sensor.fault': self.sensor.fault_text}
        for name in BAND_NAMES:
            b = self.bands[name]
            v[f'{name}.freq_hz'] = b.freq_hz
            v[f'{name}.level'] = b.level
            v[f'{name}.snr_db'] = b.snr_db
            v[f'{name}.detected'] = bool(b.detected)
            v[f'{name}.state'] = b.state
        return v

    def summary(self):
        """JSON-friendly dict without the arrays."""
        d = {k: getattr(self, k) for k in ('point', 't_s', 'window_s', 'evaluated', 'note', 'speed_rpm', 'axle_hz',
                                           'axis', 'rms', 'peak', 'crest_factor', 'kurtosis', 'level', 'message',
                                           'demod_sk', 'learning')}
        d['axes_rms'] = list(self.axes_rms)
        d['demod_band_hz'] = list(self.demod_band_hz)
        d['bands'] = {n: b.to_dict() for n, b in self.bands.items()}
        d['sensor'] = self.sensor.to_dict()
        return d
