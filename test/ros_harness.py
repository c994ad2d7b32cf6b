"""Test-side harness for real ROS 2 graphs: node processes plus a probe node in the test process.

Every node under test runs in its own process (a console script from the venv, or ``python -m``),
on a private ROS domain restricted to localhost. The test process joins the same domain with a
probe node (its own rclpy Context, so several domains can coexist in one pytest run) that is spun
in a background thread; it waits on the ROS graph (polling, never blind sleeps), subscribes and
collects messages, calls services and sets parameters.

Example (a module-scoped fixture shared by several tests)::

    import pytest
    from sensor_msgs.msg import PointCloud2
    from std_srvs.srv import SetBool
    from ros_harness import RosGraph, SENSOR_QOS

    @pytest.fixture(scope='module')
    def graph():
        with RosGraph(domain_id=80) as g:        # assigned range per test file
            yield g                               # teardown stops every process by PID

    def test_stream(graph):
        sim = graph.start(['simulator', '--ros-args', '-p', 'publish_clock:=true'],
                          env={'LOCO_VIB_FAKE_SIM': '1'})
        graph.wait_for_node('/loco_vib_simulator', timeout=20, process=sim)
        graph.wait_for_topic('/loco_vib/accel/bearing_left', timeout=10, process=sim)
        sub = graph.subscribe('/loco_vib/accel/bearing_left', PointCloud2, qos=SENSOR_QOS)
        msgs = sub.wait_for(10, timeout=10)       # list of the first >= 10 messages
        reply = graph.call('/loco_vib_simulator/pause', SetBool, SetBool.Request(data=True))
        results = graph.set_parameters('/loco_vib_simulator', {'speed_rpm': 2000.0})
        assert results[0].successful, results[0].reason
        values = graph.get_parameters('/loco_vib_simulator', ['speed_rpm'])   # {'speed_rpm': 2000.0}
        sim.stop()                                # SIGINT, SIGKILL after a timeout; returns the exit code
        print(sim.stdout, sim.stderr)

Public API (kept stable for other test files):
    RosGraph(domain_id, env=None, log_dir=None) -- context manager; .domain_id, .node (probe rclpy Node),
        .env (environment for child processes)
      .start(cmd, env=None, name=None, cwd=None) -> NodeProcess  (cmd[0] a venv console script name,
            an absolute path, or 'python' = the venv interpreter, e.g. ['python', '-m', 'loco_vib.cli', 'sim'])
      .run(cmd, env=None, timeout=60) -> subprocess.CompletedProcess (a short-lived command on the domain)
      .wait_for_topic(name, timeout=10, process=None, publishers=1) -> list of type names
      .wait_for_service(name, timeout=10, process=None)
      .wait_for_node(fqn, timeout=10, process=None)
      .wait_until(predicate, timeout, what, process=None)  (generic graph/message poll)
      .subscribe(topic, msg_type, qos=10) -> Collector
      .call(service, srv_type, request, timeout=10) -> response
      .set_parameters(node_fqn, {name: value}, timeout=10) -> list of SetParametersResult
      .get_parameters(node_fqn, names, timeout=10) -> {name: python value}
      .describe_parameters(node_fqn, names, timeout=10) -> list of ParameterDescriptor
      .topic_names() / .node_names() -> sets of fully qualified names
      .stop_all()
    NodeProcess: .pid, .popen, .cmd, .stop(timeout=10) -> returncode, .alive, .returncode,
        .stdout / .stderr (text read so far, from files, so pipes never fill up)
    Collector: .messages (list, appended from the executor thread), .wait_for(n, timeout) -> list,
        .clear(), .count, .destroy()
    SENSOR_QOS (best effort, depth 50) and RELIABLE_QOS (reliable, depth 100): deep queues so a
        test subscriber does not drop messages under load.
    ProcessDied (AssertionError subclass): raised by the waits when the watched process exits.
"""
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy

# the nodes under test come from the environment running the tests (the clone's own .venv)
VENV = Path(os.environ.get('LOCO_VIB_VENV', sys.prefix))
VENV_BIN = VENV / 'bin'
VENV_PYTHON = VENV_BIN / 'python'

SENSOR_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
RELIABLE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)

_POLL_S = 0.05
MAX_DOMAIN_ID = 232   # Fast DDS: the highest domain whose ports (7400 + 250·domain + offsets) fit in 16 bits


class ProcessDied(AssertionError):
    """The node process under test exited while the test waited on it."""


class NodeProcess:
    """A node (or any command) started by RosGraph.start; output goes to files under the log dir."""

    def __init__(self, cmd, env, cwd, log_dir, name):
        self.cmd = list(cmd)
        self.name = name
        self._out_path = Path(log_dir) / f'{name}.stdout'
        self._err_path = Path(log_dir) / f'{name}.stderr'
        self._out = open(self._out_path, 'wb')
        self._err = open(self._err_path, 'wb')
        self.popen = subprocess.Popen(self.cmd, env=env, cwd=cwd, stdout=self._out, stderr=self._err,
                                      stdin=subprocess.DEVNULL)
        self.pid = self.popen.pid

    @property
    def alive(self):
        return self.popen.poll() is None

    @property
    def returncode(self):
        return self.popen.poll()

    @property
    def stdout(self):
        return self._out_path.read_text(errors='replace')

    @property
    def stderr(self):
        return self._err_path.read_text(errors='replace')

    def check_alive(self):
        if not self.alive:
            raise ProcessDied(f'{self.name} exited with code {self.returncode}\n'
                              f'--- stdout ---\n{self.stdout[-4000:]}\n--- stderr ---\n{self.stderr[-4000:]}')

    def stop(self, timeout=10.0):
        """SIGINT, then SIGKILL after ``timeout`` s; returns the exit code."""
        if self.alive:
            try:
                os.kill(self.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.kill(self.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.popen.wait(5.0)
        for f in (self._out, self._err):
            if not f.closed:
                f.close()
        return self.popen.returncode


class Collector:
    """Messages of one subscription, appended by the probe's executor thread."""

    def __init__(self, graph, topic, msg_type, qos, raw=False):
        self._graph = graph
        self.topic = topic
        self.messages = []       # message objects, or their CDR bytes as received with raw=True
        self._cond = threading.Condition()
        with graph._lock:
            self._sub = graph.node.create_subscription(msg_type, topic, self._on_msg, qos, raw=raw)

    def _on_msg(self, msg):
        with self._cond:
            self.messages.append(msg)
            self._cond.notify_all()

    @property
    def count(self):
        return len(self.messages)

    def clear(self):
        with self._cond:
            self.messages.clear()

    def wait_for(self, n, timeout=10.0, process=None):
        """Block until at least ``n`` messages were collected; returns a copy of the list."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while len(self.messages) < n:
                if process is not None:
                    process.check_alive()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f'{self.topic}: got {len(self.messages)} of {n} messages in {timeout} s')
                self._cond.wait(min(left, 0.2))
            return list(self.messages)

    def destroy(self):
        with self._graph._lock:
            self._graph.node.destroy_subscription(self._sub)


class RosGraph:
    """A private ROS domain: child node processes plus an in-process probe node."""

    def __init__(self, domain_id, env=None, log_dir=None, probe_name=None):
        # LOCO_VIB_TEST_DOMAIN_OFFSET lets two checkouts run the ROS tests at once on one machine.
        self.domain_id = int(domain_id) + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))
        if not 0 <= self.domain_id <= MAX_DOMAIN_ID:   # beyond it Fast DDS aborts the test process itself
            raise ValueError(f'ROS domain {self.domain_id} (test domain {domain_id} + LOCO_VIB_TEST_DOMAIN_OFFSET) '
                             f'is outside 0–{MAX_DOMAIN_ID}')
        self._own_log_dir = log_dir is None
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix=f'ros_harness_{self.domain_id}_'))
        self.env = dict(os.environ)
        self.env.update({
            'ROS_DOMAIN_ID': str(self.domain_id),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'AMENT_PREFIX_PATH': str(VENV),
            'PYTHONUNBUFFERED': '1',
            'ROS_LOG_DIR': str(self.log_dir / 'ros_log'),
            'RCUTILS_COLORIZED_OUTPUT': '0',
        })
        self.env.pop('ROS_LOCALHOST_ONLY', None)
        if env:
            self.env.update(env)
        # The probe reads the discovery range from this process's environment at node creation.
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.setdefault('AMENT_PREFIX_PATH', str(VENV))
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node(probe_name or f'test_probe_{os.getpid()}_{self.domain_id}',
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.RLock()
        self._processes = []
        self._param_clients = {}
        self._stop_spin = threading.Event()
        self._spin_thread = threading.Thread(target=self._spin, name='ros_harness_spin', daemon=True)
        self._spin_thread.start()

    # --- lifecycle --------------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _spin(self):
        while not self._stop_spin.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutting down races are harmless here
                if self._stop_spin.is_set():
                    return
                raise

    def close(self):
        self.stop_all()
        self._stop_spin.set()
        self._spin_thread.join(5.0)
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)
        if self._own_log_dir:
            shutil.rmtree(self.log_dir, ignore_errors=True)

    # --- processes --------------------------------------------------------------------------
    def _resolve(self, cmd):
        cmd = [str(c) for c in cmd]
        if cmd[0] == 'python':
            cmd[0] = str(VENV_PYTHON)
        elif not os.path.isabs(cmd[0]) and (VENV_BIN / cmd[0]).exists():
            cmd[0] = str(VENV_BIN / cmd[0])
        return cmd

    def start(self, cmd, env=None, name=None, cwd=None):
        """Start ``cmd`` on this domain; returns a NodeProcess (stopped again in close())."""
        full_env = dict(self.env)
        if env:
            full_env.update({k: str(v) for k, v in env.items()})
        name = name or f'{Path(str(cmd[0])).name}_{len(self._processes)}'
        proc = NodeProcess(self._resolve(cmd), full_env, cwd, self.log_dir, name)
        self._processes.append(proc)
        return proc

    def run(self, cmd, env=None, timeout=60.0, cwd=None):
        """Run a short-lived command on this domain; returns CompletedProcess (text stdout/stderr)."""
        full_env = dict(self.env)
        if env:
            full_env.update({k: str(v) for k, v in env.items()})
        return subprocess.run(self._resolve(cmd), env=full_env, cwd=cwd, capture_output=True, text=True,
                              timeout=timeout, stdin=subprocess.DEVNULL)

    def stop_all(self):
        for proc in reversed(self._processes):
            proc.stop()

    # --- graph ------------------------------------------------------------------------------
    def topic_names(self):
        with self._lock:
            return {name for name, _ in self.node.get_topic_names_and_types()}

    def node_names(self):
        with self._lock:
            return {(ns.rstrip('/') + '/' + name) for name, ns in self.node.get_node_names_and_namespaces()}

    def wait_until(self, predicate, timeout, what, process=None):
        deadline = time.monotonic() + timeout
        while True:
            result = predicate()
            if result:
                return result
            if process is not None:
                process.check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
            time.sleep(_POLL_S)

    def wait_for_topic(self, name, timeout=10.0, process=None, publishers=1):
        """Wait until ``name`` has at least ``publishers`` publishers; returns its type names."""
        def ready():
            with self._lock:
                if self.node.count_publishers(name) < publishers:
                    return None
                types = dict(self.node.get_topic_names_and_types()).get(name)
            return types
        return self.wait_until(ready, timeout, f'topic {name}', process)

    def wait_for_service(self, name, timeout=10.0, process=None):
        def ready():
            with self._lock:
                return name in {n for n, _ in self.node.get_service_names_and_types()}
        return self.wait_until(ready, timeout, f'service {name}', process)

    def wait_for_node(self, fqn, timeout=10.0, process=None):
        return self.wait_until(lambda: fqn in self.node_names(), timeout, f'node {fqn}', process)

    def subscribe(self, topic, msg_type, qos=RELIABLE_QOS, raw=False):
        return Collector(self, topic, msg_type, qos, raw=raw)

    def _wait_future(self, future, timeout, what):
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                future.cancel()
                raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
            time.sleep(0.01)
        return future.result()

    def call(self, service, srv_type, request, timeout=10.0):
        """Call a service (waits for it to be available first); returns the response."""
        with self._lock:
            client = self.node.create_client(srv_type, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f'service {service} not available after {timeout} s')
            with self._lock:
                future = client.call_async(request)
            return self._wait_future(future, timeout, f'response of {service}')
        finally:
            with self._lock:
                self.node.destroy_client(client)

    def _param_client(self, node_fqn, timeout):
        client = self._param_clients.get(node_fqn)
        if client is None:
            with self._lock:
                client = AsyncParameterClient(self.node, node_fqn)
            self._param_clients[node_fqn] = client
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f'parameter services of {node_fqn} not available after {timeout} s')
        return client

    def set_parameters(self, node_fqn, values, timeout=10.0):
        """Set parameters one by one (non-atomic, like `ros2 param set`); returns SetParametersResult list."""
        client = self._param_client(node_fqn, timeout)
        params = [Parameter(k, value=v) for k, v in values.items()]
        with self._lock:
            future = client.set_parameters(params)
        return list(self._wait_future(future, timeout, f'set_parameters on {node_fqn}').results)

    def get_parameters(self, node_fqn, names, timeout=10.0):
        client = self._param_client(node_fqn, timeout)
        with self._lock:
            future = client.get_parameters(list(names))
        values = self._wait_future(future, timeout, f'get_parameters on {node_fqn}').values
        return {n: parameter_value_to_python(v) for n, v in zip(names, values)}

    def describe_parameters(self, node_fqn, names, timeout=10.0):
        client = self._param_client(node_fqn, timeout)
        with self._lock:
            future = client.describe_parameters(list(names))
        return list(self._wait_future(future, timeout, f'describe_parameters on {node_fqn}').descriptors)


__all__ = ['RosGraph', 'NodeProcess', 'Collector', 'ProcessDied', 'SENSOR_QOS', 'RELIABLE_QOS',
           'VENV', 'VENV_BIN', 'VENV_PYTHON']
