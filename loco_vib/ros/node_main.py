"""Start-up shared by the loco_vib nodes: one-line errors for bad start-up input, exit code 2."""
import contextlib
import re
import signal
import sys
import threading

import rclpy
import rclpy.exceptions
import rclpy.logging
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

PARAMETER_EXCEPTIONS = (rclpy.exceptions.InvalidParameterValueException,
                        rclpy.exceptions.InvalidParameterTypeException,
                        rclpy.exceptions.ParameterException)


class StartupError(Exception):
    """Bad configuration at start-up: reported as one line, exit code 2."""


class RosArgumentsError(StartupError):
    """--ros-args that rcl refuses: a params file that does not open or parse, a bad remap rule."""


RCLError = _rclpy.RCLError      # what rcl's refusals raise (arguments, names)


def rcl_reason(exc):
    """rcl's refusal in one line, without its C source locations (``, at /project/src/...c:415``)."""
    return re.sub(r', at \S+:\d+', '', ' '.join(str(exc).split()))


def init_rclpy(argv, context=None, **kwargs):
    """rclpy.init(args=argv, ...); --ros-args that rcl refuses raise RosArgumentsError with rcl's reason in
    one line (rcl's exception carries its C source locations and came out as a 20-line traceback; rcl's
    own log line "Failed to parse global arguments", which says less, is held back during the call)."""
    previous = rclpy.logging.get_logger_level('rcl')
    rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.FATAL)
    try:
        rclpy.init(args=argv, context=context, **kwargs)
    except RCLError as exc:
        text = rcl_reason(exc).removeprefix('failed to initialize rcl: ')
        raise RosArgumentsError(f'bad ROS arguments: {text}') from None
    finally:
        if rclpy.logging.get_logger_level('rcl') == rclpy.logging.LoggingSeverity.FATAL:   # not set by --log-level
            rclpy.logging.set_logger_level('rcl', previous)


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


def wall_timer(node, period_s, callback):
    """A timer of ``node`` every ``period_s`` seconds of wall (steady) time, also with use_sim_time.

    For the nodes' own housekeeping (the simulator's realtime status, the monitor's STALE and publish
    tick, the recorder's topic discovery): a timer on the node clock follows /clock under
    use_sim_time, so it never fired before a /clock arrived (a recorder then discovered no topic) and
    stopped while simulation time stood still (no STALE, no 'paused' status while the simulator paused).
    """
    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


@contextlib.contextmanager
def signal_stopped_context(argv, default=False, prog=None):
    """An rclpy Context initialised from ``argv`` whose SIGINT/SIGTERM only set an Event.

    Yields (context, stop_event): the caller finishes its work first (e.g. closes its bag) when the
    event is set. On exit the previous signal handlers come back and the context is shut down.
    ``default``: initialise rclpy's default context (for nodes built without a ``context=``) instead
    of a new one. --ros-args that rcl refuses (a params file that does not open or parse, a bad remap
    rule): the one line ``<prog>: bad ROS arguments: ...`` and SystemExit(2), as for any bad start-up
    input (with ``prog`` None, RosArgumentsError is raised instead).

    Why not rclpy's own handlers: they chain to Python's SIGINT handler, whose KeyboardInterrupt can
    land inside rclpy's C conversion of a message being taken; take_message then raises
    ``RuntimeError: Unable to convert call argument '0' to Python object`` instead, which is not a
    KeyboardInterrupt, and the node dies with a traceback and exit code 1 on an ordinary stop
    (about one SIGINT in 30 while messages stream in). They also shut the context down from their
    own thread while a callback may be publishing.
    """
    stop = threading.Event()
    context = rclpy.get_default_context() if default else rclpy.Context()
    try:
        init_rclpy(argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except RosArgumentsError as exc:
        if prog is None:
            raise
        print(f'{prog}: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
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
    with signal_stopped_context(argv, default=True, prog=prog) as (context, stop):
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
