"""`loco-vib modal --config F --speed RAD_S [--count N] [--json]`: damped modes at a motor speed."""
import json
import math

from loco_vib.cli import CommandError
from loco_vib.config.limits import number_in_range

HELP = 'Natural frequencies, damping, mode kind and whirl of the linearised transmission at a motor speed'


def add_config_argument(parser):
    parser.add_argument('--config', default=None,
                        help='machine YAML file (default: config/crh_default.yaml)')


def load_model(config_path):
    """(model, operating point) of a config file; user errors become CommandError (one line)."""
    from loco_vib.config import ConfigError, default_config_path, load_config
    from loco_vib.model.assembly import build_model
    from loco_vib.model.static import StaticConvergenceError, solve_static
    try:
        path = config_path if config_path is not None else default_config_path()
        model = build_model(load_config(path))
        op = solve_static(model)
    except (ConfigError, StaticConvergenceError) as exc:
        raise CommandError(str(exc)) from None
    return model, op


def max_analysis_speed():
    """Top motor speed of a linear analysis, rad/s: twice the top of the simulator's ``speed_rpm``
    range (4500 rpm: 942.5 rad/s), room for overspeed and a Campbell diagram's margin, so that a
    typo (``--speed 1e9``) is refused instead of solved."""
    from loco_vib.sim.settings import SPECS_BY_NAME
    return 2.0 * SPECS_BY_NAME['speed_rpm'].max * 2.0 * math.pi / 60.0


def check_speed(value, name='--speed', lo=0.0, lo_open=False, note=' (motor shaft speed)'):
    """A motor speed option (rad/s): finite, >= ``lo`` (> with ``lo_open``) and at most
    max_analysis_speed(), else a CommandError naming ``name``."""
    return number_in_range(name, value, lo=lo, hi=max_analysis_speed(), lo_open=lo_open, unit='rad/s',
                           note=note, error=CommandError)


def register(parser):
    add_config_argument(parser)
    parser.add_argument('--speed', type=float, required=True, help='motor shaft speed, rad/s')
    parser.add_argument('--count', type=int, default=10, help='number of modes to report (default 10)')
    parser.add_argument('--family', choices=('all', 'rotor', 'suspension'), default='all',
                        help='only modes whose strain energy sits in the transmission (rotor) or in the '
                             'wheel-rail contacts and primary suspension (suspension); default all')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')


def mode_record(mode):
    return {'frequency_hz': mode.frequency_hz, 'damping_ratio': mode.damping_ratio, 'kind': mode.kind,
            'whirl': mode.whirl, 'family': mode.family,
            'strain_energy': {k: round(v, 6) for k, v in (mode.strain_energy or {}).items()}}


def run(args):
    check_speed(args.speed)
    from loco_vib.config.limits import MODE_COUNT
    MODE_COUNT.check('--count', args.count)
    from loco_vib.analysis.modal import modal_analysis
    model, op = load_model(args.config)
    family = None if args.family == 'all' else args.family
    modes = modal_analysis(model, args.speed, count=args.count, operating_point=op, family=family)
    modes.sort(key=lambda m: m.frequency_hz)
    if args.json:
        print(json.dumps({'speed_rad_s': args.speed, 'modes': [mode_record(m) for m in modes]}, indent=2))
        return 0
    print(f'motor speed {args.speed:g} rad/s ({args.speed * 60 / (2 * math.pi):.0f} rpm), '
          f'{len(modes)} modes (rigid-body modes < 0.5 Hz left out)')
    print(f'{"#":>3} {"f (Hz)":>9} {"zeta":>7}  {"kind":<10} {"whirl":<9} {"family":<10} strain energy')
    for i, m in enumerate(modes, 1):
        se = ', '.join(f'{k} {v:.0%}' for k, v in sorted((m.strain_energy or {}).items(), key=lambda kv: -kv[1])
                       if v >= 0.05)
        print(f'{i:>3} {m.frequency_hz:9.2f} {m.damping_ratio:7.4f}  {m.kind:<10} {m.whirl:<9} {m.family:<10} {se}')
    return 0
