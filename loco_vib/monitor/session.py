"""The monitor over a set of points: one path for the ROS node and ``loco-vib analyze``.

Owns what both need besides the per-point ``PointMonitor``: the band catalogue of each point (from
the machine config, with optional overrides), the time origin of the stamps, the shaft-speed history
(kept until every monitor exists, so a point whose first block comes late still gets the speeds),
and the cross-point parts of the sensor check (silence of a point while the others go on, stamp
shifts between points). Block decoding stays with the caller (CDR in analyze, rclpy messages in
the node).
"""
import math

import numpy as np

from loco_vib.monitor.bands import BearingGeometry, CatalogueInputs, GearGeometry, catalogue_inputs_from_config
from loco_vib.monitor.polarity import PolarityCheck
from loco_vib.monitor.sensor_check import cross_point_noise, timing_offsets
from loco_vib.monitor.stream import PointStream, StampClock
from loco_vib.monitor.streaming import PointMonitor
from loco_vib.monitor.transfer_check import TransferGainCheck

SPEED_HISTORY = 2000


def _from_machine_config(config_path, read, fallback):
    """``read(config)`` of the machine config at ``config_path`` ('' or None: the package default). A
    failing explicit path raises ValueError naming it; a failing package default gives ``fallback()``
    (the monitor then runs on its built-in catalogue). ``read``'s own ValueError counts as failing."""
    from loco_vib.config.loader import default_config_path, load_config
    path = config_path or default_config_path()
    try:
        return read(load_config(path))
    except (OSError, ValueError) as exc:
        if config_path:
            raise ValueError(f'config {path}: {exc}') from exc
        return fallback()


def catalogue_for(config_path, point, bearing=None, pinion_teeth=0, gear_teeth=0, **resonance):
    """CatalogueInputs of ``point`` from the machine config at ``config_path`` ('' or None: the
    package default; a failing default gives the built-in catalogue, a failing explicit path raises
    ValueError naming it). A wheel point gets its axle's bearing. Overrides: ``bearing`` {rollers,
    roller_diameter, pitch_diameter, contact_angle_deg} (0 = keep), teeth (0 = keep), and
    ``resonance`` = bearing_resonance_hz / resonance_bandwidth_hz."""
    def catalogue(cfg):
        try:
            return catalogue_inputs_from_config(cfg, point)
        except ValueError:
            return catalogue_inputs_from_config(cfg)       # a wheel point: the axle's bearing
    base = _from_machine_config(config_path, catalogue, CatalogueInputs)
    geo = bearing or {}
    b = base.bearing
    if any(geo.values()):
        b = BearingGeometry(rollers=int(geo.get('rollers') or b.rollers),
                            roller_diameter_m=float(geo.get('roller_diameter') or b.roller_diameter_m),
                            pitch_diameter_m=float(geo.get('pitch_diameter') or b.pitch_diameter_m),
                            contact_angle_deg=float(geo.get('contact_angle_deg') or b.contact_angle_deg),
                            rows=b.rows)
    gear = base.gear
    if pinion_teeth or gear_teeth:
        gear = GearGeometry(pinion_teeth or gear.pinion_teeth, gear_teeth or gear.gear_teeth)
    ratio = base.motor_to_axle_ratio if not (pinion_teeth or gear_teeth) else None
    kw = {k: v for k, v in resonance.items() if v}
    return CatalogueInputs(bearing=b, gear=gear, motor_to_axle_ratio=ratio,
                           bearing_resonance_hz=kw.get('bearing_resonance_hz', base.bearing_resonance_hz),
                           resonance_bandwidth_hz=kw.get('resonance_bandwidth_hz', base.resonance_bandwidth_hz))


def config_point_names(config_path):
    """The measurement points of the machine config at ``config_path`` ('' or None: the package
    default), in file order; None when the package default cannot be read (the monitor then runs on
    the built-in catalogue and has no list to check a point against). A failing explicit path raises
    ValueError naming it, as catalogue_for does."""
    from loco_vib.model.assembly import dof_layout, measurement_points
    return _from_machine_config(config_path, lambda cfg: tuple(measurement_points(cfg, dof_layout(cfg))),
                                lambda: None)


def speed_sample(names, velocity, position):
    """(motor rad/s | None, axle rad/s | None, axle angle rad | None) from JointState lists, or None
    when the message carries no usable speed (no velocity per name, neither shaft, non-finite)."""
    names, velocity, position = list(names), list(velocity), list(position)
    if len(velocity) != len(names):
        return None
    sp = dict(zip(names, velocity))
    ang = dict(zip(names, position)) if len(position) == len(names) else {}
    motor, axle = sp.get('motor_shaft'), sp.get('axle')
    if motor is None and axle is None:
        return None
    angle = ang.get('axle') if axle is not None else None
    if not all(math.isfinite(v) for v in (motor, axle, angle) if v is not None):
        return None
    return motor, axle, angle


class MonitorSession:
    """Per-point monitors sharing one time origin, one speed stream and one catalogue source.

    catalogue: point -> CatalogueInputs (e.g. ``lambda p: catalogue_for(path, p)``); baselines:
    {point: Baseline dict}; fixed_speed_rpm: motor speed to assume without speed messages.
    """

    def __init__(self, settings, catalogue, fixed_speed_rpm=None, baselines=None, rate_hz=None):
        self.settings = settings
        self.rate_hz = rate_hz or None  # configured sample rate (Hz), None: each stream's majority rate
        self.catalogue = catalogue
        self.fixed_speed_rpm = fixed_speed_rpm if fixed_speed_rpm and fixed_speed_rpm > 0 else None
        self.baselines = baselines or {}
        self.monitors = {}
        self.inputs = {}
        self.clock = StampClock()        # one time base for the speeds and every point
        self.streams = {}                # point -> PointStream (rate lock, held blocks)
        self._speeds = []                # (t_s, motor, axle, angle), for monitors created later
        self._stamps = {}                # point -> (newest block stamp ns, block period ns, newest data t)
        self._polarity = None
        self._transfer_gain = None
        self._cross_point_k = None       # grid index of the last window set checked

    @property
    def t_ref_ns(self):
        """The stamp (ns) the session's seconds count from."""
        return self.clock.ref_ns

    def t_of(self, stamp_ns):
        """Seconds since the session's origin (the first stamp's whole second)."""
        return self.clock.seconds(stamp_ns)

    def on_speed(self, stamp_ns, names, velocity, position):
        """A JointState (names, velocity rad/s, position rad). Returns False when it was unusable.
        Raises nothing: a monitor refusing a sample skips it (counted by the caller if wanted)."""
        sample = speed_sample(names, velocity, position)
        if sample is None:
            return False
        t = self.t_of(stamp_ns)
        self._speeds.append((t,) + sample)
        if len(self._speeds) > SPEED_HISTORY:
            del self._speeds[:SPEED_HISTORY // 2]
        for mon in self.monitors.values():
            _push_speed(mon, t, *sample)
        return True

    def new_monitor(self, point, sample_rate_hz):
        """A fresh PointMonitor for the point at that rate (Hz), with the catalogue, the baseline and
        the speed history; it replaces the point's former monitor (a stream re-lock or restart)."""
        inputs = self.inputs.get(point) or self.catalogue(point)
        mon = PointMonitor(inputs, sample_rate_hz, point=point, settings=self.settings,
                           fixed_speed_rpm=self.fixed_speed_rpm)
        if point in self.baselines:
            mon.set_baseline(self.baselines[point])
        for t, m, a, ang in self._speeds:
            _push_speed(mon, t, m, a, ang)
        self.monitors[point] = mon
        self.inputs[point] = inputs
        return mon

    def stream(self, point):
        """The point's PointStream (created at first use, at the session's configured rate)."""
        st = self.streams.get(point)
        if st is None:
            st = self.streams[point] = PointStream(lambda fs, p=point: self.new_monitor(p, fs), rate_hz=self.rate_hz)
        return st

    def push(self, point, stamp_ns, t_rel, accel):
        """A decoded block: stamp (ns), sample times relative to it (s), (n, 3) m/s², through the
        point's PointStream. Returns its verdict ('accepted', 'held', 'relocked', 'rewound');
        raises MalformedBlock (counted by the stream) for a block it refuses."""
        st = self.stream(point)
        verdict = st.push(self.clock.seconds(stamp_ns), t_rel, accel)
        mon = st.monitor
        if mon is not None:
            period_ns = int(round(len(t_rel) / mon.fs * 1e9))
            self._stamps[point] = (int(stamp_ns), period_ns, mon.newest_t)
        return verdict

    def _cross_point_checks(self):
        """Run the cross-point checks (polarity; noise and gain where a point has no reference at the speed;
        the confirmation of the octave-band gain candidates) on the newest grid window all live points share."""
        wins = {p: m.last_window for p, m in self.monitors.items() if m.last_window is not None}
        k = max((w[0] for w in wins.values()), default=None)
        if sum(w[0] >= k - 1 for w in wins.values()) < 3:
            # fewer than 3 points keep up (at most one window behind): no transmissibility to confirm an
            # octave-band gain with, so that rule reports alone again
            for m in self.monitors.values():
                m.sensor.gain_cross_checked = False
            return
        mon = next(iter(self.monitors.values()))
        if not mon.sensor.settings.enabled:
            return        # disabled: every point ok whatever they find, so nothing to compute
        same = {p: w for p, w in wins.items() if w[0] == k}
        if len(same) < 3 or k == self._cross_point_k:
            return
        self._cross_point_k = k
        if self._polarity is None:
            self._polarity = PolarityCheck(mon.sensor.settings, mon.fs)
            self._transfer_gain = TransferGainCheck(mon.sensor.settings, mon.fs)
        rpms = [w[2] for w in same.values() if w[2] == w[2]]
        rpm = float(np.median(rpms)) if rpms else 0.0
        windows = {p: w[1] for p, w in same.items()}
        sensors = {p: self.monitors[p].sensor for p in same}
        found = self._polarity.check(windows, rpm)
        noise = cross_point_noise(sensors, windows, mon.fs, mon.sensor.settings)
        gain = self._transfer_gain.check(sensors, windows, rpm)
        for p, m in self.monitors.items():
            m.sensor.set_polarity(found.get(p))
            m.sensor.set_cross_noise(noise.get(p))
            m.sensor.set_cross_gain(gain.get(p))

    def sensor_status(self, point, silent_s=None):
        """The point's sensor status, with its stamp shift against the other points; ``silent_s``:
        time without data from the caller's clock (node: wall clock), or None to judge it from the
        other points' data time (offline)."""
        mon = self.monitors.get(point)
        if mon is None:
            return None
        self._cross_point_checks()
        if silent_s is None and self._stamps:
            newest = max(v[2] for v in self._stamps.values() if v[2] is not None)
            own = self._stamps.get(point, (None, None, None))[2]
            silent_s = None if own is None else newest - own
        periods = {v[1] for v in self._stamps.values()}
        offsets = timing_offsets({p: v[0] for p, v in self._stamps.items()}, periods.pop()) \
            if len(periods) == 1 else {}
        return mon.sensor_status(silent_s, offsets.get(point))


def _push_speed(mon, t, motor, axle, angle):
    try:
        mon.push_speed([t], None if motor is None else [motor], None if axle is None else [axle],
                       None if angle is None else [angle])
    except ValueError:
        pass
