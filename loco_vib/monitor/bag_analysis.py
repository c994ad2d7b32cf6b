"""The monitor over a recorded bag: one path for ``loco-vib analyze`` and the score's reference monitor.

Reads the acceleration blocks (``.../loco_vib/accel/<point>``, PointCloud2) and the shaft speeds
(``.../loco_vib/shaft_speeds``, JointState) with loco_vib.bag and runs them in log-time order
through a MonitorSession per namespace (the node's path: catalogue, time origin, speeds, sensor
check), one PointMonitor per point.
"""
import math

from loco_vib.monitor.report import MonitorSettings
from loco_vib.monitor.session import MonitorSession, catalogue_for
from loco_vib.monitor.stream import MalformedBlock
from loco_vib.monitor.streaming import Baseline


class ConfigCatalogueError(Exception):
    """The machine config given to analyze_bag does not give a point's catalogue: ``config <path>: <what>``.

    Not a ValueError: it is raised while a block is pushed, where a ValueError means a malformed
    block (counted and skipped), and a broken config must stop the run instead."""


def analyze_bag(path, points=None, config=None, speed_rpm=0.0, settings=None, keep_reports=False, warn=None,
                baselines=None):
    """Run the monitor over a bag. Returns {point: {'reports': [PointReport...] (if keep_reports),
    'summaries': [report.summary()], 'malformed': n, 'inputs': CatalogueInputs, 'baseline': Baseline of
    all evaluated windows, 'sensor': [(t_s, SensorStatus)] on the update grid of data time, 't_ref_ns':
    the stamp (ns) the reports' t_s count from}}.
    points: the points to run (None: every acceleration topic); config: machine config YAML path (None:
    the package default); speed_rpm: motor speed to assume without shaft speeds; warn: callable for
    the bag reader's warnings; baselines: {point: Baseline dict} to judge the band states against.
    Raises loco_vib.bag.BagError (an unreadable bag), NoAccelerationTopics (a ValueError: none for
    ``points``) and ConfigCatalogueError (an explicit ``config`` that fails)."""
    from loco_vib.bag import open_bag
    from loco_vib.topics.recorded import recorded_streams
    run = _BagRun(settings or MonitorSettings(), _config_catalogue(config), speed_rpm, baselines, keep_reports)
    with open_bag(path, warn=warn) as bag:
        accel_topics, speed_topics = recorded_streams(bag.topics, path, points)
        for topic, _type, _log_ns, raw in bag.messages(topics=list(accel_topics) + list(speed_topics)):
            if topic in speed_topics:
                run.on_speed(speed_topics[topic], raw)
            else:
                run.on_accel(*accel_topics[topic], raw)
    return run.result()


def _config_catalogue(config):
    """point -> CatalogueInputs from the machine config at ``config`` (None: the package default);
    a config that does not give one is a ConfigCatalogueError."""
    def catalogue(point):
        try:
            return catalogue_for(config, point)
        except ValueError as exc:
            raise ConfigCatalogueError(str(exc)) from exc
    return catalogue


def _is_root(prefix):
    return prefix in ('', '/')


def _baselines_under(baselines, prefix):
    """{point: Baseline dict} of the points under one namespace prefix, keyed by the point's name
    within it, from {point name as analyze_bag reports it: Baseline dict} (or None)."""
    baselines = baselines or {}
    if _is_root(prefix):
        return {p: b for p, b in baselines.items() if '/' not in p}
    return {p[len(prefix):]: b for p, b in baselines.items() if p.startswith(prefix)}


def _push_block(session, stream, point, raw):
    """Decode one acceleration record (CDR PointCloud2) and push it to the point's stream; a record
    that does not decode or that the stream refuses is counted by the stream and dropped."""
    from loco_vib.topics import cdr
    try:
        try:
            stamp_ns, _frame_id, t_rel, accel = cdr.decode_accel_block(raw)
        except ValueError as exc:
            raise stream.reject(exc) from None
        session.push(point, stamp_ns, t_rel, accel)
    except MalformedBlock:
        pass


class _BagRun:
    """The state of one ``analyze_bag`` pass: a MonitorSession per namespace prefix (several axles
    may share a bag) and the result entry of every point seen."""

    def __init__(self, settings, catalogue, speed_rpm, baselines, keep_reports):
        self.settings = settings
        self.catalogue = catalogue
        self.speed_rpm = speed_rpm
        self.baselines = baselines
        self.keep_reports = keep_reports
        self.sessions = {}          # prefix -> MonitorSession
        self.out = {}               # point name -> result entry
        self.names = {}             # (prefix, point) -> point name
        self.next_grid_s = None     # next sensor-status sample, s of data time

    def session_of(self, prefix):
        if prefix not in self.sessions:
            self.sessions[prefix] = MonitorSession(self.settings, self.catalogue, fixed_speed_rpm=self.speed_rpm,
                                                   baselines=_baselines_under(self.baselines, prefix))
        return self.sessions[prefix]

    def on_speed(self, prefix, raw):
        """A shaft-speed record (CDR JointState) of the namespace ``prefix``."""
        from loco_vib.topics import cdr
        try:
            js = cdr.decode_joint_state(raw)
        except ValueError:
            return
        self.session_of(prefix).on_speed(js['stamp_ns'], js['name'], js['velocity'], js['position'])

    def on_accel(self, prefix, point, raw):
        """An acceleration record of ``point`` under ``prefix``: pushed, then every window it completes
        collected and the sensor statuses sampled up to the newest data time."""
        name = point if _is_root(prefix) else f'{prefix}{point}'
        self.names[(prefix, point)] = name
        session = self.session_of(prefix)
        entry = self._entry(name)
        stream = session.stream(point)
        _push_block(session, stream, point, raw)
        entry['malformed'], entry['last_error'] = stream.malformed, stream.last_error
        entry['inputs'] = session.inputs.get(point)
        mon = stream.monitor
        if mon is None:
            return
        self._collect_windows(mon, entry)
        if mon.newest_t is not None:
            self._sample_sensors(mon.newest_t)

    def _entry(self, name):
        if name not in self.out:
            baseline = Baseline(self.settings.baseline_speed_step, self.settings.baseline_quantile)
            self.out[name] = {'reports': [], 'summaries': [], 'malformed': 0, 'inputs': None, 'baseline': baseline,
                              'sensor': []}
        return self.out[name]

    def _collect_windows(self, mon, entry):
        """Every window report the point's monitor has ready, into its entry."""
        while mon.ready:
            r = mon.update(want_spectra=self.keep_reports)
            if r is None:
                break
            entry['summaries'].append(r.summary())
            if r.evaluated:
                entry['baseline'].add(r.speed_rpm, r.bands)
            if self.keep_reports:
                entry['reports'].append(r)

    def _sample_sensors(self, t_now):
        # the sensor status of every point on the update grid of data time (a dead point has no windows)
        period = self.settings.update_period_s
        if self.next_grid_s is None:
            self.next_grid_s = math.ceil(t_now / period) * period
        while t_now >= self.next_grid_s:
            for (prefix, point), name in self.names.items():
                status = self.session_of(prefix).sensor_status(point)
                if status is not None:
                    self.out[name]['sensor'].append((self.next_grid_s, status))
            self.next_grid_s += period

    def result(self):
        """The entries by point name (analyze_bag's return value), each with the stamp (ns) its
        reports' t_s count from."""
        for (prefix, _point), name in self.names.items():
            self.out[name]['t_ref_ns'] = self.session_of(prefix).t_ref_ns
        return self.out
