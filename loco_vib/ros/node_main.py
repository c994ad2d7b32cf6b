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
def signal_stopped_context(argv, default=False):
    """An rclpy Context initialised from ``argv`` whose SIGINT/SIGTERM only set an Event.

    Yields (context, stop_event): the caller finishes its work first (e.g. closes its bag) when the
    event is set. On exit the previous signal handlers come back and the context is shut down.
    ``default``: initialise rclpy's default context (for nodes built without a ``context=``) instead
    of a new one.

    Why not rclpy's own handlers: they chain to Python's SIGINT handler, whose KeyboardInterrupt can
    land inside rclpy's C conversion of a message being taken; take_message then raises
    ``RuntimeError: Unable to convert call argument '0' to Python object`` instead, which is not a
    KeyboardInterrupt, and the node dies with a traceback and exit code 1 on an ordinary stop
    (about one SIGINT in 30 while messages stream in). They also shut the context down from their
    own thread while a callback may be publishing.
    """
    stop = threading.Event()
    context = rclpy.get_default_context() if default else rclpy.Context()
    rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield context, stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if context.ok():
            rclpy.shutdown(context=context)


def spin_until_stopped(executor, context, stop, period_s=0.1):
    """Spin ``executor`` until ``stop`` is set or ``context`` is shut down (e.g. by a node's fatal
    error); ``period_s`` (s) bounds how long a stop request waits for the next loop turn."""
    try:
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=period_s)
    except ExternalShutdownException:
        pass


def spin_until_shutdown(argv, prog, node_class):
    """Main of a node that runs until SIGINT/SIGTERM or a shutdown: rclpy from ``argv`` (so --ros-args
    work), the node built by ``node_class()`` (exit 2 after a one-line error for bad start-up input),
    its ``start()`` if it has one, spinning, then its ``stop()`` if any and destruction.

    Returns the exit code: 1 when the node recorded a ``fatal_error`` (printed), else 0.
    """
    with signal_stopped_context(argv, default=True) as (context, stop):
        node = construct_node(prog, node_class)
        if node is None:
            return 2
        try:
            if hasattr(node, 'start'):
                node.start()
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            spin_until_stopped(executor, context, stop)
        finally:
            if hasattr(node, 'stop'):
                node.stop()
            node.destroy_node()
        if getattr(node, 'fatal_error', None):
            print(f'{prog}: stopped after an internal error in {node.fatal_error}', file=sys.stderr)
            return 1
        return 0
