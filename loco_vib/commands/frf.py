"""`loco-vib frf --config F --speed RAD_S --input POINT:DOF --output POINT:DOF [--plot out.png]`."""
import json

import numpy as np

from loco_vib.cli import CommandError
from loco_vib.config.limits import FRF_POINTS, number_in_range
from loco_vib.commands.modal import add_config_argument, check_speed, load_model

HELP = 'Frequency response between two DOFs: modal superposition checked against a direct solve'


def register(parser):
    add_config_argument(parser)
    parser.add_argument('--speed', type=float, required=True, help='motor shaft speed, rad/s')
    parser.add_argument('--input', required=True, metavar='POINT:DOF',
                        help='force input, e.g. wheel_left:z (DOF: x|y|z|axial|lateral|vertical|rx|ry|rz|torsion)')
    parser.add_argument('--output', required=True, metavar='POINT:DOF', help='response, e.g. bearing_left:z')
    parser.add_argument('--fmin', type=float, default=1.0, help='lowest frequency, Hz (default 1)')
    parser.add_argument('--fmax', type=float, default=2000.0, help='highest frequency, Hz (default 2000)')
    parser.add_argument('--points', type=int, default=800, help='number of frequencies (default 800)')
    parser.add_argument('--modes', type=int, default=None,
                        help='truncate the modal sum to the N lowest modes (default: all modes)')
    parser.add_argument('--accelerance', action='store_true', help='report m/s²/N instead of receptance m/N')
    parser.add_argument('--plot', metavar='OUT.png', help='write magnitude/phase (both methods) as a PNG')
    parser.add_argument('--json', action='store_true', help='print JSON (frequencies, magnitudes, phases)')


def _peaks(f, mag, count=5):
    """Local maxima of |H| (index list), strongest first."""
    idx = [k for k in range(1, len(mag) - 1) if mag[k] > mag[k - 1] and mag[k] >= mag[k + 1]]
    return sorted(idx, key=lambda k: -mag[k])[:count]


def run(args):
    check_speed(args.speed)
    number_in_range('--fmin', args.fmin, lo=0, lo_open=True, unit='Hz', error=CommandError)
    number_in_range('--fmax', args.fmax, lo=args.fmin, lo_open=True, unit='Hz', note=' (above --fmin)',
                    error=CommandError)
    FRF_POINTS.check('--points', args.points)
    if args.modes is not None and args.modes < 1:
        raise CommandError(f'--modes: must be >= 1, got {args.modes}')
    from loco_vib.analysis.frf import compute_frf, parse_point
    for name in ('input', 'output'):
        try:
            parse_point(getattr(args, name))
        except ValueError as exc:
            raise CommandError(f'--{name}: {exc}') from None
    model, op = load_model(args.config)
    f = np.linspace(args.fmin, args.fmax, args.points)
    try:
        r = compute_frf(model, args.speed, args.input, args.output, f, operating_point=op, modes=args.modes,
                        accelerance=args.accelerance)
    except KeyError as exc:
        raise CommandError(str(exc.args[0]) if exc.args else str(exc)) from None
    if args.plot:
        from loco_vib.plots import frf_figure, save_figure
        from loco_vib.outputs import for_option
        with for_option('--plot'):
            save_figure(frf_figure(r), args.plot)
    diff = r.max_relative_difference()
    if args.json:
        print(json.dumps({'speed_rad_s': args.speed, 'input': r.input_label, 'output': r.output_label,
                          'units': r.units, 'modes': args.modes, 'frequencies_hz': f.tolist(),
                          'modal': {'magnitude': np.abs(r.modal).tolist(), 'phase_deg': np.degrees(np.angle(r.modal)).tolist()},
                          'direct': {'magnitude': np.abs(r.direct).tolist(), 'phase_deg': np.degrees(np.angle(r.direct)).tolist()},
                          'max_relative_difference': diff}))
        return 0
    mag = np.abs(r.direct)
    print(f'FRF {r.output_label} / {r.input_label} at motor speed {args.speed:g} rad/s, '
          f'{args.fmin:g}..{args.fmax:g} Hz, {args.points} points, {r.units}')
    print(f'modal superposition ({"all modes" if args.modes is None else f"{args.modes} modes"}) vs direct solve: '
          f'max relative difference {diff:.2e}')
    print(f'{"peak f (Hz)":>12} {"|H| direct":>12} {"|H| modal":>12} {"phase (deg)":>12}')
    for k in _peaks(f, mag):
        print(f'{f[k]:12.1f} {mag[k]:12.4e} {abs(r.modal[k]):12.4e} {np.degrees(np.angle(r.direct[k])):12.1f}')
    if args.plot:
        print(f'wrote {args.plot}')
    return 0
