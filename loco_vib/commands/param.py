"""`loco-vib param get|set|list|describe NODE [NAME [VALUE]]`: parameters of a running node."""
import os
import sys

from loco_vib.cli import CommandError

HELP = 'Get, set, list or describe the parameters of a running ROS 2 node (like `ros2 param`)'

VERBS = ('get', 'set', 'list', 'describe')


def register(parser):
    parser.add_argument('verb', choices=VERBS, help='what to do')
    parser.add_argument('node', help='node name, e.g. /loco_vib_simulator or /axle1/loco_vib_simulator')
    parser.add_argument('name', nargs='?', help='parameter name (get/describe: all when omitted)')
    parser.add_argument('value', nargs='?', help='new value for set, parsed as YAML (3000, 2.5, true, german_low)')
    parser.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the node (default 5)')


def run(args):
    if args.verb == 'set' and (args.name is None or args.value is None):
        raise CommandError('set needs NODE NAME VALUE')
    if args.verb == 'list' and args.name is not None:
        raise CommandError('list takes only NODE')
    from loco_vib.config.limits import number_in_range
    number_in_range('--timeout', args.timeout, lo=0, lo_open=True, unit='s', error=CommandError)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from loco_vib.ros.node_main import RosArgumentsError, init_rclpy
    from loco_vib.ros.param_client import (ParamClient, ParamClientError, format_descriptor, format_value,
                                           parse_value)
    try:
        init_rclpy(['loco-vib', *args.ros_args])
    except RosArgumentsError as exc:
        raise CommandError(str(exc)) from None
    try:
        node = rclpy.create_node(f'loco_vib_param_{os.getpid()}')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        client = ParamClient(node, args.node, executor=executor, timeout_s=args.timeout)
        if not client.wait():
            raise CommandError(f'node {client.remote_node}: no parameter services found within {args.timeout:g} s '
                               f'(is it running, on ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}?)')
        try:
            return _do(client, args, parse_value, format_value, format_descriptor)
        except ParamClientError as exc:
            raise CommandError(str(exc)) from exc
        finally:
            node.destroy_node()
    finally:
        if rclpy.ok():
            rclpy.shutdown()


def _do(client, args, parse_value, format_value, format_descriptor):
    if args.verb == 'list':
        for name in client.list():
            print(name)
        return 0
    if args.verb == 'get':
        names = [args.name] if args.name else client.list()
        values = client.get(names)
        missing = [n for n, v in values.items() if v is None]
        for n in names:
            if values[n] is not None:
                print(f'{n}: {format_value(values[n])}' if not args.name else format_value(values[n]))
        if missing:
            print(f'parameter not declared on {client.remote_node}: {", ".join(missing)}', file=sys.stderr)
            return 1
        return 0
    if args.verb == 'describe':
        names = [args.name] if args.name else client.list()
        types = client.types(names)
        missing = [n for n in names if not types.get(n)]
        if missing:
            print(f'parameter not declared on {client.remote_node}: {", ".join(missing)}', file=sys.stderr)
            return 1
        print('\n'.join(format_descriptor(d) for d in client.describe(names)))
        return 0
    # set
    if not client.types([args.name]).get(args.name):
        print(f'parameter not declared on {client.remote_node}: {args.name}', file=sys.stderr)
        return 1
    (name, ok, reason), = client.set({args.name: parse_value(args.value)})
    if ok:
        print(f'Set parameter successful: {name} = {args.value}')
        return 0
    print(f'Setting parameter failed: {reason}', file=sys.stderr)
    return 1
