"""Streaming monitor of one point: blocks and speed samples in, a PointReport per window out.

Windows end on a fixed grid of data time; each window goes through the sensor check first
(``sensor_check``), then — unless the sensor withholds it — through ``pipeline.WindowAnalyzer``;
band states follow with k-of-n persistence, thresholds or a learned healthy baseline (``Baseline``).
"""
import math
from collections import deque
from dataclasses import replace

import numpy as np

from loco_vib.config.limits import finite_number, shown
from loco_vib.monitor import detection, order_tracking, spectra
from loco_vib.monitor.bands import BAND_NAMES, BASELINE_ONLY_BANDS, CatalogueInputs
from loco_vib.monitor.long_record import EXPLAINING_BAND, LongRecordEvidence
from loco_vib.monitor.pipeline import WindowAnalyzer
from loco_vib.monitor.report import STATE_LEVEL, MonitorSettings, PointReport
from loco_vib.monitor.sensor_check import SensorCheck, speed_bin


def _speed_bin(rpm, step):
    return speed_bin(max(rpm, 1e-3), step)


class Baseline:
    """Healthy baseline per speed bin: the band level's ``quantile`` over the healthy windows, and the
    detection fraction.

    The quantile, not the median: at one speed a healthy run also holds rougher track and harder
    load, and the bands' levels follow the excitation. Judged against the median of a healthy run
    with a rough section in a third of it, the rough section raised 14-30 false alarms an hour per
    channel (rough_track_section, bench_scores; 0 with the 90 % quantile on the tuning seeds)."""

    def __init__(self, speed_step=0.05, quantile=0.9):
        if not 0.0 < quantile < 1.0:
            raise ValueError(f'baseline quantile must be in (0, 1), got {quantile!r}')
        self.speed_step = speed_step
        self.quantile = quantile
        self._samples = {}      # bin -> band -> [(level, detected)]
        self.table = {}         # bin -> band -> {'level': quantile, 'present': bool, 'n': count}

    def add(self, rpm, bands):
        b = _speed_bin(rpm, self.speed_step)
        d = self._samples.setdefault(b, {})
        for name, r in bands.items():
            if r.evaluated and np.isfinite(r.level):
                d.setdefault(name, []).append((r.level, r.detected))

    def freeze(self):
        self.table = {}
        for b, d in self._samples.items():
            self.table[b] = {}
            for name, vals in d.items():
                lv = np.array([v[0] for v in vals])
                det = np.array([v[1] for v in vals])
                self.table[b][name] = {'level': float(np.quantile(lv, self.quantile)),
                                       'present': bool(det.mean() >= 0.5), 'n': int(lv.size)}

    def lookup(self, rpm, band, max_bins=2):
        if not self.table:
            return None
        b = _speed_bin(rpm, self.speed_step)
        for d in sorted(range(-max_bins, max_bins + 1), key=abs):
            e = self.table.get(b + d, {}).get(band)
            if e is not None:
                return e
        return None

    def to_dict(self):
        return {'speed_step': self.speed_step, 'quantile': self.quantile,
                'bins': {str(b): v for b, v in self.table.items()}}

    @classmethod
    def from_dict(cls, d):
        """A frozen Baseline from :meth:`to_dict`'s mapping (as a baseline file holds it). Raises ValueError
        naming the field (``bins.165.gear_mesh.level: must be >= 0, got -1``) when a value is not what to_dict
        writes; a null level (a NaN written to JSON) reads as NaN, which judges nothing."""
        speed_step = _baseline_number(d, 'speed_step', 0.05, lambda v: v > 0, '> 0')
        quantile = _baseline_number(d, 'quantile', 0.5, lambda v: 0 < v < 1, 'in (0, 1)')   # older files: medians
        bins = d.get('bins', {})
        if not isinstance(bins, dict):
            raise ValueError(f'bins: must map speed bins to bands, got {type(bins).__name__}')
        bl = cls(speed_step, quantile)
        for key, bands in bins.items():
            try:
                b = int(key)
            except (TypeError, ValueError):
                raise ValueError(f'bins: {shown(key)} is not a speed-bin number') from None
            if not isinstance(bands, dict):
                raise ValueError(f'bins.{key}: must map band names to levels, got {type(bands).__name__}')
            bl.table[b] = {band: _baseline_entry(f'bins.{key}.{band}', entry) for band, entry in bands.items()}
        return bl


def _baseline_number(d, name, default, ok, limit):
    value = finite_number(name, d.get(name, default), error=ValueError)
    if not ok(value):
        raise ValueError(f'{name}: must be {limit}, got {shown(value)}')
    return value


def _baseline_entry(field, entry):
    """One band's {'level', 'present', 'n'} of a baseline file, checked; level in the band's unit (m/s² or ratio)."""
    if not isinstance(entry, dict) or 'level' not in entry:
        raise ValueError(f"{field}: must be an object with a 'level', got {shown(entry)}")
    level = math.nan if entry['level'] is None else finite_number(f'{field}.level', entry['level'], error=ValueError)
    if level < 0:
        raise ValueError(f'{field}.level: must be >= 0, got {shown(level)}')
    return {**entry, 'level': level}


def _level_severity(value, warn, alarm):
    if value >= alarm:
        return 2
    if value >= warn:
        return 1
    return 0


SPEED_STALL_S = 0.25     # s: accelerations this far ahead of the newest speed sample → go on without it


class PointMonitor:
    """Streaming monitor of one measurement point.

    push(block_t0_s, accel_n3, speeds=None): append a block of (n, 3) samples (axial, lateral,
    vertical, m/s²) starting at block_t0_s (s). ``speeds``: None, a dict of arrays
    {'t': times s, 'motor_shaft': rad/s, 'axle': rad/s, 'axle_angle': rad} (any subset of the speed
    keys), or a (motor_rad_s, axle_rad_s) tuple valid over the block (either may be None).
    push_speed(...) adds speed samples on their own (e.g. from a separate topic).
    update() → PointReport for the next window, or None if not enough data. Windows end on a fixed
    grid of data time (multiples of update_period_s), and every grid point with a buffered window is
    analysed in turn, so the sequence of windows depends only on the samples and their stamps: a live
    stream, its replay at any rate and an offline run over the bag give the same decisions.
    Malformed input raises ValueError.
    """

    def __init__(self, catalogue_inputs=None, sample_rate_hz=20000.0, window_s=1.0, update_period_s=0.5,
                 false_alarm_probability=1e-3, point='', settings=None, fixed_speed_rpm=None, **kwargs):
        if settings is None:
            settings = MonitorSettings(window_s=window_s, update_period_s=update_period_s,
                                       false_alarm_probability=false_alarm_probability, **kwargs)
        elif kwargs:
            raise ValueError('give either settings or keyword settings, not both')
        if not (sample_rate_hz and sample_rate_hz > 0 and math.isfinite(sample_rate_hz)):
            raise ValueError(f'sample_rate_hz must be a positive number, got {sample_rate_hz!r}')
        settings.check_sample_rate(sample_rate_hz)
        self.settings = settings
        self.inputs = catalogue_inputs or CatalogueInputs()
        self.point = point
        self.fs = float(sample_rate_hz)
        self.fixed_speed_rpm = fixed_speed_rpm
        self.analyzer = WindowAnalyzer(self.inputs, settings)
        self.long_record = LongRecordEvidence(self.analyzer, settings)
        # the long record takes the windows that end on multiples of the window length (grid index k a
        # multiple of this step): non-overlapping, and the same windows live, in a replay and offline
        # whatever block each started with; None when window_s is not a whole number of update periods
        step = settings.window_s / settings.update_period_s
        self._record_step = int(round(step)) if abs(step - round(step)) < 1e-9 else None
        self.n_window = int(round(settings.window_s * self.fs))
        if self.n_window < 64:
            raise ValueError(f'window of {self.n_window} samples is too short')
        self._blocks = deque()
        self._buffered = 0
        self._next_t = None
        self._t_newest = None
        self._last_update_t = None
        self._last_k = None                    # grid index of the last analysed window end
        self.n_period = int(round(settings.update_period_s * self.fs))
        self._sp_t = deque()
        self._sp_motor = deque()
        self._sp_axle = deque()
        self._sp_angle = deque()
        self.persistence = {b: detection.Persistence(settings.persistence_k, settings.persistence_n)
                            for b in BAND_NAMES}
        self.baseline = Baseline(settings.baseline_speed_step, settings.baseline_quantile)
        self._baseline_count = 0
        self.learning = settings.baseline_windows > 0
        self.counters = {'blocks': 0, 'samples': 0, 'gaps': 0, 'restarts': 0, 'updates': 0}
        self._sk_avg = {}
        self._sk_pending = deque()
        self.sk_smoothing = 0.3
        # the sensor's gain/noise reference is learned over the band baseline's windows unless set
        sensor = settings.sensor
        self.sensor = SensorCheck(replace(sensor, reference_windows=sensor.reference_windows
                                          or settings.baseline_windows))
        self.last_window = None

    # -- input --------------------------------------------------------------------------------
    def push(self, block_t0_s, accel_n3, speeds=None, sample_rate_hz=None):
        try:
            t0 = float(block_t0_s)
        except (TypeError, ValueError):
            raise ValueError(f'block start time must be a number, got {block_t0_s!r}') from None
        if not math.isfinite(t0):
            raise ValueError('block start time is not finite')
        if sample_rate_hz is not None and abs(float(sample_rate_hz) - self.fs) > 1e-6 * self.fs:
            raise ValueError(f'block sample rate {sample_rate_hz!r} Hz differs from the monitor rate {self.fs:g} Hz')
        a = np.asarray(accel_n3)
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f'acceleration block must have shape (n, 3), got {a.shape}')
        if a.shape[0] == 0:
            raise ValueError('empty acceleration block')
        if not np.issubdtype(a.dtype, np.number):
            raise ValueError(f'acceleration block must be numeric, got dtype {a.dtype}')
        a = a.astype(float)
        if not np.all(np.isfinite(a)):
            raise ValueError('acceleration block contains NaN or inf')
        dt = 1.0 / self.fs
        if self._next_t is not None:
            gap = t0 - self._next_t
            if gap < -1.0:          # the source restarted (e.g. a replay looped)
                self._clear_samples()
                self.counters['restarts'] += 1
            elif gap < -0.5 * dt:
                raise ValueError(f'block starts {(-gap) * 1e3:.3f} ms before the end of the previous block')
            elif gap > 1.5 * dt:
                self._clear_samples()
                self.counters['gaps'] += 1
                self.sensor.on_gap(t0, gap)
        if speeds is not None:
            self._push_speeds(speeds, t0, t0 + (a.shape[0] - 1) * dt)
        self._blocks.append((t0, np.ascontiguousarray(a.T)))
        self._buffered += a.shape[0]
        self._next_t = t0 + a.shape[0] * dt
        self._t_newest = self._next_t - dt
        self.sensor.on_data(self._t_newest)
        self.counters['blocks'] += 1
        self.counters['samples'] += a.shape[0]
        # keep a window plus one update period, so each grid point's window is still buffered
        keep = self.n_window + self.n_period
        while self._blocks and self._buffered - self._blocks[0][1].shape[1] >= keep:
            self._buffered -= self._blocks.popleft()[1].shape[1]

    def _clear_samples(self):
        self._blocks.clear()
        self._buffered = 0
        self._last_k = None
        self.long_record.reset()

    def _push_speeds(self, speeds, t0, t1):
        if isinstance(speeds, dict):
            self.push_speed(speeds.get('t'), speeds.get('motor_shaft'), speeds.get('axle'), speeds.get('axle_angle'))
        elif isinstance(speeds, (tuple, list)) and len(speeds) == 2:
            m, ax = speeds
            self.push_speed([t0, t1], None if m is None else [m, m], None if ax is None else [ax, ax])
        else:
            raise ValueError('speeds must be None, a dict {t, motor_shaft, axle, axle_angle} or a '
                             '(motor_rad_s, axle_rad_s) tuple')

    def push_speed(self, t_s, motor_rad_s=None, axle_rad_s=None, axle_angle_rad=None):
        """Add shaft speed samples (rad/s) at times t_s (s, same clock as the blocks)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float)) if t_s is not None else None
        if t is None or t.size == 0:
            raise ValueError('speed samples need time stamps')
        if motor_rad_s is None and axle_rad_s is None:
            raise ValueError('speed samples need motor_shaft or axle speed')
        ratio = self.inputs.axle_per_motor

        def arr(v, name):
            if v is None:
                return None
            v = np.atleast_1d(np.asarray(v, dtype=float))
            if v.shape != t.shape:
                raise ValueError(f'speed samples: {name} has {v.size} values for {t.size} times')
            if not np.all(np.isfinite(v)):
                raise ValueError(f'speed samples: {name} is not finite')
            return v
        m = arr(motor_rad_s, 'motor_shaft')
        ax = arr(axle_rad_s, 'axle')
        ang = arr(axle_angle_rad, 'axle_angle')
        if not np.all(np.isfinite(t)):
            raise ValueError('speed samples: non-finite time stamps')
        if ax is None:
            ax = m * ratio
        if m is None:
            m = ax / ratio
        # the sense of rotation is irrelevant to the spectra (e.g. the axle turns opposite to the
        # pinion, with a negative speed ratio): work with the forward angle
        sgn = -1.0 if float(np.mean(ax)) < 0 else 1.0
        ax = sgn * ax
        if ang is not None:
            ang = sgn * ang
        m = np.abs(m)
        for i in range(t.size):
            self._sp_t.append(t[i])
            self._sp_motor.append(m[i])
            self._sp_axle.append(ax[i])
            self._sp_angle.append(np.nan if ang is None else ang[i])
        # keep ~window + 5 s of speed history
        if self._t_newest is not None:
            horizon = min(self._t_newest, t[-1]) - self.settings.window_s - 5.0
        else:
            horizon = t[-1] - self.settings.window_s - 5.0
        while len(self._sp_t) > 2 and self._sp_t[1] < horizon:
            for d in (self._sp_t, self._sp_motor, self._sp_axle, self._sp_angle):
                d.popleft()

    # -- output -------------------------------------------------------------------------------
    @property
    def window_full(self):
        return self._buffered >= self.n_window

    def _next_grid_index(self):
        """Grid index k of the next window end T = k·update_period (s), or None if none is buffered."""
        if not self.window_full:
            return None
        P, dt = self.settings.update_period_s, 1.0 / self.fs
        t_oldest = self._blocks[0][0]
        k_first = math.ceil((t_oldest + (self.n_window - 1) * dt) / P - 1e-6)   # first window inside the buffer
        k_last = math.floor((self._t_newest + 0.5 * dt) / P)
        k = k_first if self._last_k is None else max(self._last_k + 1, k_first)
        if k > k_last:
            return None
        # speeds arrive on their own topic: wait until they cover the window end (the order tracking
        # must not depend on which message came first), unless the speed stream has stalled
        if self._sp_t and self._sp_t[-1] < k * P - 0.5 * dt and self._t_newest - self._sp_t[-1] < SPEED_STALL_S:
            return None
        return k

    @property
    def ready(self):
        """A full window ending on a not yet analysed grid point is buffered."""
        return self._next_grid_index() is not None

    @property
    def newest_t(self):
        return self._t_newest

    def _window(self, k=None):
        """Samples (3, n_window) and their times for the window ending at grid point k (newest if None)."""
        allv = np.concatenate([b for _, b in self._blocks], axis=1)
        if k is None:
            t_end = self._t_newest
            end = allv.shape[1] - 1
        else:
            t_end = k * self.settings.update_period_s
            end = int(round((t_end - self._blocks[0][0]) * self.fs))
            t_end = self._blocks[0][0] + end / self.fs
        a = allv[:, end - self.n_window + 1:end + 1]
        t = t_end - (self.n_window - 1 - np.arange(self.n_window)) / self.fs
        return t, a

    def _theta(self, t):
        if self._sp_t:
            ts = np.fromiter(self._sp_t, float)
            ax = np.fromiter(self._sp_axle, float)
            ang = np.fromiter(self._sp_angle, float)
            if np.any(np.isnan(ang)):
                ang = None
            theta = order_tracking.axle_angle_at(t, ts, ax, ang)
            mot = float(np.mean(np.interp(t, ts, np.fromiter(self._sp_motor, float))))
            return theta, mot * 60 / (2 * math.pi), ''
        if self.fixed_speed_rpm is not None:
            w = self.fixed_speed_rpm * 2 * math.pi / 60 * self.inputs.axle_per_motor
            return w * (t - t[0]), float(self.fixed_speed_rpm), 'speed from the speed_rpm setting'
        return None, float('nan'), 'no shaft speed received'

    def update(self, want_spectra=True):
        """Analyse the newest window; None if the window is not full yet."""
        k = self._next_grid_index()
        if k is None:
            return None
        st = self.settings
        t, a = self._window(k)
        self._last_k = k
        self._last_update_t = t[-1]
        self.counters['updates'] += 1
        x = np.ascontiguousarray(a[st.axis])
        axes_rms = tuple(float(np.std(a[i])) for i in range(3))
        theta, rpm, note = self._theta(t)
        self.last_window = (k, a, rpm)         # for the cross-point checks of a session
        self.sensor.on_window(float(t[-1]), a, self.fs, rpm)
        sensor = self.sensor.status()
        if theta is None or sensor.withholds:
            if sensor.withholds:
                note = f'bands withheld: sensor {sensor.fault_text}'
            res = {'evaluated': False, 'note': note, 'axle_hz': float('nan'), 'stats': spectra.time_stats(x),
                   'bands': self.analyzer._empty(float('nan')), 'demod_band_hz': (), 'demod_sk': float('nan')}
        else:
            res = self._analyze(t, x, theta, note, want_spectra)
            if res['evaluated'] and np.isfinite(res['axle_hz']):
                rpm = res['axle_hz'] / self.inputs.axle_per_motor * 60.0
        bands = res['bands']
        if res['evaluated']:
            self._judge_polygon(res, rpm)
            self._judge_long_record(t, res, rpm)
            self._apply_states(bands, rpm)
        else:   # not evaluated (or withheld): the states stay what they were on trusted data
            for name, b in bands.items():
                b.state = self.persistence[name].state
        level, message = self._level_message(bands, res, sensor)
        s = res['stats']
        return PointReport(
            point=self.point, t_s=float(t[-1]), window_s=st.window_s, evaluated=res['evaluated'], note=res['note'],
            speed_rpm=float(rpm), axle_hz=float(res['axle_hz']), axis=st.axis, rms=s['rms'], peak=s['peak'],
            crest_factor=s['crest_factor'], kurtosis=s['kurtosis'], bands=bands, level=level, message=message,
            axes_rms=axes_rms, demod_band_hz=tuple(float(v) for v in res.get('demod_band_hz', ())),
            demod_sk=float(res.get('demod_sk', float('nan'))), learning=self.learning,
            spectrum_hz=res.get('spectrum_hz'), spectrum=res.get('spectrum'), envelope_hz=res.get('envelope_hz'),
            envelope=res.get('envelope'), order_spectrum=res.get('order_spectrum'), sensor=sensor)

    def _analyze(self, t, x, theta, note, want_spectra):
        self._release_sk_maps(float(t[0]))
        res = self.analyzer.analyze(x, self.fs, theta, want_spectra=want_spectra, sk_prior=self._sk_avg)
        if res.get('sk_map'):
            self._sk_pending.append((float(t[-1]), res['sk_map']))
        if note and not res['note']:
            res['note'] = note
        return res

    def _level_message(self, bands, res, sensor):
        """The point's level (worst of bands and sensor) and message (flagged bands, then the sensor)."""
        worst = max([STATE_LEVEL[b.state] for b in bands.values()] + [STATE_LEVEL[sensor.state]])
        flagged = [f'{n} {b.state}' for n, b in bands.items() if b.state != 'ok']
        if sensor.faults:
            flagged.append(f'sensor {sensor.state}: {sensor.message}' + ('; bands withheld' if sensor.withholds
                                                                          else '; bands unreliable'))
        if flagged:
            message = ', '.join(flagged)
        elif not res['evaluated']:
            message = res['note'] or 'not evaluated'
        else:
            message = 'ok'
        if self.learning:
            message += f' (learning baseline {self._baseline_count}/{self.settings.baseline_windows})'
        return ('ok', 'warn', 'alarm')[worst], message

    def sensor_status(self, silent_s=None, timing_offset_s=None):
        """The sensor check's status now, given the owner's view of the stream: time without data
        (s; None = data flowing) and the stamp shift against the other points (s; None = unknown)."""
        self.sensor.set_silence(silent_s)
        self.sensor.set_timing(timing_offset_s)
        return self.sensor.status()

    def _release_sk_maps(self, window_start):
        """Fold the SK maps of windows that ended before this window starts into the running average."""
        lam = self.sk_smoothing
        while self._sk_pending and self._sk_pending[0][0] < window_start:
            _, m = self._sk_pending.popleft()
            for k, v in m.items():
                old = self._sk_avg.get(k)
                self._sk_avg[k] = v if old is None else (1 - lam) * old + lam * v
        if len(self._sk_avg) > 5000:
            self._sk_avg.clear()

    def _judge_polygon(self, res, rpm):
        """Beside a flagged wheel polygon (in warn or alarm, or at warn or above in this window), the detections
        the window's analysis found to be the polygon's lines (``polygon_explains``: its harmonics and their
        mesh intermodulation, with the subharmonics of a bouncing contact) are explained by it. Not beside a
        mere polygon detection: healthy bearings hold lines on integer orders that the polygon test detects
        in most windows, judged ok by their level."""
        if not self._flagged('wheel_polygon', res['bands'], rpm):
            return
        for name in res.get('polygon_explains', ()):
            res['bands'][name].detected, res['bands'][name].explained_by = False, 'wheel_polygon'

    def _flagged(self, name, bands, rpm):
        """Band ``name`` in warn or alarm, or at warn or above in this window."""
        return self.persistence[name].state != 'ok' or (
            bands[name].evaluated and self._raw_severity(name, bands[name], rpm) > 0)

    def _judge_long_record(self, t, res, rpm):
        """The window's envelope spectrum into the long-record evidence; then, beside a flagged outer
        race (in warn or alarm, or at warn or above in this window), an inner-race or roller detection
        by the comb test alone stands only on its own long-record evidence (``long_record``). Not beside a mere outer-race
        detection: the healthy bearing's varying compliance makes a BPFO line that the envelope test
        detects in many healthy windows (bench_scores, tuning seeds), judged ok by its level."""
        bands = res['bands']
        outer = bands[EXPLAINING_BAND]
        if self._record_step is None or self._last_k % self._record_step == 0:
            self.long_record.add(float(t[0]), float(t[-1]), res['axle_hz'], res.get('ses_z'),
                                 res.get('ses_bins_per_order', 0),
                                 outer.freq_hz / res['axle_hz'] if outer.detected else None)
        # a flagged polygon's bouncing contact rings the rotor's bending modes as the spall's impacts do: its
        # comb-only inner-race and roller detections need the same evidence (wheel_polygon_growth's ramp to
        # 2400 rpm: roller combs on 95-110 axle orders, 886-1030 Hz, warned on every point)
        comb_only = set(res.get('comb_only', ()))
        self._judge_roller(res, comb_only)
        outer_flagged = self._flagged(EXPLAINING_BAND, bands, rpm)
        polygon_flagged = not outer_flagged and self._flagged('wheel_polygon', bands, rpm)
        self.long_record.judge(float(t[-1]), bands, comb_only, outer_flagged or polygon_flagged,
                               'wheel_polygon' if polygon_flagged else EXPLAINING_BAND)

    def _judge_roller(self, res, comb_only):
        """A comb-only inner-race detection that may be a roller spall's (``roller_or_inner``, from the window's
        analysis) is the roller's when the record holds the roller's own evidence and none of an inner race's
        (``LongRecordEvidence.roller_explains_inner``): the inner race is explained by the roller, and a roller
        comb the inner race had explained stands again (as a comb-only detection, for the outer-race gate that
        follows). Otherwise the window's analysis stands."""
        cand = res.get('roller_or_inner')
        if not cand or not self.long_record.roller_explains_inner():
            return
        bands = res['bands']
        inner, roller = bands['bearing_inner_race'], bands['bearing_roller']
        inner.detected, inner.explained_by = False, 'bearing_roller'
        comb_only.discard('bearing_inner_race')
        if not roller.detected:
            roller.detected, roller.explained_by = True, ''
        if cand['roller_comb_only']:
            comb_only.add('bearing_roller')

    def _apply_states(self, bands, rpm):
        st = self.settings
        if self.learning:
            self.baseline.add(rpm, bands)
            self._baseline_count += 1
            if self._baseline_count >= st.baseline_windows:
                self.baseline.freeze()
                self.learning = False
        for name, r in bands.items():
            if not r.evaluated:
                r.state = self.persistence[name].state
                continue
            sev = self._raw_severity(name, r, rpm)
            r.severity = sev
            r.state = self.persistence[name].push(sev)

    def _raw_severity(self, name, r, rpm):
        st = self.settings
        # A band whose line is not detected has no level to judge, the mesh harmonics included: their
        # level is the excess of the line's bin over the local floor, which for a line below the
        # detection threshold is noise and grows with the floor. Beside an outer-race spall the
        # impacts lift the floor's amplitude at 3×GMF (2240 Hz at 3200 rpm) 100-fold while the 3× mesh
        # line stays at its healthy 5-7 mm/s², and gear_mesh_3x alarmed on noise in the demo (README).
        if not r.detected:
            return 0
        deterministic = name in BASELINE_ONLY_BANDS
        th = st.thresholds.get(name)
        if th:
            return _level_severity(r.level, th[0], th[1])
        if self.learning:
            return 0
        base = self.baseline.lookup(rpm, name)
        # Against a baseline, a detected band is judged by its level over the healthy level, also when
        # the healthy run detected it only in a minority of windows: judged by the CFAR margin instead,
        # those bands alarmed about 120 times an hour on a healthy simulator run (bench_scores).
        if base is not None and base['level'] > 0:
            return _level_severity(r.level / base['level'], st.baseline_warn_ratio, st.baseline_alarm_ratio)
        if deterministic:
            return 0
        margin_db = 10 * math.log10(max(r.statistic, 1e-300) / max(r.threshold, 1e-300))
        return 2 if margin_db >= st.alarm_margin_db else 1

    # -- baseline I/O -------------------------------------------------------------------------
    def set_baseline(self, d):
        self.baseline = Baseline.from_dict(d)
        self.learning = False

    def reset_states(self):
        for p in self.persistence.values():
            p.reset()
