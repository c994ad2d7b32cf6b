"""`loco-vib replay BAG [--rate R] [--loop] [--start-offset S] [--topics T ...] [--clock]`: run the replay node."""
from loco_vib.cli import CommandError

HELP = 'Play a rosbag2 MCAP bag (directory or .mcap) with its original timing (runs loco_vib_replay)'


def register(parser):
    parser.add_argument('bag', help='bag directory (with or without metadata.yaml) or .mcap file')
    parser.add_argument('--rate', type=float, default=1.0, metavar='R', help='speed factor (default 1.0)')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the bag')
    parser.add_argument('--topics', nargs='+', metavar='T', help='topics to play (default: all)')
    parser.add_argument('--clock', nargs='?', const=100.0, type=float, metavar='HZ',
                        help='publish /clock from the bag time (at HZ, default 100 Hz)')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S seconds for a subscriber on every topic before starting')
    parser.epilog = 'ROS arguments follow --ros-args, e.g. `--ros-args -r /loco_vib/accel/wheel_left:=/in`.'


def run(args):
    from rclpy.parameter import Parameter

    from loco_vib.ros.params import check_flag
    from loco_vib.ros.replay_node import REPLAY_SPECS, run as run_replay
    spec = {s.name: s for s in REPLAY_SPECS}
    for flag, name, value in (('--rate', 'rate', args.rate), ('--start-offset', 'start_offset_s', args.start_offset),
                              ('--wait-for-subscribers', 'wait_for_subscribers_s', args.wait_for_subscribers),
                              ('--clock', 'clock_rate_hz', args.clock)):
        if value is not None:
            check_flag(flag, spec[name], value, error=CommandError)
    overrides = [Parameter('bag', value=args.bag), Parameter('rate', value=float(args.rate)),
                 Parameter('loop', value=bool(args.loop)), Parameter('start_offset_s', value=float(args.start_offset)),
                 Parameter('wait_for_subscribers_s', value=float(args.wait_for_subscribers))]
    if args.topics:
        overrides.append(Parameter('topics', value=list(args.topics)))
    if args.clock is not None:
        overrides += [Parameter('publish_clock', value=True), Parameter('clock_rate_hz', value=float(args.clock))]
    return run_replay(['loco-vib-replay', *args.ros_args], parameter_overrides=overrides, prog='loco-vib replay')
