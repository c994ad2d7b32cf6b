"""`loco-vib record --out DIR [--topics T ...] [--duration S]`: run the recorder node (rosbag2 MCAP bag)."""
from loco_vib.cli import CommandError

HELP = 'Record topics into a rosbag2 MCAP bag directory (runs the loco_vib_recorder node)'


def register(parser):
    parser.add_argument('--out', required=True, metavar='DIR', help='bag directory to create (must not exist)')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='topics to record (default: the topics and types of the loco_vib simulator and monitor, '
                             '/diagnostics, /clock, /parameter_events)')
    parser.add_argument('--duration', type=float, metavar='S', help='stop S seconds after the first message arrives (default: until Ctrl-C)')
    parser.add_argument('--split-size', type=int, metavar='BYTES', help='start a new file after BYTES bytes')
    parser.add_argument('--split-duration', type=float, metavar='S', help='start a new file after S seconds')
    parser.add_argument('--max-size', type=int, metavar='BYTES', help='stop once the bag holds BYTES bytes')
    parser.add_argument('--max-rate', type=float, metavar='HZ', help='per-topic rate limit (excess is dropped)')
    parser.add_argument('--min-free', type=int, metavar='BYTES',
                        help='stop (bag finished) below BYTES of free disk space (default 256 MiB)')
    parser.epilog = 'ROS arguments follow --ros-args (e.g. -p queue_depth:=5000).'


def run(args):
    from rclpy.parameter import Parameter

    from loco_vib.ros.params import check_flag
    from loco_vib.ros.recorder_node import RECORDER_SPECS, run as run_recorder
    spec = {s.name: s for s in RECORDER_SPECS}
    # a flag given means "on": 0 is refused where the parameter's 0 means off
    for flag, name, value in (('--duration', 'duration_s', args.duration),
                              ('--split-size', 'split_max_bytes', args.split_size),
                              ('--split-duration', 'split_max_duration_s', args.split_duration),
                              ('--max-size', 'max_bag_bytes', args.max_size),
                              ('--max-rate', 'max_rate_hz', args.max_rate),
                              ('--min-free', 'min_free_bytes', args.min_free)):
        if value is not None:
            check_flag(flag, spec[name], value, lo_open=name != 'min_free_bytes', error=CommandError)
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
