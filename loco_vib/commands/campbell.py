"""`loco-vib campbell --config F --speeds A:B:N [--plot out.png] [--json]`: Campbell diagram."""
import json

import numpy as np

from loco_vib.cli import CommandError
from loco_vib.config.limits import CAMPBELL_SPEEDS, MODE_COUNT
from loco_vib.commands.modal import add_config_argument, check_speed, load_model

HELP = 'Campbell diagram: tracked natural frequencies vs motor speed, 1x and mesh lines, critical speeds'


def parse_speeds(text):
    """'A:B:N' → N motor speeds from A to B rad/s inclusive."""
    parts = text.split(':')
    try:
        if len(parts) != 3:
            raise ValueError
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise CommandError(f'--speeds: expected A:B:N (rad/s, rad/s, count), e.g. 0:400:21, got {text!r}') from None
    check_speed(a, '--speeds A', note=' (first motor speed)')
    check_speed(b, '--speeds B', lo=a, lo_open=True, note=' (above A)')
    CAMPBELL_SPEEDS.check('--speeds N', n)
    return np.linspace(a, b, n)


def _finite_list(values):
    return [None if not np.isfinite(v) else float(v) for v in values]


def register(parser):
    add_config_argument(parser)
    parser.add_argument('--speeds', required=True, help='motor speeds A:B:N in rad/s (N points, A to B inclusive)')
    parser.add_argument('--count', type=int, default=10, help='number of modes to track (default 10)')
    parser.add_argument('--family', choices=('all', 'rotor', 'suspension'), default='all',
                        help='track only rotor or suspension modes (default all)')
    parser.add_argument('--plot', metavar='OUT.png', help='write the diagram as a PNG')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')


def diagram_record(cd):
    return {
        'speeds_rad_s': [float(s) for s in cd.speeds_rad_s],
        'modes': [{'frequencies_hz': _finite_list(ln.frequencies_hz), 'damping_ratios': _finite_list(ln.damping_ratios),
                   'kind': ln.kind, 'family': ln.family, 'whirl': ln.whirl} for ln in cd.lines],
        'excitations': [{'name': ex.name, 'order': ex.order, 'frequencies_hz': _finite_list(ex.frequencies_hz)}
                        for ex in cd.excitations],
        'crossings': [{'mode': c.line, 'excitation': c.excitation, 'speed_rad_s': c.speed_rad_s,
                       'speed_rpm': c.speed_rpm, 'frequency_hz': c.frequency_hz} for c in cd.crossings],
    }


def run(args):
    speeds = parse_speeds(args.speeds)
    MODE_COUNT.check('--count', args.count)
    from loco_vib.analysis.campbell import campbell_diagram
    model, op = load_model(args.config)
    cd = campbell_diagram(model, speeds, count=args.count, operating_point=op,
                          family=None if args.family == 'all' else args.family)
    if args.plot:
        from loco_vib.plots import campbell_figure, save_figure
        from loco_vib.outputs import for_option
        with for_option('--plot'):
            save_figure(campbell_figure(cd), args.plot)
    if args.json:
        print(json.dumps(diagram_record(cd), indent=2))
        return 0
    print(f'{len(cd.lines)} tracked modes over {len(speeds)} motor speeds {speeds[0]:g}..{speeds[-1]:g} rad/s')
    print(f'{"#":>3} {"kind":<10} {"family":<10} ' + ' '.join(f'{s:>8.0f}' for s in speeds[[0, len(speeds) // 2, -1]])
          + '   (Hz at rad/s)')
    for i, ln in enumerate(cd.lines):
        f = ln.frequencies_hz[[0, len(speeds) // 2, -1]]
        print(f'{i:>3} {ln.kind:<10} {ln.family:<10} ' + ' '.join(f'{v:8.1f}' for v in f))
    print('excitation lines: ' + ', '.join(f'{ex.name} ({ex.order:g}/rev of the motor)' for ex in cd.excitations))
    if cd.crossings:
        print('critical speeds (tracked mode meets an excitation line):')
        for c in cd.crossings:
            print(f'  mode {c.line:>2} x {c.excitation:<18} at {c.speed_rad_s:8.1f} rad/s ({c.speed_rpm:6.0f} rpm), '
                  f'{c.frequency_hz:8.1f} Hz')
    else:
        print('no critical speeds in this range')
    if args.plot:
        print(f'wrote {args.plot}')
    return 0
