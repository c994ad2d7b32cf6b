"""`loco-vib dataset SPEC.yaml --out DIR [--workers N | --scheduler tcp://HOST:PORT]`: a labelled sweep on Dask."""
from loco_vib.cli import CommandError

HELP = 'run a sweep of simulations (one Dask task per run) into DIR/runs/<id>/ with DIR/manifest.csv'


def register(p):
    p.add_argument('spec', help='dataset SPEC YAML: base settings, sweep axes, seeds (see README)')
    p.add_argument('--out', required=True, help='dataset directory (created; re-running resumes it)')
    where = p.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=2,
                       help='worker processes of the local Dask cluster, one thread each (default 2)')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='run on an existing Dask cluster (DIR must be on a filesystem its workers share)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')


def run(args):
    from loco_vib.dataset.spec import SpecError, load_spec
    from loco_vib.dataset.sweep import SweepError, run_sweep
    if args.workers < 1:
        raise CommandError(f'--workers: must be >= 1, got {args.workers}')
    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        raise CommandError(f'{args.spec}: {exc}') from None
    from loco_vib.outputs import for_option
    try:
        with for_option('--out'):
            result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                               progress=not args.quiet)
    except SweepError as exc:
        raise CommandError(str(exc)) from None
    print(f'{args.out}: {result["total"]} runs: {result["skipped"]} already done, {result["done"]} ran, '
          f'{result["failed"]} failed (manifest: {args.out}/manifest.csv)')
    return 1 if result['failed'] else 0
