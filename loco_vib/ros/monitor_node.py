"""ROS 2 node ``loco_vib_monitor``: the condition-monitoring core on live (or replayed) streams.

Subscribes (sensor-data QoS) to ``loco_vib/accel/<point>`` (sensor_msgs/PointCloud2 blocks, the
loco_vib block layout) for every point of the ``points`` parameter, and to
``loco_vib/shaft_speeds`` (sensor_msgs/JointState, names motor_shaft / axle, velocity rad/s,
position = angle rad if given). Without speed messages the ``speed_rpm`` parameter (motor rpm) is
used. Every point gets its own ``loco_vib.monitor.PointMonitor``.

Publishes on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) one status per point:
name ``loco_vib_monitor: <point>`` (the node's name), hardware_id = the point (``/axle2/<point>`` in
namespace /axle2), level OK / WARN / ERROR = the worst of
the band states and the sensor check's state (ok / warn / alarm), STALE when the point's stream
stopped (no block for ``stale_timeout_s``) or never started; message = the flagged bands
("bearing_outer_race alarm, ...") and the sensor findings, or "ok"; values (strings): sensor.state,
sensor.fault (loco_vib.monitor.sensor_check), speed_rpm, rms, peak, crest_factor, kurtosis and
B.freq_hz, B.level, B.snr_db, B.detected, B.state for each band B, plus malformed_blocks, gaps,
window_end_s, demod_band_hz. Catalogue, time origin, speeds and the cross-point sensor checks are
the shared MonitorSession of loco_vib.monitor.session (also behind ``loco-vib analyze``). The
sensor check's limits are the ``sensor_check.<field>`` parameters, declared from
loco_vib.monitor.sensor_check.SENSOR_CHECK_SPECS (the table that also validates SensorCheckSettings);
the long-record test's (a second bearing fault beside an outer-race one) the ``long_record.<field>``
parameters, from loco_vib.monitor.long_record.LONG_RECORD_SPECS.
A malformed block is counted, skipped and reported with (at least) WARN on the next status.
An explicit ``demod_band`` whose top is past a stream's Nyquist frequency is refused at start-up
when ``sample_rate_hz`` is set; otherwise, once the stream's rate is known, the point is reported
ERROR "not monitored: demod_band: ..." (never cut at the Nyquist frequency without a word).
The sample rate is the ``sample_rate_hz`` parameter's, or (0, the default) the majority rate of the
recent blocks (loco_vib.monitor.stream.PointStream): one bad block cannot lock a point out of its
stream; a re-lock onto a new majority rate is counted in ``rate_relocks``, a restart on a timeline
that went back (a looping replay) in ``stream_restarts``.

Spectra for plotting (``publish_spectra``): ``loco_vib/monitor/<point>/spectrum`` and
``loco_vib/monitor/<point>/envelope_spectrum``, std_msgs/Float32MultiArray with two rows of n
values: layout.dim[0] = ('freq_hz|amplitude', size 2, stride 2n), dim[1] = ('bin', size n, stride n);
data = [frequencies (Hz) ..., values ...]. The spectrum is the Welch amplitude spectrum (m/s²) of
the analysed axis, the envelope spectrum the squared-envelope spectrum ((m/s²)²) of the
demodulation band (α axis in Hz).
"""
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float32MultiArray, MultiArrayDimension

from loco_vib import topics
from loco_vib.config.limits import GEAR_TEETH, MONITOR_UPDATE_PERIOD_S, MONITOR_WINDOW_S, ROLLERS, SAMPLE_RATE_HZ
from loco_vib.monitor import (BAND_NAMES, BaselineFileError, DemodBandError, MonitorSettings, parse_demod_band,
                              read_baselines)
from loco_vib.monitor.long_record import LONG_RECORD_SPECS, LongRecordSettings
from loco_vib.monitor.sensor_check import SENSOR_CHECK_SPECS, SensorCheckSettings
from loco_vib.monitor.session import MonitorSession, catalogue_for, config_point_names
from loco_vib.monitor.stream import MalformedBlock
from loco_vib.ros.messages import (ERROR, OK, STALE, WARN, diagnostic_array, diagnostic_status, ns_from_time,
                                   pointcloud2_to_accel)
from loco_vib.ros.node_main import StartupError, spin_until_shutdown, wall_timer
from loco_vib.ros.topic_qos import rclpy_qos
from loco_vib.ros.params import declare_specs
from loco_vib.sim.settings import SettingSpec
from rcl_interfaces.msg import ParameterDescriptor

# Blocks (and shaft-speed messages, one a block) queued per point while the executor is busy (the
# analysis of four points on a loaded machine): the stream's own depth, 5 (250 ms of 50 ms blocks),
# lost blocks at the demo's fault, a gap that withholds every band; 40 are 2 s, still best effort.
STREAM_QUEUE_BLOCKS = 40

NODE_NAME = 'loco_vib_monitor'
DEFAULT_POINTS = ['bearing_left', 'bearing_right', 'wheel_left', 'wheel_right']
LEVEL_OF_STATE = {'ok': OK, 'warn': WARN, 'alarm': ERROR}


def _float_array_msg(freq, values):
    msg = Float32MultiArray()
    n = int(freq.size)
    msg.layout.dim = [MultiArrayDimension(label='freq_hz|amplitude', size=2, stride=2 * n),
                      MultiArrayDimension(label='bin', size=n, stride=n)]
    msg.data = np.concatenate((freq, values)).astype(np.float32).tolist()
    return msg


def _spec(name, default, description, unit='', lo=None, hi=None, choices=None):
    return SettingSpec(name, default, description + ' (start-up only)', unit, lo, hi, choices, read_only=True)


MONITOR_SPECS = (
    _spec('sample_rate_hz', 0.0, 'sample rate of the streams; blocks at another rate are malformed '
          '(0 = follow the majority of the recent blocks)', 'Hz', 0.0, SAMPLE_RATE_HZ.hi),
    _spec('window_s', 1.0, MONITOR_WINDOW_S.what, 's', MONITOR_WINDOW_S.lo, MONITOR_WINDOW_S.hi),
    _spec('update_period_s', 0.5, f'{MONITOR_UPDATE_PERIOD_S.what} (windows end on this data-time grid)', 's',
          MONITOR_UPDATE_PERIOD_S.lo, MONITOR_UPDATE_PERIOD_S.hi),
    _spec('false_alarm_probability', 1e-3, 'false-alarm probability per band and window', '1', 1e-9, 0.5),
    _spec('speed_rpm', 0.0, 'motor speed to assume when no shaft speeds arrive (0 = none)', 'rpm', 0.0, 10000.0),
    _spec('axis', 2, 'analysed axis: 0 axial, 1 lateral, 2 vertical', '', 0, 2),
    _spec('config', '', 'machine config YAML for the bearing/gear geometry (empty = the package default)'),
    _spec('demod_band', 'kurtogram', "demodulation band: 'kurtogram', 'resonance' or 'lo_hz,hi_hz'"),
    _spec('slip_tolerance', 0.02, 'search tolerance around each fault frequency (slip)', '1', 0.0, 0.1),
    _spec('persistence_k', 3, 'detections needed among the last persistence_n windows', '', 1, 100),
    _spec('persistence_n', 5, 'persistence window count', '', 1, 100),
    _spec('baseline_windows', 0, 'learn a healthy baseline over the first N windows (0 = off)', '', 0, 100000),
    _spec('stale_timeout_s', 2.0, 'a point without data for this long is reported STALE', 's', 0.1, 3600.0),
    _spec('publish_spectra', True, 'publish spectrum and envelope spectrum per point'),
    _spec('baseline_file', '', 'JSON baseline saved by `loco-vib analyze --save-baseline` (empty = none)'),
    _spec('bearing_resonance_hz', 7717.0 / (2 * math.pi), 'axle-box resonance (paper: 7717 rad/s)', 'Hz', 10.0, 1e5),
    _spec('resonance_bandwidth_hz', 800.0, 'demodulation bandwidth around the resonance', 'Hz', 10.0, 1e5),
    _spec('bearing.rollers', 0, 'rollers per row (0 = from the config)', '', 0, ROLLERS.hi),
    _spec('bearing.roller_diameter', 0.0, 'roller diameter (0 = from the config)', 'm', 0.0, 1.0),
    _spec('bearing.pitch_diameter', 0.0, 'pitch diameter (0 = from the config)', 'm', 0.0, 5.0),
    _spec('bearing.contact_angle_deg', 0.0, 'contact angle (0 = from the config)', 'deg', 0.0, 60.0),
    _spec('gear.pinion_teeth', 0, 'pinion teeth (0 = from the config)', '', 0, GEAR_TEETH.hi),
    _spec('gear.gear_teeth', 0, 'gear teeth (0 = from the config)', '', 0, GEAR_TEETH.hi),
) + tuple(_spec(f'thresholds.{band}.{lvl}', 0.0, f'{lvl} threshold of {band} level (0 = statistical decision only)',
                'm/s^2', 0.0, 1e6) for band in BAND_NAMES for lvl in ('warn', 'alarm')) + tuple(
    _spec(s.name, s.default, s.description, s.unit, s.min, s.max) for s in SENSOR_CHECK_SPECS) + tuple(  # sensor_check.*
    _spec(s.name, s.default, s.description, s.unit, s.min, s.max) for s in LONG_RECORD_SPECS)    # long_record.*


def _monitor_settings(v):
    """MonitorSettings from the declared parameter values ``v`` (name -> value); a band's threshold pair
    is kept when either of its warn/alarm values is > 0 (0 = the statistical threshold). Raises
    ValueError naming the setting."""
    thresholds = {}
    for band in BAND_NAMES:
        w, a = v[f'thresholds.{band}.warn'], v[f'thresholds.{band}.alarm']
        if w > 0 or a > 0:
            thresholds[band] = (w if w > 0 else a, a if a > 0 else float('inf'))
    try:
        demod_band = parse_demod_band(v['demod_band'])
    except ValueError as exc:
        raise ValueError(f'demod_band {exc}') from None
    return MonitorSettings(window_s=v['window_s'], update_period_s=v['update_period_s'],
                           false_alarm_probability=v['false_alarm_probability'], axis=v['axis'],
                           demod_band=demod_band, slip_tolerance=v['slip_tolerance'],
                           persistence_k=v['persistence_k'], persistence_n=v['persistence_n'],
                           thresholds=thresholds, baseline_windows=v['baseline_windows'],
                           sensor=SensorCheckSettings.from_parameters(v),
                           long_record=LongRecordSettings.from_parameters(v))


def _catalogue_inputs(v, point):
    """The band catalogue's inputs for ``point``: from the ``config`` file ('' = the package default) with
    the bearing.* and gear.* parameters as overrides (0 = keep; see catalogue_for)."""
    geo = {k: v[f'bearing.{k}'] for k in ('rollers', 'roller_diameter', 'pitch_diameter', 'contact_angle_deg')}
    return catalogue_for(v['config'], point, geo, v['gear.pinion_teeth'], v['gear.gear_teeth'],
                         bearing_resonance_hz=v['bearing_resonance_hz'],
                         resonance_bandwidth_hz=v['resonance_bandwidth_hz'])


def _check_points(points, config_path):
    """ValueError naming the points the machine config does not measure: the monitor would wait on a
    topic nobody publishes, with the catalogue of another point."""
    known = config_point_names(config_path)
    unknown = [p for p in points if known is not None and p not in known]
    if unknown:
        raise ValueError(f'points: {", ".join(unknown)} not a measurement point of the machine config '
                         f'{config_path or "(package default)"} (it has {", ".join(known)})')


def _baselines(path):
    """The learnt baselines of ``baseline_file`` ({} when not set); a bad file is a StartupError."""
    if not path:
        return {}
    try:
        return read_baselines(path)
    except BaselineFileError as exc:
        raise StartupError(f'baseline_file {exc}') from exc


class MonitorNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        points_desc = ParameterDescriptor(description='measurement points to monitor (topic loco_vib/accel/<point>), '
                                          'start-up only', read_only=True)
        # `-p points:=[]` comes as a value of no type (None): the empty list it is
        self.points = list(self.declare_parameter('points', DEFAULT_POINTS, points_desc).value or [])
        if not self.points or any(not p or '/' in p for p in self.points):
            raise StartupError(f'points must be non-empty names without "/", got {self.points!r}')
        v = declare_specs(self, MONITOR_SPECS)
        self.speed_rpm = v['speed_rpm']
        if self.speed_rpm < 0:
            raise StartupError(f'speed_rpm must be >= 0, got {self.speed_rpm}')
        self.stale_timeout_s, self.publish_spectra = v['stale_timeout_s'], v['publish_spectra']
        try:
            _check_points(self.points, v['config'])
            self.settings = _monitor_settings(v)
            if v['sample_rate_hz']:
                self.settings.check_sample_rate(v['sample_rate_hz'])
            self.inputs = {p: _catalogue_inputs(v, p) for p in self.points}
        except (ValueError, OSError, KeyError, TypeError, DemodBandError) as exc:
            raise StartupError(str(exc)) from exc
        self.baselines = _baselines(v['baseline_file'])
        self.session = MonitorSession(self.settings, self.inputs.__getitem__, fixed_speed_rpm=self.speed_rpm,
                                      baselines=self.baselines, rate_hz=v['sample_rate_hz'] or None)
        self.monitors = self.session.monitors
        self.streams = {p: self.session.stream(p) for p in self.points}   # rate lock per point
        self.errors = {p: 0 for p in self.points}
        self.malformed_reported = {p: 0 for p in self.points}
        self.unmonitorable = {}        # point -> why its stream's rate cannot be monitored (settings vs rate)
        self.last_rx_wall = {p: None for p in self.points}
        self._first_rx_wall = None     # wall time of the first block on any point
        self.last_status = {}
        self._last_report = {}         # point -> wall time of its last window report
        self._speed_msgs = 0
        self._make_interfaces()
        self._last_publish = 0.0
        update_period_s = self.settings.update_period_s
        # wall time, as stale_timeout_s: a stopped /clock (a paused simulator) must still turn the points STALE
        self._timer = wall_timer(self, max(0.02, update_period_s / 5.0), self._on_timer)
        self.get_logger().info(f'monitoring {", ".join(self.points)}: window {self.settings.window_s:g} s, update '
                               f'{update_period_s:g} s, P_fa {self.settings.false_alarm_probability:g} per band '
                               f'and window')

    def _make_interfaces(self):
        """Subscriptions (per-point acceleration blocks, shaft speeds; sensor QoS), /diagnostics, and the
        spectrum publishers when publish_spectra is set."""
        self._subs = [self.create_subscription(PointCloud2, topics.ACCEL.format(p),
                                               lambda msg, p=p: self._on_accel(p, msg),
                                               rclpy_qos(topics.ACCEL, depth=STREAM_QUEUE_BLOCKS))
                      for p in self.points]
        self._speed_sub = self.create_subscription(JointState, topics.SHAFT_SPEEDS.name, self._on_speeds,
                                                   rclpy_qos(topics.SHAFT_SPEEDS, depth=STREAM_QUEUE_BLOCKS))
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, rclpy_qos(topics.DIAGNOSTICS))
        self._spec_pubs = {}
        if self.publish_spectra:
            for p in self.points:
                self._spec_pubs[p] = (
                    self.create_publisher(Float32MultiArray, topics.SPECTRUM.format(p), rclpy_qos(topics.SPECTRUM)),
                    self.create_publisher(Float32MultiArray, topics.ENVELOPE_SPECTRUM.format(p),
                                          rclpy_qos(topics.ENVELOPE_SPECTRUM)))

    # -- input -------------------------------------------------------------------------------
    def _bad_block(self, point, why):
        self.get_logger().warning(f'{point}: malformed block skipped ({why}); {self.streams[point].malformed} so far',
                                  throttle_duration_sec=5.0)

    def _on_accel(self, point, msg):
        self.last_rx_wall[point] = time.monotonic()
        if self._first_rx_wall is None:
            self._first_rx_wall = self.last_rx_wall[point]
        stream = self.streams[point]
        try:
            try:
                if msg.header.frame_id and msg.header.frame_id != point:
                    raise ValueError(f'frame_id {msg.header.frame_id!r} on the topic of {point!r}')
                stamp_ns, t_rel, accel = pointcloud2_to_accel(msg)
            except ValueError as exc:
                raise stream.reject(exc) from None
            verdict = self.session.push(point, stamp_ns, t_rel, accel)
            if verdict == 'held':
                self.get_logger().warning(f'{point}: block held back (not at {stream.rate_hz:.3f} Hz or behind the '
                                          'stream; used if the next blocks confirm it)', throttle_duration_sec=5.0)
            elif verdict == 'relocked':
                self.get_logger().warning(f'{point}: the majority of recent blocks run at {stream.rate_hz:.3f} Hz: '
                                          'monitoring restarted at that rate')
            elif verdict == 'rewound':
                self.get_logger().warning(f'{point}: the stream went back in time: monitoring restarted on its '
                                          'new timeline', throttle_duration_sec=5.0)
        except MalformedBlock as exc:
            self._bad_block(point, exc)
        except DemodBandError as exc:          # the stream's rate, now known, cannot carry the band
            stream.reject(exc)
            self.unmonitorable[point] = str(exc)
            self.get_logger().error(f'{point}: not monitored: {exc}', throttle_duration_sec=5.0)
        except Exception as exc:  # noqa: BLE001 - a bad block must never stop the node
            stream.reject(exc)
            self._bad_block(point, f'{type(exc).__name__}: {exc}')

    def _on_speeds(self, msg):
        if self.session.on_speed(ns_from_time(msg.header.stamp), msg.name, msg.velocity, msg.position):
            self._speed_msgs += 1
        else:
            self.get_logger().warning('JointState without a usable motor_shaft/axle speed: skipped',
                                      throttle_duration_sec=5.0)

    # -- output ------------------------------------------------------------------------------
    def _on_timer(self):
        now = time.monotonic()
        changed = False
        for p in self.points:
            rx = self.last_rx_wall[p]
            if rx is None or now - rx > self.stale_timeout_s:
                changed |= self._set_status(p, self._stale_status(p, rx, now))
                continue
            # silence judged on data time against the other points; wall-clock silence is STALE above
            sensor = self.session.sensor_status(p)   # also sets the timing finding for the windows
            mon = self.monitors.get(p)
            if mon is not None and mon.ready:
                changed |= self._analyse_ready_windows(p, mon, now)
            elif p not in self.last_status or self.streams[p].malformed != self.malformed_reported[p] or \
                    (sensor is not None and sensor.faults
                     and now - self._last_report.get(p, 0.0) > 2 * self.settings.update_period_s):
                changed |= self._set_status(p, self._waiting_status(p, sensor))
                self.malformed_reported[p] = self.streams[p].malformed
        if changed or now - self._last_publish >= self.settings.update_period_s:
            self._publish()
            self._last_publish = now

    def _set_status(self, point, status):
        """Keep ``status`` as the point's; True when its level or message changed."""
        prev = self.last_status.get(point)
        self.last_status[point] = status
        return prev is None or prev.level != status.level or prev.message != status.message

    def _stale_status(self, point, rx, now):
        """STALE: nothing received for stale_timeout_s of wall time. A sensor dropout alarm while another
        point's data flows (a dead channel, also one never heard from once the others' data has flowed
        for stale_timeout_s: at a stream's start one point's first block comes a tick before another's);
        with every point silent (no stream yet, or the stream has stopped) the channel is not judged."""
        msg = 'no data received' if rx is None else f'no data for {now - rx:.1f} s'
        values = {'malformed_blocks': self.streams[point].malformed}
        silent_since = rx if rx is not None else self._first_rx_wall
        others_flow = any(r is not None and now - r <= self.stale_timeout_s
                          for q, r in self.last_rx_wall.items() if q != point)
        if silent_since is not None and now - silent_since > self.stale_timeout_s and others_flow:
            msg += '; sensor alarm: dropout'
            values.update({'sensor.state': 'alarm', 'sensor.fault': 'dropout'})
        return self._point_status(point, STALE, msg, values)

    def _analyse_ready_windows(self, point, mon, now):
        """Analyse every full grid window in order (a replay may deliver faster than real time) and take
        the last report as the point's status (publishing its spectra if asked). An analysis error is
        logged and counted, and the other points go on. Returns True when a report was made."""
        report = None
        try:
            while mon.ready:
                report = mon.update(want_spectra=self.publish_spectra)
        except Exception as exc:  # noqa: BLE001 - report it, keep monitoring the other points
            self.errors[point] += 1
            self.get_logger().error(f'{point}: analysis failed ({type(exc).__name__}: {exc}); window skipped',
                                    throttle_duration_sec=5.0)
            return False
        if report is None:
            return False
        self.last_status[point] = self._status(point, report)
        self._last_report[point] = now
        if self.publish_spectra and report.spectrum is not None:
            pub_s, pub_e = self._spec_pubs[point]
            pub_s.publish(_float_array_msg(report.spectrum_hz, report.spectrum))
            if report.envelope is not None:
                pub_e.publish(_float_array_msg(report.envelope_hz, report.envelope))
        return True

    def _waiting_status(self, point, sensor):
        """No window yet (or none fills: blocks lost): malformed blocks and the stream's sensor findings
        still count."""
        n = self.streams[point].malformed
        level = WARN if n != self.malformed_reported[point] else OK
        text = f'{n} malformed block(s) skipped' if n else 'waiting for a full window'
        if point in self.unmonitorable and self.streams[point].monitor is None:
            level, text = ERROR, f'not monitored: {self.unmonitorable[point]}'
        values = {'malformed_blocks': n}
        if sensor is not None:
            values.update({'sensor.state': sensor.state, 'sensor.fault': sensor.fault_text})
            if sensor.faults:
                level = max(level, LEVEL_OF_STATE[sensor.state])
                text += f'; sensor {sensor.state}: {sensor.message}'
        return self._point_status(point, level, text, values)

    def _status(self, point, report):
        level = LEVEL_OF_STATE[report.level]
        message = report.message
        n_bad = self.streams[point].malformed
        new_bad = n_bad - self.malformed_reported[point]
        if new_bad > 0:
            level = max(level, WARN)
            message += f'; {new_bad} malformed block(s) skipped'
        self.malformed_reported[point] = n_bad
        values = report.diagnostic_values()
        mon = self.monitors[point]
        values['malformed_blocks'] = n_bad
        values['gaps'] = mon.counters['gaps']
        values['sample_rate_hz'] = mon.fs
        if self.streams[point].relocks:
            values['rate_relocks'] = self.streams[point].relocks
        if self.streams[point].rewinds:
            values['stream_restarts'] = self.streams[point].rewinds
        if self.errors[point]:
            values['analysis_errors'] = self.errors[point]
        # stamp time of the window's last sample, exact to the µs (a float would print with 6 digits)
        values['window_end_s'] = f'{report.t_s + (self.session.t_ref_ns or 0) * 1e-9:.6f}'
        if report.demod_band_hz:
            values['demod_band_hz'] = f'{report.demod_band_hz[0]:.0f}-{report.demod_band_hz[1]:.0f}'
        if report.learning:
            values['learning_baseline'] = True
        return self._point_status(point, level, message, values)

    def _point_status(self, point, level, message, values):
        """A point's status: named '<node name>: <point>', hardware id the point, qualified by the node's
        namespace when it has one (/axle2/bearing_left): two monitors side by side (one per axle) are told
        apart, as the simulators are by their full names."""
        ns = self.get_namespace().rstrip('/')
        return diagnostic_status(f'{self.get_name()}: {point}', level, message,
                                 hardware_id=f'{ns}/{point}' if ns else point, values=values)

    def _publish(self):
        statuses = [self.last_status[p] for p in self.points if p in self.last_status]
        if statuses:
            self._diag_pub.publish(diagnostic_array(self.get_clock().now().nanoseconds, statuses))


def main(argv=None):
    """Console script `monitor` (and `loco-vib monitor`): argv with --ros-args goes to rclpy."""
    return spin_until_shutdown(list(sys.argv if argv is None else argv), 'monitor', MonitorNode)


if __name__ == '__main__':
    sys.exit(main())
