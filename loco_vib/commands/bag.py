"""`loco-vib bag info BAG` and `loco-vib bag repair BAG`: inspect and fix rosbag2 MCAP bags."""
import sys

from loco_vib.cli import CommandError

HELP = 'Inspect (info) or repair a rosbag2 MCAP bag (directory or .mcap file)'


def register(parser):
    sub = parser.add_subparsers(dest='bag_command', metavar='ACTION')
    sub.required = True
    p = sub.add_parser('info', help='topics, types, counts, duration and QoS of a bag')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--no-check', action='store_true',
                   help='report the counts the index claims without reading the chunks (CRCs not checked)')
    p = sub.add_parser('repair', help='rewrite a killed/truncated bag with summary, statistics and metadata.yaml')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--no-backup', action='store_true', help='do not keep the damaged files as <file>.orig')
    p.add_argument('--force', action='store_true', help='rewrite every file, even those that look complete')


def describe_qos(profiles):
    """Short human text such as 'reliable/volatile keep_last(10)' ('none recorded' if no profiles)."""
    texts = [f'{p["reliability"]}/{p["durability"]} {p["history"]}'
             + (f'({p["depth"]})' if p['history'] == 'keep_last' else '') for p in profiles]
    return (', '.join(sorted(set(texts))) + (f' x{len(texts)}' if len(texts) > 1 else '')) if texts else 'none recorded'


def _fmt_time(ns):
    return f'{ns / 1e9:.3f} s'


def run(args):
    from loco_vib.bag import BagError, open_bag, repair_bag

    def warn(msg):
        print(f'warning: {msg}', file=sys.stderr)

    try:
        if args.bag_command == 'info':
            with open_bag(args.bag, warn=warn) as bag:
                indexed = bag.message_count
                if not args.no_check:
                    bag.verify()  # every chunk decompressed and CRC-checked: count what is readable
                print(f'Bag:        {bag.path}')
                print(f'Files:      {", ".join(f.path for f in bag.files)}'
                      + ('' if bag.complete else '  (incomplete: run `loco-vib bag repair`)'))
                if args.no_check:
                    print(f'Messages:   {indexed}  (as indexed; chunks not read, CRCs not checked)')
                elif bag.message_count != indexed:
                    print(f'Messages:   {bag.message_count}  readable of {indexed} indexed '
                          '(damaged chunks: run `loco-vib bag repair`)')
                else:
                    print(f'Messages:   {bag.message_count}  (every chunk read, CRCs checked)')
                print(f'Duration:   {_fmt_time(bag.duration_ns)}')
                print(f'Start:      {bag.start_time_ns / 1e9:.9f} s   End: {bag.end_time_ns / 1e9:.9f} s')
                print(f'Topics:     {len(bag.topics)}')
                width = max([len(t) for t in bag.topics] + [5])
                for name in sorted(bag.topics):
                    t = bag.topics[name]
                    print(f'  {name:<{width}}  {t.msg_type:<38} {t.message_count:>8}  {describe_qos(t.qos_profiles)}')
            return 0
        report = repair_bag(args.bag, keep_original=not args.no_backup, force=args.force, warn=warn)
    except BagError as exc:
        raise CommandError(str(exc)) from None
    for path in report['files_rewritten']:
        print(f'rewrote {path}: {report["messages_per_file"][path]} messages'
              + ('' if args.no_backup else f' (original kept as {path}.orig)'))
    for path in report['files_ok']:
        print(f'ok      {path}: {report["messages_per_file"][path]} messages')
    print(f'{report["message_count"]} readable messages in the bag')
    return 0
