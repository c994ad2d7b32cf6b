"""Start-up shared by the loco_vib nodes: one-line errors for bad start-up input, exit code 2."""
import contextlib
import signal
import sys
import threading

import rclpy
import rclpy.exceptions
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

PARAMETER_EXCEPTIONS = (rclpy.exceptions.InvalidParameterValueException,
                        rclpy.exceptions.InvalidParameterTypeException,
                        rclpy.exceptions.ParameterException)


class StartupError(Exception):
    """Bad configuration at start-up: reported as one line, exit code 2."""


def construct_node(prog, factory):
    """``factory()`` → node, or None after printing why (a refused parameter or a StartupError).

    The caller returns exit code 2 when None comes back.
    """
    try:
        return factory()
    except StartupError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
    except PARAMETER_EXCEPTIONS as exc:
        print(f'{prog}: refused parameter: {" ".join(str(exc).split())}', file=sys.stderr)
    return None


@contextlib.contextmanager
def signal_stopped_context(argv):
    """An rclpy Context initialised from ``argv`` whose SIGINT/SIGTERM only set an Event.

    Yields (context, stop_event): the caller finishes its work first (e.g. closes its bag) when the
    event is set. On exit the previous signal handlers come back and the context is shut down.
    """
    stop = threading.Event()
    context = rclpy.Context()
    rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield context, stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if context.ok():
            rclpy.shutdown(context=context)


def spin_until_shutdown(argv, prog, node_class):
    """Main of a node that runs until SIGINT or a shutdown: rclpy from ``argv`` (so --ros-args work),
    the node built by ``node_class()`` (exit 2 after a one-line error for bad start-up input), its
    ``start()`` if it has one, spinning, then its ``stop()`` if any and destruction.

    Returns the exit code: 1 when the node recorded a ``fatal_error`` (printed), else 0.
    """
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = construct_node(prog, node_class)
        if node is None:
            return 2
        if hasattr(node, 'start'):
            node.start()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        if getattr(node, 'fatal_error', None):
            print(f'{prog}: stopped after an internal error in {node.fatal_error}', file=sys.stderr)
            code = 1
    finally:
        if node is not None:
            if hasattr(node, 'stop'):
                node.stop()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
