"""Ground truth of a simulator bag: which faults were injected, from when, at what severity over time.

The simulator (live node and ``loco-vib simulate``) publishes a ``loco_vib_simulator: faults`` status
once a second on ``/diagnostics``. Its values hold every fault parameter (``fault.<location>.<name>``,
and ``sensor.<point>.<name>``) and, for each active fault, ``<location>.<name>.onset_s``: the
simulation time at which it was injected. Severities may change from one status to the next (a
growing spall), so each fault carries its severity samples, not one number.

Time base: seconds of *data time* since the simulator's time origin (the stamp of its first sample,
where ``onset_s`` counts from). A message's log time is mapped to data time through the acceleration
blocks (log time of a block -> stamp of its last sample), so a live recording at any real-time factor
and an offline bag share one clock.
"""
from dataclasses import dataclass, field

import numpy as np

from loco_vib.bag import open_bag
from loco_vib.topics import cdr
from loco_vib.sim.run import origin_ns_from_realtime, origin_on_block_grid
from loco_vib.sim.settings import GROUND_TRUTH_SETTINGS, SPECS_BY_NAME, fault_kind, fault_location

FAULTS_STATUS_SUFFIX = ': faults'
REALTIME_STATUS_SUFFIX = ': realtime'
SIMULATOR_NODE = 'loco_vib_simulator'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
ACCEL_TYPE = 'sensor_msgs/msg/PointCloud2'
ONSET_SUFFIX = '.onset_s'
TIME_OFFSET_KIND = 'time_offset_ms'     # the sensor fault that shifts a point's stamps


class TruthError(ValueError):
    """The bag holds no usable ground truth; the message says what is missing."""


@dataclass
class FaultEpisode:
    """One injected fault from its onset to its end (None: still active when the bag ends).

    location: component ('bearing_left', 'gear', 'wheel_left', or a measurement point for sensor
    faults); kind: 'outer_race', 'tooth_crack', ...; parameter: the setting's name; unit: its unit;
    onset_s, end_s: s of data time; times_s, severities: the severity samples (unit), times in s.
    """
    location: str
    kind: str
    parameter: str
    onset_s: float
    end_s: float = None
    times_s: list = field(default_factory=list)
    severities: list = field(default_factory=list)
    unit: str = ''

    def severity_at(self, t_s):
        """Severity (unit) at data time t_s (s): linear between the samples, the first sample from the onset."""
        if not self.times_s or t_s < self.onset_s:
            return float('nan')
        return float(np.interp(t_s, self.times_s, self.severities))

    def active_at(self, t_s):
        return self.onset_s <= t_s and (self.end_s is None or t_s < self.end_s)

    @property
    def of_sensor(self):
        """A sensor or data fault (sensor.<point>.<kind>): it is in that point's channel alone, unlike a
        machine fault, whose vibration reaches every point."""
        return self.parameter.startswith('sensor.')

    def concerns(self, point):
        """Whether a pipeline's verdicts for ``point`` are judged against this fault."""
        return not self.of_sensor or point == self.location


@dataclass
class Truth:
    """origin_ns: stamp of simulation time 0; start_s, end_s: the data the bag covers (s);
    episodes: FaultEpisodes; clock: LogClock mapping the bag's log times to data time."""
    path: str
    origin_ns: int
    start_s: float
    end_s: float
    episodes: list
    clock: 'LogClock'
    simulator: str = ''
    clock_topics: tuple = ()      # acceleration topics with true stamps; the clock was built from the first
    block_ns: int = 0             # duration of one block (its stamp is its first sample)
    status_log_ns: dict = field(default_factory=dict)   # header stamp -> log time of the faults statuses
    operating: list = field(default_factory=list)       # per faults status: {setting: value} (speed, load, excitation)
    points: tuple = ()            # the measurement points of the bag's acceleration topics

    def operating_points(self):
        """The distinct operating settings of the run (speed, torque, excitation), in order of appearance."""
        seen = []
        for op in self.operating:
            if op and op not in seen:
                seen.append(op)
        return seen

    def episodes_of(self, kind):
        return [e for e in self.episodes if e.kind == kind]

    def unhealthy_intervals(self, kind, point=None):
        """[(t0, t1)] s during which a fault of this kind is injected anywhere, or for ``point``: a machine
        fault anywhere, a sensor fault on that point's own channel."""
        return [(e.onset_s, self.end_s if e.end_s is None else e.end_s) for e in self.episodes_of(kind)
                if point is None or e.concerns(point)]


class LogClock:
    """Log time (ns) -> data time (s since origin_ns), through pairs (log ns, data stamp ns).

    Between pairs: linear interpolation; outside them: the nearest pair's offset (slope 1). With no
    pairs, log time is data time."""

    def __init__(self, log_ns, stamp_ns, origin_ns):
        order = np.argsort(log_ns, kind='stable')
        self.log_ns = np.asarray(log_ns, dtype=np.int64)[order]
        self.stamp_ns = np.asarray(stamp_ns, dtype=np.int64)[order]
        self.origin_ns = int(origin_ns)
        if self.log_ns.size:      # float ns relative to the first pair and the origin (exact to < 1 ns)
            self._rel_log = (self.log_ns - self.log_ns[0]).astype(float)
            self._rel_stamp = (self.stamp_ns - self.origin_ns).astype(float)

    def data_s(self, log_ns):
        if self.log_ns.size == 0:
            return (int(log_ns) - self.origin_ns) * 1e-9
        rel_log, rel_stamp = self._rel_log, self._rel_stamp
        x = float(int(log_ns) - int(self.log_ns[0]))
        if x <= rel_log[0]:
            return float(rel_stamp[0] + x - rel_log[0]) * 1e-9
        if x >= rel_log[-1]:
            return float(rel_stamp[-1] + x - rel_log[-1]) * 1e-9
        return float(np.interp(x, rel_log, rel_stamp)) * 1e-9


def _number(text):
    """A status value as a float ('true'/'false' as 1/0); None when it is neither."""
    t = str(text).strip().lower()
    if t in ('true', 'false'):
        return 1.0 if t == 'true' else 0.0
    try:
        return float(t)
    except ValueError:
        return None


def _severity_key(values, label):
    """The value key holding the severity of the fault labelled '<location>.<name>' (any group prefix:
    'fault.bearing_left.outer_race_depth_mm'), or the label itself ('sensor.bearing_left.gain')."""
    if label in values:
        return label
    for key in values:
        if key.endswith('.' + label) and not key.endswith(ONSET_SUFFIX) and key.count('.') == label.count('.') + 1:
            return key
    return None


def read_truth(path, warn=None):
    """Read the ground truth of a bag (directory or .mcap). Raises TruthError or BagError."""
    with open_bag(path, warn=warn) as bag:
        scan = _scan_bag(bag)
    statuses = scan.statuses
    if not statuses:
        raise TruthError(f'{path}: no ground truth (no "{SIMULATOR_NODE}: faults" status on a /diagnostics topic)')
    clock_topics = _clock_topics(scan, warn)
    accel_log, accel_stamp = scan.accel.get(clock_topics[0], ([], [])) if clock_topics else ([], [])
    sims = sorted({st['hardware_id'] or st['name'] for _, st in statuses})
    if len(sims) > 1:
        raise TruthError(f'{path}: ground truth of {len(sims)} simulators ({", ".join(sims)}); '
                         'score one axle at a time')
    block_ns = int(np.median(np.diff(accel_stamp))) if len(accel_stamp) > 1 else 0
    end_stamps = [s + block_ns for s in accel_stamp]
    origin = _origin_ns(scan, accel_stamp)
    clock = LogClock(accel_log, end_stamps, origin)
    if accel_stamp:
        start_s, end_s = (min(accel_stamp) - origin) * 1e-9, (max(end_stamps) - origin) * 1e-9
    else:
        start_s, end_s = clock.data_s(statuses[0][0]), clock.data_s(statuses[-1][0])
    return Truth(path=str(path), origin_ns=origin, start_s=start_s, end_s=end_s,
                 episodes=_episodes(statuses, clock), clock=clock, simulator=sims[0],
                 clock_topics=clock_topics, block_ns=block_ns, status_log_ns=scan.status_log_ns,
                 operating=[_operating(st['values']) for _, st in statuses],
                 points=tuple(sorted(n.rsplit('/', 1)[-1] for n in scan.accel)))


@dataclass
class _BagScan:
    """What read_truth takes from a bag: the faults statuses (log time ns, status dict) and the
    simulator's status stamp → log time; the origins the realtime statuses report (ns); per acceleration
    topic (sorted by name) the log times and header stamps (ns) of its blocks, from which the clock that
    maps log time to data time is built."""

    statuses: list = field(default_factory=list)
    status_log_ns: dict = field(default_factory=dict)
    origins: list = field(default_factory=list)
    grid: tuple = ()                                   # (block_size, sample_rate_hz) the realtime status gives
    accel: dict = field(default_factory=dict)          # topic -> ([log ns], [stamp ns])


def _scan_bag(bag):
    """One pass over the bag's /diagnostics and its acceleration topics (undecodable messages are
    skipped: the bag layer has reported them)."""
    scan = _BagScan()
    diag_topics = [n for n, t in bag.topics.items() if t.msg_type == DIAGNOSTICS_TYPE]
    accel_topics = sorted(n for n, t in bag.topics.items() if t.msg_type == ACCEL_TYPE and '/accel/' in n)
    scan.accel = {n: ([], []) for n in accel_topics}
    for topic, _type, log_ns, raw in bag.messages(topics=diag_topics + accel_topics):
        if topic in scan.accel:
            try:
                stamp = cdr.decode_header(raw)[0]
            except ValueError:
                continue
            scan.accel[topic][0].append(log_ns)
            scan.accel[topic][1].append(stamp)
            continue
        try:
            stamp, sts = cdr.decode_diagnostic_array(raw)
        except ValueError:
            continue
        for st in sts:
            if st['name'].endswith(FAULTS_STATUS_SUFFIX) and any(k.startswith('fault.') for k in st['values']):
                scan.statuses.append((log_ns, st))
                scan.status_log_ns[stamp] = log_ns
            elif st['name'].endswith(REALTIME_STATUS_SUFFIX) and 'sim_time_s' in st['values']:
                o = origin_ns_from_realtime(st['values'])
                if o is not None:
                    scan.origins.append(o)
                    scan.grid = (int(st['values']['block_size']), float(st['values']['sample_rate_hz']))
    return scan


def _clock_topics(scan, warn):
    """The acceleration topics whose stamps the clock may follow, in name order: those of points that no
    faults status shows with a ``sensor.<point>.time_offset_ms`` fault. Such a fault shifts that point's
    stamps (a skewed DAQ clock), and a clock built on them would move every later time by the offset. When
    every point had one, all topics, with a warning."""
    shifted = {key.split('.')[1] for _, st in scan.statuses for key, value in st['values'].items()
               if key.startswith('sensor.') and key.endswith('.' + TIME_OFFSET_KIND) and _number(value)}
    topics = [n for n in scan.accel if scan.accel[n][0]]
    clean = [n for n in topics if n.rsplit('/', 1)[-1] not in shifted]
    if topics and not clean and warn is not None:
        warn(f'every acceleration topic had a {TIME_OFFSET_KIND} fault: the clock follows the shifted stamps '
             f'of {topics[0]}')
    return tuple(clean or topics)


def _origin_ns(scan, accel_stamp):
    """Data time 0 (ns of header stamp). A live node reports its origin (the race between its counters
    only ever makes it look later: take the earliest), to a few hundred ns, which a block's stamp puts
    exactly on the block grid (off it, a 1 s window ending at a 2 s onset held 44 ns of the fault and was
    labelled with it); an offline bag starts at simulation time 0 (its first block's stamp), and a bag
    without acceleration at its first faults status."""
    if scan.origins:
        origin = min(scan.origins)
        return origin_on_block_grid(origin, min(accel_stamp), *scan.grid) if accel_stamp else origin
    if accel_stamp:
        return min(accel_stamp)
    return min(log for log, _ in scan.statuses)


def _operating(values):
    """The speed, load and excitation settings of a faults status, typed as in the settings table."""
    out = {}
    for name in GROUND_TRUTH_SETTINGS:
        if name not in values:
            continue
        default = SPECS_BY_NAME[name].default
        text = values[name]
        if isinstance(default, bool):
            out[name] = str(text).lower() == 'true'
        elif isinstance(default, float):
            v = _number(text)
            if v is not None:
                out[name] = v
        else:
            out[name] = str(text)
    return out


def _episodes(statuses, clock):
    """FaultEpisodes from the time-ordered faults statuses."""
    open_eps = {}          # label -> FaultEpisode
    done = []
    for log_ns, st in statuses:
        t = clock.data_s(log_ns)
        values = st['values']
        labels = {k[:-len(ONSET_SUFFIX)]: _number(v) for k, v in values.items() if k.endswith(ONSET_SUFFIX)}
        for label in list(open_eps):
            if label not in labels:
                ep = open_eps.pop(label)
                ep.end_s = t
                done.append(ep)
        for label, onset in labels.items():
            if onset is None:
                continue
            key = _severity_key(values, label)
            sev = _number(values[key]) if key else None
            ep = open_eps.get(label)
            if ep is not None and abs(ep.onset_s - onset) > 1e-9:      # cleared and injected again in between
                ep.end_s = onset
                done.append(open_eps.pop(label))
                ep = None
            if ep is None:
                ep = FaultEpisode(location=fault_location(label), kind=fault_kind(label), parameter=key or label,
                                  onset_s=onset,
                                  unit=_unit(st['message'], label))
                open_eps[label] = ep
            if sev is not None:
                ep.times_s.append(float(max(t, onset)))
                ep.severities.append(sev)
    done.extend(open_eps.values())
    for ep in done:
        if ep.times_s:                 # the first sample's severity holds from the onset
            ep.times_s.insert(0, ep.onset_s)
            ep.severities.insert(0, ep.severities[0])
    return sorted(done, key=lambda e: (e.onset_s, e.location, e.kind))


def _unit(message, label):
    """The unit written after '<label>=<value>' in the status message ('active: x.y=0.1 mm, ...')."""
    for part in message.split(':', 1)[-1].split(','):
        name, _, rest = part.strip().partition('=')
        if name == label:
            bits = rest.split()
            return bits[1] if len(bits) > 1 else ''
    return ''
