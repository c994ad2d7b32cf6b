"""`loco-vib export BAG --window-s 1.0 --out FILE.npz|FILE.parquet`: labelled acceleration windows for ML."""
from loco_vib.cli import CommandError

HELP = 'cut a bag into fixed windows of accelerations with fault labels and shaft speeds (.npz or .parquet)'


def register(p):
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--window-s', type=float, default=1.0, help='window length, s (default 1.0)')
    p.add_argument('--hop-s', type=float, default=None, help='start-to-start spacing, s (default: the window)')
    p.add_argument('--out', required=True, help='FILE.npz or FILE.parquet (Parquet needs pyarrow)')


def run(args):
    import sys
    from loco_vib.bag import BagError
    from loco_vib.dataset.windows import ExportError, bag_windows, write_windows
    from loco_vib.outputs import for_option
    if not args.out.endswith(('.npz', '.parquet')):
        raise CommandError(f'--out {args.out}: must end in .npz or .parquet')
    try:
        windows = bag_windows(args.bag, args.window_s, args.hop_s,
                              warn=lambda text: print(f'warning: {text}', file=sys.stderr))
        with for_option('--out'):
            write_windows(windows, args.out)
    except (BagError, ExportError) as exc:
        raise CommandError(str(exc)) from None
    w, p, n, _ = windows['accel'].shape
    print(f'wrote {args.out}: {w} windows x {p} points x {n} samples '
          f'({float(windows["window_s"]):g} s at {float(windows["sample_rate_hz"]):g} Hz)')
    return 0
