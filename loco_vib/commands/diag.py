"""`loco-vib diag [--name SUBSTR] [--keys K,K] [--count N] [--duration S]`: watch /diagnostics.

What `ros2 topic echo /diagnostics` shows on a full install, one line per status: level, name,
message, and the chosen key values (all of them with --all-keys).
"""
import os
import time

from loco_vib.cli import CommandError

HELP = 'Print the /diagnostics statuses of the running nodes (level, name, message, key values)'

DEFAULT_KEYS = ('achieved_real_time_factor', 'overruns', 'cpu_percent_one_core', 'publish_jitter_p95_ms',
                'sim_time_s', 'window_end_s', 'speed_rpm', 'torque_nm')


def register(parser):
    parser.add_argument('--name', default='',
                        help='only statuses whose name or hardware id (a simulator\'s full name, e.g. '
                             '/axle1/loco_vib_simulator; a monitor\'s point in its namespace, /axle1/bearing_left) '
                             'contains this text')
    parser.add_argument('--keys', default=','.join(DEFAULT_KEYS),
                        help='comma-separated value keys to show when present (default: a few of the '
                             'simulator and monitor figures)')
    parser.add_argument('--all-keys', action='store_true', help='show every key/value of each status')
    parser.add_argument('--count', type=int, default=0, help='stop after this many statuses (0 = no limit)')
    parser.add_argument('--duration', type=float, default=0.0, help='stop after this many seconds (0 = no limit)')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='give up when no /diagnostics message arrives within this many seconds (default 10)')


def format_status(status, keys, all_keys=False):
    """One line: LEVEL name: message [k=v ...] [hardware id, when it is not just /name]."""
    # imported here: the ROS message types and rosbags' typestore, which `loco-vib --help` (it imports
    # every command) need not load
    from loco_vib.ros.messages import diagnostic_level, diagnostic_values
    from loco_vib.topics.cdr import DIAGNOSTIC_LEVELS
    level = DIAGNOSTIC_LEVELS.get(diagnostic_level(status), str(status.level))
    values = diagnostic_values(status)
    shown = values if all_keys else {k: values[k] for k in keys if k in values}
    tail = '  ' + ' '.join(f'{k}={v}' for k, v in shown.items()) if shown else ''
    hw = status.hardware_id
    if hw and hw != '/' + status.name.split(':')[0]:
        tail += f'  [{hw}]'
    return f'{level:5s} {status.name}: {status.message}{tail}'


def run(args):
    from loco_vib.config.limits import number_in_range
    for name, unit in (('count', ''), ('duration', 's'), ('timeout', 's')):
        number_in_range(f'--{name}', getattr(args, name), lo=0, unit=unit, note=' (0 = no limit)', error=CommandError)
    keys = [k for k in args.keys.split(',') if k]

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from loco_vib.ros.node_main import signal_stopped_context

    printed = 0
    # SIGINT and SIGTERM end the watch like --count does (rclpy's own handlers made SIGTERM a traceback)
    with signal_stopped_context(['loco-vib', *args.ros_args], prog='loco-vib diag') as (context, stop):
        node = rclpy.create_node(f'loco_vib_diag_{os.getpid()}', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        start = last = time.monotonic()      # last: when a status of the chosen --name last came

        def on_diag(msg):
            nonlocal printed, last
            for st in msg.status:
                if args.name in st.name or args.name in st.hardware_id:
                    last = time.monotonic()
                    if not args.count or printed < args.count:
                        print(format_status(st, keys, args.all_keys), flush=True)
                        printed += 1

        # reliable, as the nodes publish it; a best-effort publisher would not match, none here does
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag,
                                 QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))

        def done():
            now = time.monotonic()
            return (args.count and printed >= args.count) or (args.duration and now - start >= args.duration) \
                or (args.timeout and now - last > args.timeout)

        try:
            while not stop.is_set() and context.ok() and not done():
                executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        node.destroy_node()
    if printed == 0 and args.timeout and not stop.is_set() and time.monotonic() - last > args.timeout:
        what = f' status matching {args.name!r}' if args.name else ''
        raise CommandError(f'no /diagnostics{what} within {args.timeout:g} s (is a node running, on '
                           f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}?)')
    return 0
