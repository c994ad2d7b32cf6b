"""`loco-vib analyze BAG [--json] [--plot DIR]`: the monitor's core over a recorded bag (no ROS needed).

Reads the acceleration blocks (``.../loco_vib/accel/<point>``, PointCloud2) and the shaft speeds
(``.../loco_vib/shaft_speeds``, JointState) with loco_vib.bag, runs one PointMonitor per point in
log-time order with the node's defaults, and prints per point and band: the characteristic
frequency, median level and SNR over the windows, the fraction of windows with a detection, the
final and the worst state.
"""
import json
import math
import os
import sys

import numpy as np

HELP = 'Run the condition monitor over a recorded bag and print a per-point, per-band table'

from loco_vib.topics import ACCEL_MARK, SPEED_SUFFIX
_RANK = {'ok': 0, 'warn': 1, 'alarm': 2}


def register(parser):
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--json', action='store_true', help='print JSON instead of the table')
    parser.add_argument('--plot', metavar='DIR', help='write <point>_spectrum/_envelope/_spectrogram.png here')
    parser.add_argument('--points', help='comma-separated points (default: every accel topic in the bag)')
    parser.add_argument('--config', help='machine config YAML for the bearing/gear geometry (default: the package '
                                         'default config)')
    parser.add_argument('--speed-rpm', type=float, default=0.0,
                        help='motor speed to assume when the bag has no shaft speeds')
    parser.add_argument('--window', type=float, default=1.0, help='analysis window, s (default 1.0)')
    parser.add_argument('--update-period', type=float, default=0.5, help='update period, s (default 0.5)')
    parser.add_argument('--pfa', type=float, default=1e-3,
                        help='false-alarm probability per band and window (default 1e-3)')
    parser.add_argument('--axis', type=int, default=2, choices=(0, 1, 2), help='0 axial, 1 lateral, 2 vertical')
    parser.add_argument('--demod-band', default='kurtogram', help="'kurtogram', 'resonance' or 'lo,hi' in Hz")
    parser.add_argument('--baseline-windows', type=int, default=0,
                        help='learn a healthy baseline over the first N windows of each point')
    parser.add_argument('--baseline', metavar='FILE',
                        help='healthy baseline (JSON from --save-baseline): band states relative to it')
    parser.add_argument('--save-baseline', metavar='FILE',
                        help='write the band levels of this (healthy) bag as a baseline JSON per point')


def analyze_bag(path, points=None, config=None, speed_rpm=0.0, settings=None, keep_reports=False, warn=None,
                baselines=None):
    """Run the monitor over a bag. Returns {point: {'reports': [PointReport...] (if keep_reports),
    'summaries': [report.summary()], 'malformed': n, 'inputs': CatalogueInputs, 'baseline': Baseline of
    all evaluated windows, 'sensor': [(t_s, SensorStatus)] on the update grid of data time, 't_ref_ns':
    the stamp (ns) the reports' t_s count from}}.
    baselines: {point: Baseline dict} to judge the band states against."""
    from loco_vib.bag import open_bag
    from loco_vib.monitor import MonitorSettings
    run = _BagRun(settings or MonitorSettings(), _config_catalogue(config), speed_rpm, baselines, keep_reports)
    with open_bag(path, warn=warn) as bag:
        accel_topics, speed_topics = _monitored_topics(bag.topics, path, points)
        for topic, _type, _log_ns, raw in bag.messages(topics=list(accel_topics) + list(speed_topics)):
            if topic in speed_topics:
                run.on_speed(speed_topics[topic], raw)
            else:
                run.on_accel(*accel_topics[topic], raw)
    return run.result()


def _config_catalogue(config):
    """point -> CatalogueInputs from the machine config at ``config`` (None: the package default);
    a config that does not give one is the user's --config error."""
    from loco_vib.monitor.session import catalogue_for

    def catalogue(point):
        try:
            return catalogue_for(config, point)
        except ValueError as exc:
            from loco_vib.cli import CommandError
            raise CommandError(f'--config {exc}') from exc
    return catalogue


def _is_root(prefix):
    return prefix in ('', '/')


def _baselines_under(baselines, prefix):
    """{point: Baseline dict} of the points under one namespace prefix, keyed by the point's name
    within it, from {point name as analyze_bag reports it: Baseline dict} (or None)."""
    baselines = baselines or {}
    return ({p: b for p, b in baselines.items() if _is_root(prefix) and '/' not in p}
            | {p[len(prefix):]: b for p, b in baselines.items() if not _is_root(prefix) and p.startswith(prefix)})


def _monitored_topics(topics, path, points):
    """({accel topic: (namespace prefix, point)}, {shaft-speed topic: namespace prefix}) among a
    bag's ``topics`` ({name: info}); points: the points to keep, None: all. Raises ValueError when
    no acceleration topic is left."""
    accel_topics = {}
    speed_topics = {}
    for name, info in topics.items():
        if ACCEL_MARK in name and info.msg_type == 'sensor_msgs/msg/PointCloud2':
            prefix, point = name.split(ACCEL_MARK, 1)
            if points is None or point in points:
                accel_topics[name] = (prefix, point)
        elif name.endswith(SPEED_SUFFIX) and info.msg_type == 'sensor_msgs/msg/JointState':
            speed_topics[name] = name[:-len(SPEED_SUFFIX)]
    if not accel_topics:
        raise ValueError(f'{path}: no acceleration topics (*/{ACCEL_MARK}<point>, PointCloud2)'
                         + (f' for points {sorted(points)}' if points else ''))
    return accel_topics, speed_topics


def _push_block(session, stream, point, raw):
    """Decode one acceleration record (CDR PointCloud2) and push it to the point's stream; a record
    that does not decode or that the stream refuses is counted by the stream and dropped."""
    from loco_vib.monitor.stream import MalformedBlock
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
        self.prefix_of = {}         # point name -> prefix
        self.next_grid_s = None     # next sensor-status sample, s of data time

    def session_of(self, prefix):
        if prefix not in self.sessions:
            from loco_vib.monitor.session import MonitorSession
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
        self.prefix_of[name] = prefix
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
            from loco_vib.monitor import Baseline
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
        for name, entry in self.out.items():
            entry['t_ref_ns'] = self.session_of(self.prefix_of[name]).t_ref_ns
        return self.out


def summarize_sensor(samples):
    """``points.<point>.sensor`` of the JSON: state_final, state_worst, the faults seen (first and
    last time, s of data time, and the last detail) over the sensor statuses of the run."""
    if not samples:
        return {'state_final': 'ok', 'state_worst': 'ok', 'faults': {}, 'fault_final': 'none'}
    seen = {}
    for t, st in samples:
        for f in st.faults:
            e = seen.setdefault(f, {'first_s': t, 'last_s': t, 'windows': 0})
            e['last_s'] = t
            e['windows'] += 1
            e['detail'] = st.details[f]
    return {'state_final': samples[-1][1].state,
            'state_worst': max((st.state for _, st in samples), key=_RANK.get),
            'fault_final': samples[-1][1].fault_text, 'faults': seen}


def summarize(entry):
    """Per-band aggregate over the evaluated windows of one point."""
    from loco_vib.monitor import BAND_NAMES
    rows = [s for s in entry['summaries'] if s['evaluated']]
    res = {'windows': len(entry['summaries']), 'evaluated': len(rows), 'malformed_blocks': entry['malformed'],
           'sensor': summarize_sensor(entry.get('sensor', []))}
    if not rows:
        res['note'] = entry['summaries'][-1]['note'] if entry['summaries'] else 'no full window'
        if entry['malformed']:
            res['note'] += f'; {entry["malformed"]} malformed blocks, the last: {entry.get("last_error", "")}'
        return res
    med = lambda key: float(np.median([s[key] for s in rows]))  # noqa: E731
    res.update({'speed_rpm': med('speed_rpm'), 'rms': med('rms'), 'peak': med('peak'),
                'crest_factor': med('crest_factor'), 'kurtosis': med('kurtosis'),
                'level_final': _worse(rows[-1]['level'], res['sensor']['state_final']),
                'level_worst': max([s['level'] for s in rows] + [res['sensor']['state_worst']], key=_RANK.get),
                'message_final': rows[-1]['message']})
    bands = {}
    for name in BAND_NAMES:
        bs = [s['bands'][name] for s in rows if s['bands'][name]['evaluated']]
        if not bs:
            bands[name] = {'evaluated': False}
            continue
        bands[name] = {
            'freq_hz': float(np.median([b['freq_hz'] for b in bs])),
            'level': float(np.median([b['level'] for b in bs])),
            'snr_db': float(np.median([b['snr_db'] for b in bs])),
            'detected_fraction': float(np.mean([b['detected'] for b in bs])),
            'state_final': bs[-1]['state'],
            'state_worst': max((b['state'] for b in bs), key=_RANK.get),
            'evaluated': True,
        }
    res['bands'] = bands
    return res


def _worse(a, b):
    return max(a, b, key=_RANK.get)


def format_table(path, summary):
    lines = [f'bag {path}']
    for point, s in summary.items():
        sensor = s['sensor']
        sensor_line = (f'  sensor: final {sensor["state_final"].upper()} ({sensor["fault_final"]}), worst '
                       f'{sensor["state_worst"].upper()}, seen: {", ".join(sensor["faults"]) or "none"}')
        if not s.get('evaluated'):
            lines.append(f'\n{point}: {s["windows"]} windows, none evaluated ({s.get("note", "")})')
            lines.append(sensor_line)
            continue
        lines.append(f'\n{point}: {s["evaluated"]} windows, motor {s["speed_rpm"]:.0f} rpm, rms {s["rms"]:.3g} m/s², '
                     f'peak {s["peak"]:.3g} m/s², crest {s["crest_factor"]:.2f}, kurtosis {s["kurtosis"]:.2f}; '
                     f'final {s["level_final"].upper()}, worst {s["level_worst"].upper()}'
                     + (f', {s["malformed_blocks"]} malformed blocks' if s['malformed_blocks'] else ''))
        lines.append(sensor_line)
        lines.append(f'  {"band":<20} {"freq Hz":>9} {"level m/s²":>11} {"SNR dB":>7} {"detected":>9} '
                     f'{"state":>6} {"worst":>6}')
        for name, b in s['bands'].items():
            if not b.get('evaluated'):
                lines.append(f'  {name:<20} {"-":>9} {"-":>11} {"-":>7} {"-":>9} {"-":>6} {"-":>6}')
                continue
            lines.append(f'  {name:<20} {b["freq_hz"]:9.2f} {b["level"]:11.4g} {b["snr_db"]:7.1f} '
                         f'{100 * b["detected_fraction"]:8.0f}% {b["state_final"]:>6} {b["state_worst"]:>6}')
    return '\n'.join(lines)


def _json_safe(o):
    if isinstance(o, dict):
        return {k: _json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_safe(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, (np.floating, np.integer)):
        return _json_safe(o.item())
    return o


def _settings_from_args(args):
    """MonitorSettings from the command line; a bad value is a CommandError naming it."""
    from loco_vib.cli import CommandError
    from loco_vib.monitor import MonitorSettings, parse_demod_band
    try:
        demod = parse_demod_band(args.demod_band)
    except ValueError as exc:
        raise CommandError(f'--demod-band {exc}') from None
    try:
        return MonitorSettings(window_s=args.window, update_period_s=args.update_period,
                               false_alarm_probability=args.pfa, axis=args.axis, demod_band=demod,
                               baseline_windows=args.baseline_windows)
    except ValueError as exc:
        raise CommandError(str(exc)) from None


def _read_baselines(path):
    """{point: Baseline dict} of a --baseline JSON file."""
    from loco_vib.cli import CommandError
    try:
        with open(path) as f:
            return json.load(f)['points']
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CommandError(f'--baseline {path}: {exc}') from None


def _save_baselines(bag, result, path):
    """Write the frozen baseline of every point of ``result`` (analyze_bag's) as --save-baseline JSON."""
    doc = {'bag': os.path.abspath(bag), 'points': {}}
    for p, e in result.items():
        e['baseline'].freeze()
        doc['points'][p] = e['baseline'].to_dict()
    with open(path, 'w') as f:
        json.dump(_json_safe(doc), f, indent=1)


def _json_report(args, result, summary, warnings):
    """The --json document: settings, the per-point summary, every window's level and the warnings."""
    return {'bag': os.path.abspath(args.bag), 'false_alarm_probability': args.pfa, 'window_s': args.window,
            'update_period_s': args.update_period, 'points': summary,
            'windows': {p: [{'t_s': s['t_s'], 'level': s['level'], 'message': s['message']}
                            for s in e['summaries']] for p, e in result.items()},
            'warnings': warnings}


def _write_plots(directory, result):
    """Spectrum, envelope and spectrogram PNGs of every point with an evaluated window; returns the paths."""
    from loco_vib import plots_monitor as pm
    os.makedirs(directory, exist_ok=True)
    written = []
    for point, e in result.items():
        reps = [r for r in e['reports'] if r.evaluated]
        if not reps:
            continue
        safe = point.strip('/').replace('/', '_')
        for kind, fig in (('spectrum', pm.spectrum_figure(point, reps, e['inputs'], fmax_hz=3000.0)),
                          ('envelope', pm.envelope_figure(point, reps, e['inputs'])),
                          ('spectrogram', pm.spectrogram_figure(point, reps, fmax_hz=3000.0))):
            written.append(pm.save_figure(fig, os.path.join(directory, f'{safe}_{kind}.png')))
    return written


def run(args):
    from loco_vib.bag import BagError
    from loco_vib.cli import CommandError
    if not os.path.exists(args.bag):
        raise CommandError(f'{args.bag}: no such bag')
    settings = _settings_from_args(args)
    points = set(p.strip() for p in args.points.split(',')) if args.points else None
    warnings = []
    baselines = _read_baselines(args.baseline) if args.baseline else None
    try:
        result = analyze_bag(args.bag, points=points, config=args.config, speed_rpm=args.speed_rpm, settings=settings,
                             keep_reports=bool(args.plot), warn=warnings.append, baselines=baselines)
    except (BagError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    if args.save_baseline:
        _save_baselines(args.bag, result, args.save_baseline)
    summary = {p: summarize(e) for p, e in result.items()}
    if args.json:
        print(json.dumps(_json_safe(_json_report(args, result, summary, warnings)), indent=1))
    else:
        print(format_table(args.bag, summary))
        for w in warnings:
            print(f'warning: {w}', file=sys.stderr)
    if args.plot:
        written = _write_plots(args.plot, result)
        if not args.json:
            print('\nplots: ' + ', '.join(written))
    return 0
