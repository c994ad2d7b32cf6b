"""`loco-vib score TRUTH_BAG [--verdicts BAG] [--pipeline MAP.yaml | --reference [--sensor-check LIMIT=VALUE …] [--long-record LIMIT=VALUE …]] [--json] [--plot PNG]`.

Scores a monitoring pipeline against the ground truth in a simulator bag (loco_vib.score): per point
and fault kind the detection (warn and alarm), its delay and the severity at detection, and the false
alarms per hour of healthy running.
"""
import json
import os
import sys

from loco_vib.cli import CommandError
from loco_vib.commands.limits_option import MONITOR_LIMITS, add_monitor_limit_options, monitor_limits_from_args

HELP = 'Score a monitoring pipeline\'s /diagnostics verdicts against the ground truth in a simulator bag'


def register(parser):
    parser.add_argument('truth', metavar='TRUTH_BAG', help='bag with the simulator\'s faults statuses')
    parser.add_argument('--verdicts', metavar='BAG',
                        help='bag with the pipeline\'s /diagnostics, recorded while TRUTH_BAG was replayed into it '
                             '(default: TRUTH_BAG itself)')
    who = parser.add_mutually_exclusive_group()
    who.add_argument('--pipeline', metavar='MAP.yaml',
                     help='mapping file: status_name with {point} and, per fault kind, key/warn/alarm '
                          '(default: the reference monitor\'s names)')
    who.add_argument('--reference', action='store_true',
                     help='run the reference monitor\'s core over TRUTH_BAG (baseline from a separate healthy run)')
    parser.add_argument('--baseline', metavar='FILE', help='with --reference: healthy baseline JSON '
                        '(loco-vib analyze --save-baseline)')
    parser.add_argument('--healthy', metavar='BAG', help='with --reference: learn the baseline from this healthy bag '
                        '(default: simulate a healthy twin at the truth\'s speeds, another seed)')
    parser.add_argument('--config', help='with --reference: machine config YAML (default: the package default)')
    add_monitor_limit_options(parser, note='; with --reference: the reference monitor\'s, also for its healthy '
                                           'baseline')
    parser.add_argument('--json', action='store_true', help='print the score as JSON')
    parser.add_argument('--plot', metavar='PNG', help='write a timeline per point: true severity vs the state')


def _baselines(args, truth, settings, warn):
    from loco_vib.score import reference
    if args.baseline and args.healthy:
        raise CommandError('--baseline and --healthy: give one')
    if args.baseline:
        from loco_vib.commands.analyze import read_baseline_option
        return read_baseline_option(args.baseline)
    if args.healthy:
        return reference.baseline_from_bag(args.healthy, settings, config=args.config, warn=warn)
    return reference.twin_baseline(truth, settings, config=args.config)


def run(args):
    from loco_vib.bag import BagError
    from loco_vib.monitor import ConfigCatalogueError, json_safe
    from loco_vib.score import REFERENCE_MAPPING, MappingError, TruthError, VerdictError, format_table, \
        load_mapping, read_truth, read_verdicts, score
    from loco_vib.score.reference import reference_settings, reference_verdicts
    if not args.reference and (args.baseline or args.healthy):
        raise CommandError('--baseline/--healthy: only with --reference')
    for option in MONITOR_LIMITS:
        if not args.reference and getattr(args, option.dest):
            raise CommandError(f'{option.flag}: only with --reference (another pipeline\'s limits are its own)')
    if args.reference and args.verdicts:
        raise CommandError('--reference runs the monitor over TRUTH_BAG: no --verdicts bag with it')
    for name in ('truth', 'verdicts', 'healthy'):
        path = getattr(args, name)
        if path and not os.path.exists(path):
            raise CommandError(f'{path}: no such bag')
    settings = reference_settings(**monitor_limits_from_args(args)) if args.reference else None
    warnings = []

    def warn(text):                   # each bag is read more than once (truth, verdicts): say it once
        if text not in warnings:
            warnings.append(text)
    try:
        mapping = load_mapping(args.pipeline) if args.pipeline else REFERENCE_MAPPING
        truth = read_truth(args.truth, warn=warn)
        if args.reference:
            try:
                verdicts = reference_verdicts(truth, _baselines(args, truth, settings, warn), settings,
                                              config=args.config, warn=warn)
            except ConfigCatalogueError as exc:
                raise CommandError(f'--config {exc}') from None
            except ValueError as exc:          # no acceleration topics, a config the twin cannot load
                raise CommandError(str(exc)) from None
        else:
            verdicts = read_verdicts(args.verdicts or args.truth, mapping, truth, warn=warn)
    except (BagError, TruthError, VerdictError, MappingError) as exc:
        raise CommandError(str(exc)) from None
    doc = score(truth, verdicts, pipeline='reference monitor core' if args.reference else mapping.status_name)
    doc['warnings'] = warnings
    if args.json:
        print(json.dumps(json_safe(doc), indent=1))
    else:
        print(format_table(doc))
        for w in warnings:         # stderr, as analyze does: the table on stdout stays clean to pipe
            print(f'warning: {w}', file=sys.stderr)
    if args.plot:
        from loco_vib.outputs import for_option
        from loco_vib.plots_score import save_figure, score_timeline_figure
        with for_option('--plot'):
            save_figure(score_timeline_figure(truth, verdicts), args.plot)
        if not args.json:
            print(f'\nplot: {args.plot}')
    return 0
