"""The nodes' shared main (loco_vib.ros.node_main): a SIGINT stops a node between callbacks, never inside
one. ROS domain 95 belongs to this file.

Why it matters: with rclpy's default signal handling, Python's KeyboardInterrupt is raised wherever the
main thread happens to be. Inside rclpy's C conversion of a message being taken it surfaces as
``RuntimeError: Unable to convert call argument '0' to Python object`` (not a KeyboardInterrupt), and the
monitor died with a traceback and exit code 1 on about one stop in 30 while a stream was arriving. A
Python callback that is busy when the signal comes is the deterministic form of the same interruption.
"""
import os
import signal
import time

import pytest

from ros_harness import RosGraph

# A node whose first timer callback runs for ~1.5 s of Python bytecode (where a KeyboardInterrupt lands)
# and leaves a marker when it starts and when it completes.
NODE_SCRIPT = '''
import sys, time
from pathlib import Path
from rclpy.node import Node
from loco_vib.ros.node_main import spin_until_shutdown

marker = Path(sys.argv[1])

class BusyNode(Node):
    def __init__(self):
        super().__init__('busy_callback_node')
        self.timer = self.create_timer(0.05, self.on_timer)

    def on_timer(self):
        self.timer.cancel()
        (marker.parent / (marker.name + '.started')).write_text('')
        t_end = time.monotonic() + 1.5
        n = 0
        while time.monotonic() < t_end:
            n += 1
        (marker.parent / (marker.name + '.finished')).write_text(str(n))

    def stop(self):
        (marker.parent / (marker.name + '.stopped')).write_text('')

sys.exit(spin_until_shutdown(['busy'] + sys.argv[2:], 'busy', BusyNode))
'''


def _wait_for(path, timeout, process):
    deadline = time.monotonic() + timeout
    while not path.exists():
        process.check_alive()
        assert time.monotonic() < deadline, f'{path.name} not written in {timeout} s'
        time.sleep(0.02)


@pytest.mark.ros
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_callback_lets_it_finish_then_stops_the_node_cleanly(tmp_path, signum):
    marker = tmp_path / 'busy'
    with RosGraph(domain_id=95) as g:
        node = g.start(['python', '-c', NODE_SCRIPT, str(marker), '--ros-args'],
                       name='busy')
        _wait_for(tmp_path / 'busy.started', 30, node)
        os.kill(node.pid, signum)
        rc = node.popen.wait(20)
        assert rc == 0, node.stderr
        assert (tmp_path / 'busy.finished').exists(), 'the signal interrupted the running callback\n' + node.stderr
        assert (tmp_path / 'busy.stopped').exists(), 'node.stop() was not called on the way out'
        assert 'Traceback' not in node.stderr, node.stderr


def test_limit_blas_threads_covers_numpy_and_scipy_openblas():
    """The simulator nodes call it at start-up (a multithreaded BLAS stalled re-basing on a busy machine)."""
    import threadpoolctl

    from loco_vib.sim.blas import limit_blas_threads
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    before = threadpoolctl.threadpool_info()
    try:
        threadpoolctl.threadpool_limits(limits=2, user_api='blas')    # the suite's conftest starts at 1
        assert all(i['num_threads'] == 2 for i in threadpoolctl.threadpool_info() if i['user_api'] == 'blas')
        limit_blas_threads()
        blas = [i for i in threadpoolctl.threadpool_info() if i['user_api'] == 'blas']
        assert {i['filepath'] for i in blas} >= {i['filepath'] for i in before if i['user_api'] == 'blas'}
        assert len(blas) >= 2 and all(i['num_threads'] == 1 for i in blas), blas   # numpy's and scipy's
    finally:
        for i in before:
            threadpoolctl.threadpool_limits(limits={i['prefix']: i['num_threads']})
