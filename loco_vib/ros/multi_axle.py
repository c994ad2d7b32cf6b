"""N axle simulators of one locomotive in one process: ``loco-vib sim --axles N`` (issue 16).

Axle i (1..N) is a full ``loco_vib_simulator`` node in namespace ``/axle<i>`` (topics
``/axle<i>/loco_vib/accel/<point>``, services ``/axle<i>/loco_vib_simulator/pause``, its own
parameters, seed, faults and diagnostics), with its own compute and publisher threads. The axles
share one loco_vib.sim.bases.BasisCache: they run the same machine config at the same speed, so
static points, their reductions and the modal bases of a ramp are computed once for all of them (by
the first axle that needs one; the others wait for it). The numba kernel releases the GIL, so the
compute threads of the axles overlap with each other and with the Python work of publishing.
(Letting only two axles step at once, a semaphore over the compute threads, was measured and dropped:
about 3 % of a core less for six axles, but a slot holder preempted on a busy machine stalled every
axle, blocks up to 1 s late against 0.1 s without it; bench/bench_multi_axle.py.)

Seeds: axle i defaults to ``seed + i - 1`` (``--seed``), so the axles' random excitations differ;
a params file entry for ``/axle<i>/loco_vib_simulator`` (or a run-time parameter set) overrides it.
All axles must use the same ``config`` and ``sample_rate_hz`` (one machine).
"""
import sys

from rclpy.exceptions import InvalidNamespaceException
from rclpy.executors import SingleThreadedExecutor
from rclpy.validate_namespace import validate_namespace

from loco_vib.config.limits import SEED
from loco_vib.ros.node_main import (StartupError, construct_node, signal_stopped_context,
                                    spin_until_stopped)
from loco_vib.sim.blas import limit_blas_threads
from loco_vib.sim.bases import SHARED_SPEED_STEP_RAD_S, BasisCache

MAX_AXLES = 12
STOP_POLL_S = 0.5


def axle_namespace(i, prefix=''):
    """Namespace of axle i (1-based) under ``prefix`` (e.g. '/loco3' → '/loco3/axle2')."""
    return f"/{prefix.strip('/')}/axle{i}" if prefix.strip('/') else f'/axle{i}'


def _build_axles(axles, seed, node_class, bases, prefix):
    nodes = []
    for i in range(1, axles + 1):
        node = node_class(namespace=axle_namespace(i, prefix), bases=bases, seed_default=seed + i - 1)
        nodes.append(node)
        first = nodes[0]
        if (node.config_path, node.sample_rate_hz) != (first.config_path, first.sample_rate_hz):
            raise StartupError(f'axle {i}: config {node.config_path} at {node.sample_rate_hz:g} Hz differs from '
                               f'axle 1 ({first.config_path} at {first.sample_rate_hz:g} Hz); the axles of one '
                               'locomotive share the machine config')
    return nodes


def main(argv, axles, seed=0, namespace='', prog='loco-vib sim', node_class=None):
    """Run ``axles`` simulator nodes until SIGINT; argv carries the ROS arguments. Returns the exit code.

    namespace: prefix of the axle namespaces. (A ``-r __ns:=`` remap would put every node of the
    process into that one namespace, so the prefix is an argument of its own.)"""
    if not 1 <= axles <= MAX_AXLES:
        print(f'{prog}: --axles {axles}: must be 1..{MAX_AXLES}', file=sys.stderr)
        return 2
    if not SEED.lo <= seed <= SEED.hi - (axles - 1):    # axle i gets seed + i - 1
        print(f'{prog}: --seed {seed}: must be {SEED.lo}..{SEED.hi - (axles - 1)} with {axles} axles '
              f'(axle i gets SEED + i - 1, a {SEED.what} of at most {SEED.hi})', file=sys.stderr)
        return 2
    try:
        validate_namespace(axle_namespace(axles, namespace))
    except InvalidNamespaceException as exc:
        print(f'{prog}: --namespace {namespace!r}: {" ".join(str(exc).split())}', file=sys.stderr)
        return 2
    if node_class is None:
        from loco_vib.ros.simulator_node import SimulatorNode as node_class
    limit_blas_threads()
    with signal_stopped_context(list(argv), default=True, prog=prog) as (context, stop):
        bases = BasisCache(speed_step_rad_s=SHARED_SPEED_STEP_RAD_S)
        nodes = construct_node(prog, lambda: _build_axles(axles, seed, node_class, bases, namespace))
        if nodes is None:
            return 2
        try:
            for node in nodes:
                node.start()
            # The executor serves only parameters, services and the 1 Hz diagnostics timers (streams are
            # published from each node's own thread), so one executor thread suffices for all axles. Each
            # idle wake-up rebuilds the wait set of every axle's services: a 0.5 s period (the longest a
            # SIGINT waits) instead of 0.1 s took this thread from 2.9 to 1.7 % of a core with six axles.
            executor = SingleThreadedExecutor(context=context)
            for node in nodes:
                executor.add_node(node)
            spin_until_stopped(executor, context, stop, period_s=STOP_POLL_S)
            code = 0
            for node in nodes:
                if getattr(node, 'fatal_error', None):
                    print(f'{prog}: {node.get_namespace()} stopped after an internal error in {node.fatal_error}',
                          file=sys.stderr)
                    code = 1
            return code
        finally:
            for node in nodes:
                node.stop()
            for node in nodes:
                node.destroy_node()
