"""`loco-vib` command line: a thin dispatcher to the modules in ``loco_vib.commands``.

Each subcommand module defines ``HELP`` (one line), ``register(parser)`` and ``run(args) -> int``.
Modules are imported only when their command runs, so `loco-vib modal` never loads ROS.
"""
import argparse
import importlib
import sys

COMMANDS = {
    'modal': 'loco_vib.commands.modal',
    'campbell': 'loco_vib.commands.campbell',
    'frf': 'loco_vib.commands.frf',
    'simulate': 'loco_vib.commands.simulate',
    'analyze': 'loco_vib.commands.analyze',
    'score': 'loco_vib.commands.score',
    'sim': 'loco_vib.commands.sim',
    'monitor': 'loco_vib.commands.monitor',
    'record': 'loco_vib.commands.record',
    'replay': 'loco_vib.commands.replay',
    'bag': 'loco_vib.commands.bag',
    'param': 'loco_vib.commands.param',
    'diag': 'loco_vib.commands.diag',
    'demo': 'loco_vib.commands.demo',
    'dataset': 'loco_vib.commands.dataset',
    'export': 'loco_vib.commands.export',
}


from loco_vib.config.limits import LimitError  # noqa: E402 - ROS-free and light
from loco_vib.outputs import OutputError  # noqa: E402 - ROS-free and light


class CommandError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


def _load(name):
    try:
        return importlib.import_module(COMMANDS[name])
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith('loco_vib.commands'):
            return None
        raise


def build_parser(only=None):
    parser = argparse.ArgumentParser(prog='loco-vib', description='Locomotive transmission vibration toolkit.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name in COMMANDS:
        if only is not None and name != only:
            continue
        module = _load(name)
        if module is None:
            continue
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.register(p)
        p.set_defaults(_module=module)
    return parser


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    # Only the chosen subcommand's module is imported (ROS-free commands stay ROS-free).
    only = argv[0] if argv and argv[0] in COMMANDS else None
    parser = build_parser(only)
    if '--ros-args' in argv:  # ROS arguments belong to rclpy: keep them away from argparse
        i = argv.index('--ros-args')
        args = parser.parse_args(argv[:i])
        args.ros_args = argv[i:]
    else:
        args = parser.parse_args(argv)
        args.ros_args = []
    if not getattr(args, '_module', None):
        parser.print_help()
        return 2
    try:
        return int(args._module.run(args) or 0)
    except CommandError as exc:
        print(f'loco-vib {args.command}: {exc}', file=sys.stderr)
        return 2
    except LimitError as exc:            # a size option out of its range (loco_vib.config.limits)
        print(f'loco-vib {args.command}: {exc}', file=sys.stderr)
        return 2
    except OutputError as exc:           # an output path that cannot be written (loco_vib.outputs)
        print(f'loco-vib {args.command}: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:              # output piped into `head` and closed: not an error
        sys.stderr.close()
        return 0


if __name__ == '__main__':
    # run through the imported module, so CommandError raised by the subcommands (which import
    # loco_vib.cli) is the class caught in main(), not a second copy living in __main__
    from loco_vib.cli import main as _main
    sys.exit(_main())
