"""`loco-vib record --out DIR [--topics T ...] [--duration S]`: run the recorder node (rosbag2 MCAP bag)."""
from loco_vib.cli import CommandError

HELP = 'Record topics into a rosbag2 MCAP bag directory (runs the loco_vib_recorder node)'


def register(parser):
    parser.add_argument('--out', required=True, metavar='DIR', help='bag directory to create (must not exist)')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='topics to record (default: the topics and types of the loco_vib simulator and monitor, '
                             '/diagnostics, /clock, /parameter_events)')
    parser.add_argument('--duration', type=float, metavar='S', help='stop after S seconds (default: until Ctrl-C)')
    parser.add_argument('--split-size', type=int, metavar='BYTES', help='start a new file after BYTES bytes')
    parser.add_argument('--split-duration', type=float, metavar='S', help='start a new file after S seconds')
    parser.add_argument('--max-size', type=int, metavar='BYTES', help='stop once the bag holds BYTES bytes')
    parser.add_argument('--max-rate', type=float, metavar='HZ', help='per-topic rate limit (excess is dropped)')
    parser.add_argument('--min-free', type=int, metavar='BYTES',
                        help='stop (bag finished) below BYTES of free disk space (default 256 MiB)')
    parser.epilog = 'ROS arguments follow --ros-args (e.g. -p queue_depth:=5000).'


def run(args):
    if args.min_free is not None and args.min_free < 0:
        raise CommandError(f'--min-free must be >= 0 bytes, got {args.min_free}')
    for name, value, unit in (('--duration', args.duration, 's'), ('--split-size', args.split_size, 'bytes'),
                              ('--split-duration', args.split_duration, 's'), ('--max-size', args.max_size, 'bytes'),
                              ('--max-rate', args.max_rate, 'Hz')):
        if value is not None and not value > 0:
            raise CommandError(f'{name} must be > 0 {unit}, got {value:g}')
    from rclpy.parameter import Parameter

    from loco_vib.ros.recorder_node import run as run_recorder
    overrides = [Parameter('output', value=args.out)]
    if args.topics:
        overrides.append(Parameter('topics', value=list(args.topics)))
    if args.duration:
        overrides.append(Parameter('duration_s', value=float(args.duration)))
    if args.split_size:
        overrides.append(Parameter('split_max_bytes', value=int(args.split_size)))
    if args.split_duration:
        overrides.append(Parameter('split_max_duration_s', value=float(args.split_duration)))
    for name, value in (('max_bag_bytes', args.max_size), ('max_rate_hz', args.max_rate),
                        ('min_free_bytes', args.min_free)):
        if value is not None:
            overrides.append(Parameter(name, value=value))
    return run_recorder(['loco-vib-record', *args.ros_args], parameter_overrides=overrides, prog='loco-vib record')
