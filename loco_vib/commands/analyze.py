"""`loco-vib analyze BAG [--json] [--plot DIR]`: the monitor's core over a recorded bag (no ROS needed).

Runs loco_vib.monitor.bag_analysis.analyze_bag (one PointMonitor per point in log-time order, the
node's defaults) and prints per point and band: the characteristic frequency, median level and SNR
over the windows, the fraction of windows with a detection, the final and the worst state.
"""
import json
import os
import sys

import numpy as np

from loco_vib.commands.limits_option import add_monitor_limit_options, monitor_limits_from_args
from loco_vib.outputs import for_option, output_directory

HELP = 'Run the condition monitor over a recorded bag and print a per-point, per-band table'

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
    add_monitor_limit_options(parser)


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


def _settings_from_args(args):
    """MonitorSettings from the command line; a bad value is a CommandError naming it."""
    from loco_vib.cli import CommandError
    from loco_vib.monitor import MonitorSettings, parse_demod_band
    try:
        demod = parse_demod_band(args.demod_band)
    except ValueError as exc:
        raise CommandError(f'--demod-band {exc}') from None
    limits = monitor_limits_from_args(args)
    try:
        return MonitorSettings(window_s=args.window, update_period_s=args.update_period,
                               false_alarm_probability=args.pfa, axis=args.axis, demod_band=demod,
                               baseline_windows=args.baseline_windows, **limits)
    except ValueError as exc:
        raise CommandError(str(exc)) from None


def read_baseline_option(path):
    """{point: Baseline dict} of the --baseline file at ``path`` (analyze and score); a broken file is a
    CommandError naming the option."""
    from loco_vib.cli import CommandError
    from loco_vib.monitor import BaselineFileError, read_baselines
    try:
        return read_baselines(path)
    except BaselineFileError as exc:
        raise CommandError(f'--baseline {exc}') from None


def _save_baselines(bag, result, path):
    """Write the baseline of every point of ``result`` (analyze_bag's) as the --save-baseline file."""
    from loco_vib.cli import CommandError
    from loco_vib.monitor import BaselineFileError, write_baselines
    try:
        write_baselines(path, bag, {p: e['baseline'] for p, e in result.items()})
    except BaselineFileError as exc:
        raise CommandError(f'--save-baseline {exc}') from None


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
    written = []
    for point, e in result.items():
        reps = [r for r in e['reports'] if r.evaluated]
        if not reps:
            continue
        safe = point.strip('/').replace('/', '_')
        for kind, fig in (('spectrum', pm.spectrum_figure(point, reps, e['inputs'], fmax_hz=3000.0)),
                          ('envelope', pm.envelope_figure(point, reps, e['inputs'])),
                          ('spectrogram', pm.spectrogram_figure(point, reps, fmax_hz=3000.0))):
            with for_option('--plot'):
                written.append(pm.save_figure(fig, os.path.join(directory, f'{safe}_{kind}.png')))
    return written


def run(args):
    from loco_vib.bag import BagError
    from loco_vib.cli import CommandError
    from loco_vib.monitor import ConfigCatalogueError, DemodBandError, analyze_bag, json_safe
    if not os.path.exists(args.bag):
        raise CommandError(f'{args.bag}: no such bag')
    settings = _settings_from_args(args)
    from loco_vib.config.limits import number_in_range
    number_in_range('--speed-rpm', args.speed_rpm, lo=0, unit='rpm', note=' (0 = none)', error=CommandError)
    points = set(p.strip() for p in args.points.split(',')) if args.points else None
    warnings = []
    baselines = read_baseline_option(args.baseline) if args.baseline else None
    if args.plot:                     # before the analysis, which may take minutes
        with for_option('--plot'):
            output_directory(args.plot)
    try:
        result = analyze_bag(args.bag, points=points, config=args.config, speed_rpm=args.speed_rpm, settings=settings,
                             keep_reports=bool(args.plot), warn=warnings.append, baselines=baselines)
    except ConfigCatalogueError as exc:
        raise CommandError(f'--config {exc}') from None
    except DemodBandError as exc:
        raise CommandError(f'--demod-band: {exc.detail}') from None
    except (BagError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    if args.save_baseline:
        _save_baselines(args.bag, result, args.save_baseline)
    summary = {p: summarize(e) for p, e in result.items()}
    if args.json:
        print(json.dumps(json_safe(_json_report(args, result, summary, warnings)), indent=1))
    else:
        print(format_table(args.bag, summary))
        for w in warnings:
            print(f'warning: {w}', file=sys.stderr)
    if args.plot:
        written = _write_plots(args.plot, result)
        if not args.json:
            print('\nplots: ' + ', '.join(written))
    return 0
