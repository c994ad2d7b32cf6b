"""ROS 2 simulator node ``loco_vib_simulator``: streams simulated accelerations in real time.

Topics (relative; with no namespace they resolve to ``/loco_vib/...``):
  loco_vib/accel/<point>   sensor_msgs/PointCloud2, one message per block (layout: loco_vib.topics.cdr,
                           published as its CDR bytes by loco_vib.topics.cdr.AccelBlockEncoder)
  loco_vib/shaft_speeds    sensor_msgs/JointState per block (angle rad, speed rad/s, torque N·m at header.stamp)
  /clock                   rosgraph_msgs/Clock, simulation time at the end of each published block
                           (only when ``publish_clock`` is true)
  /diagnostics             diagnostic_msgs/DiagnosticArray: '<node>: realtime' at 1 Hz of wall time;
                           '<node>: faults' (ground truth, current values) and, with a scenario,
                           '<node>: scenario' once per second of simulation time, stamped with it
Services: ~/pause (std_srvs/SetBool), ~/reset (std_srvs/Trigger).
Parameters: every entry of loco_vib.sim.settings.SETTING_SPECS plus loco_vib.sim.settings.node_specs
(the node's own parameters).
Every block goes through the config's sensor chain (loco_vib.sim.sensors) after the integrator:
the published accelerations are what the accelerometer and DAQ deliver; a point's message is left
out while its sensor drops out or loses the block, and its stamps carry the channel's time offset.

Scenario (start-up parameter ``scenario``, a YAML path): played from the first block by the same
player and run-loop functions as `loco-vib simulate --scenario` (loco_vib.sim.run), so the samples of
block k are the offline command's. While it plays, a request to set a parameter the scenario drives is
refused with the reason; other parameters stay free. At the end it holds the final state (and frees
the parameters) or, with ``scenario_loop``, starts again from its initial state with seed + pass.

Threads: a compute worker steps the simulator into a bounded queue (QUEUE_BLOCKS blocks ahead); a
publisher thread takes blocks off the queue and publishes each at the wall time at which the
simulation time reaches the block's end (scaled by ``real_time_factor``); the executor thread serves
parameters, services and the diagnostics timer. Speed and torque changes re-base the simulator between
blocks (some 40 ms of CPU, loco_vib.sim.integrator), inside the blocks computed ahead, so they do not
stall the stream. Stamps are derived from the block index alone
(start + k * block_size / sample_rate, integer ns), so they are contiguous whatever happens: when
computation falls behind, the schedule is re-anchored (simulation time slows, nothing is skipped)
and the overrun is counted and reported.
"""
import collections
import importlib.util
import os
import queue
import sys
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2
from std_srvs.srv import SetBool, Trigger

from loco_vib import topics
from loco_vib.config import ConfigError
from loco_vib.ros import messages
from loco_vib.topics.cdr import AccelBlockEncoder
from loco_vib.ros.topic_qos import rclpy_qos
from loco_vib.ros.node_main import StartupError, spin_until_shutdown, wall_timer
from loco_vib.sim.blas import limit_blas_threads
from loco_vib.ros.params import declare_specs, settings_from_values
from loco_vib.sim.block import IntegratorDiverged
from loco_vib.sim.run import block_stamp_ns, level_values, start_run, truth_statuses
from loco_vib.sim.scenario import ScenarioError, ScenarioPlayer, load_scenario
from loco_vib.sim.sensors import SensorChain
from loco_vib.sim.settings import RELIABLE_DEPTH, SETTING_SPECS, node_specs

NODE_NAME = 'loco_vib_simulator'
QUEUE_BLOCKS = 2
OVERRUN_FRACTION = 0.5      # a block later than this fraction of its period counts as an overrun
DIAGNOSTICS_PERIOD_S = 1.0
ERROR_HOLD_S = 5.0          # how long a divergence keeps the realtime status at ERROR
NS_PER_S = 1_000_000_000


def default_config_path():
    """The package's config/crh_default.yaml (source tree first, then the installed share directory)."""
    from loco_vib.config import ConfigError, default_config_path as core_default
    try:
        return core_default()
    except ConfigError:
        return str(Path(__file__).resolve().parents[2] / 'config' / 'crh_default.yaml')


def load_simulator_class():
    """TransmissionSimulator from loco_vib.sim.integrator, or the test double when LOCO_VIB_FAKE_SIM is set.

    LOCO_VIB_FAKE_SIM=1 loads test/fake_sim.py from the source tree; any other value is taken as the
    path of a module defining TransmissionSimulator. The package itself never ships a fake.
    """
    fake = os.environ.get('LOCO_VIB_FAKE_SIM', '')
    if fake and fake != '0':
        path = Path(fake) if fake != '1' else Path(__file__).resolve().parents[2] / 'test' / 'fake_sim.py'
        spec = importlib.util.spec_from_file_location('loco_vib_fake_sim', path)
        if spec is None or not path.exists():
            raise StartupError(f'LOCO_VIB_FAKE_SIM: no simulator module at {path}')
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.TransmissionSimulator
    try:
        from loco_vib.sim.integrator import TransmissionSimulator
    except ImportError as exc:
        raise StartupError(f'simulation core not available: {exc}') from exc
    return TransmissionSimulator


class _Stats:
    """Counters shared between the publisher thread and the diagnostics timer (guarded by a lock)."""

    def __init__(self):
        self.blocks_published = 0
        self.overruns = 0
        self.divergences = 0
        self.last_divergence_wall = None
        self.last_divergence_msg = ''
        self.lateness_s = collections.deque(maxlen=400)   # publish time - due time, s (paced mode)
        self.compute_s = collections.deque(maxlen=400)    # wall time per step_block, s
        self.compute_cpu_s = collections.deque(maxlen=400)  # CPU time of the compute thread per step_block, s
        self.window_blocks = 0
        self.window_overruns = 0
        self.sim_end_ns = None


class _Pace:
    """The publish schedule's anchor: at wall time ``wall`` (monotonic, s) simulation time stood at the
    start of block ``k``, paced at real-time factor ``rtf``; ``last_publish_wall`` the last publish."""

    def __init__(self):
        self.wall = self.k = self.rtf = None
        self.last_publish_wall = None

    def anchor(self, wall, k, rtf):
        self.wall, self.k, self.rtf = wall, k, rtf


class SimulatorNode(Node):
    """The simulator node; call start() after construction and stop() before destroy_node().

    bases: a loco_vib.sim.bases.BasisCache shared with the other axles of a locomotive (see
    loco_vib.ros.multi_axle), or None; seed_default: the ``seed`` parameter's default.
    """

    def __init__(self, simulator_class=None, bases=None, seed_default=0, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._lock = threading.Lock()
        self._settings_values = declare_specs(self, SETTING_SPECS, on_change=self._on_settings_changed)
        node_values = declare_specs(self, node_specs(default_config_path(), seed_default),
                                    on_change=self._on_node_changed)
        self.sample_rate_hz = float(node_values['sample_rate_hz'])
        self.block_size = int(node_values['block_size'])
        self.block_period_s = self.block_size / self.sample_rate_hz
        self._rtf = float(node_values['real_time_factor'])
        self._seed = int(node_values['seed'])
        self._publish_clock = bool(node_values['publish_clock'])
        self.config_path = str(node_values['config'])
        self._scenario_loop = bool(node_values['scenario_loop'])
        self.scenario = self._load_scenario(node_values['scenario'])
        if self.scenario is not None and self.scenario.seed is not None:
            self._seed = self.scenario.seed           # the file's seed: the same samples as offline
        self.sim = self._build_simulator(simulator_class, bases)
        self._settings = settings_from_values(self._settings_values, self.sim.settings)
        self._player = None
        self._scenario_state = None           # (block index in the scenario, pass, playing) of the compute thread
        self._start_run()
        self.sensors = SensorChain.for_simulator(self.sim, self._seed)   # accelerometers + DAQ after the model
        self.points = list(self.sim.points)
        self.shaft_names = list(self.sim.shaft_names)
        self._make_interfaces(bool(node_values['reliable_streams']))
        self._make_threads_state()
        wall_timer(self, DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)   # 1 Hz of wall time, also paused

    # --- start-up steps -----------------------------------------------------------------------
    @staticmethod
    def _load_scenario(path):
        """The scenario file named by the ``scenario`` parameter, or None; a bad file is a StartupError."""
        if not path:
            return None
        try:
            return load_scenario(path)
        except ScenarioError as exc:
            raise StartupError(f'scenario: {exc}') from None

    def _build_simulator(self, simulator_class, bases):
        """The simulator core for the ``config`` file (the FE model and its integrator); a file that does
        not load is a StartupError naming it."""
        cls = simulator_class or load_simulator_class()
        try:
            shared = {'bases': bases} if bases is not None else {}
            return cls.from_config_file(self.config_path, sample_rate_hz=self.sample_rate_hz, seed=self._seed,
                                        **shared)
        except ConfigError as exc:          # one line naming the field (and the file when it is unreadable)
            text = str(exc).removeprefix(f'{self.config_path}: ')
            raise StartupError(f'config {self.config_path}: {text}') from None
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise StartupError(f'config {self.config_path}: {type(exc).__name__}: {exc}') from exc

    def _start_run(self):
        """Put the core at its first block: the configured operating point, or the scenario's start (then
        the settings the scenario drives are refused while it plays)."""
        if self.scenario is None:
            self.sim.apply_settings(self._settings)
            self.sim.reset(seed=self._seed)   # start at the configured operating point, not ramping towards it
            return
        try:
            self._player = ScenarioPlayer(self.scenario, self._settings, self.sample_rate_hz, self.block_size)
        except ScenarioError as exc:
            raise StartupError(f'scenario: {self.scenario.source}: {exc}') from None
        start_run(self.sim, self._player, self._seed)
        self._settings = self._player.settings_for_block(0, self._settings)
        self._scenario_state = (0, 0, True)
        self.add_on_set_parameters_callback(self._refuse_driven)

    def _make_interfaces(self, reliable_streams):
        """Publishers (per-point acceleration blocks, shaft speeds, /clock if asked, /diagnostics) and the
        pause and reset services. reliable_streams: RELIABLE streams for a lossless recording, else the
        sensor QoS of topics.ACCEL."""
        if reliable_streams:
            stream_qos = QoSProfile(depth=RELIABLE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                                    history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
        else:
            stream_qos = rclpy_qos(topics.ACCEL)
        self._accel_pubs = {p: self.create_publisher(PointCloud2, topics.ACCEL.format(p), stream_qos)
                            for p in self.points}
        self._accel_cdr = {p: AccelBlockEncoder(p, self.sample_rate_hz, self.block_size) for p in self.points}
        self._speed_pub = self.create_publisher(JointState, topics.SHAFT_SPEEDS.name, stream_qos)
        self._clock_pub = None
        if self._publish_clock:
            self._make_clock_publisher()
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, rclpy_qos(topics.DIAGNOSTICS))
        self.create_service(SetBool, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/reset', self._on_reset)

    def _make_threads_state(self):
        """The compute → publish queue and the events and counters the two threads share (started by
        start())."""
        self._queue = queue.Queue(maxsize=QUEUE_BLOCKS)
        self._stop = threading.Event()
        self._resume = threading.Event()
        self._resume.set()
        self._wake = threading.Event()
        self._pending_settings = None
        self._pending_reset = False
        self._stats = _Stats()
        self.start_ns = None
        self._threads = []
        self.fatal_error = None
        self._diag_window_start = (time.monotonic(), time.process_time())

    # --- parameters and services (executor thread) ------------------------------------------
    def _refuse_driven(self, parameters):
        """While the scenario plays, refuse changes of the settings it drives (its own values would
        overwrite them at the next block anyway, silently)."""
        with self._lock:
            playing = self._scenario_state is not None and self._scenario_state[2]
        if playing:
            driven = sorted(p.name for p in parameters if p.name in self._player.parameters)
            if driven:
                return SetParametersResult(successful=False, reason=(
                    f'{", ".join(driven)}: driven by scenario {self.scenario.name!r} until it ends; '
                    'change it in the scenario file'))
        return SetParametersResult(successful=True)

    def _on_settings_changed(self, changed):
        with self._lock:
            self._settings = settings_from_values(changed, self._settings)
            self._pending_settings = self._settings

    def _on_node_changed(self, changed):
        with self._lock:
            if 'real_time_factor' in changed:
                self._rtf = float(changed['real_time_factor'])
                self._wake.set()
            if 'seed' in changed:
                self._seed = int(changed['seed'])
            if 'scenario_loop' in changed:
                self._scenario_loop = bool(changed['scenario_loop'])
            if 'publish_clock' in changed:
                self._publish_clock = bool(changed['publish_clock'])
                if self._publish_clock and self._clock_pub is None:
                    self._make_clock_publisher()

    def _make_clock_publisher(self):
        self._clock_pub = self.create_publisher(Clock, topics.CLOCK.name, rclpy_qos(topics.CLOCK))

    def _on_pause(self, request, response):
        if request.data:
            was = not self._resume.is_set()
            self._resume.clear()
            response.message = 'already paused' if was else 'paused'
        else:
            was = self._resume.is_set()
            self._resume.set()
            response.message = 'already running' if was else 'resumed'
        self._wake.set()
        response.success = True
        return response

    def _on_reset(self, request, response):
        with self._lock:
            self._pending_reset = True
        response.success = True
        response.message = 'reset to the static state at the next computed block; stamps continue'
        return response

    @property
    def paused(self):
        return not self._resume.is_set()

    # --- threads ----------------------------------------------------------------------------
    def start(self):
        for target, name in ((self._compute_loop, 'loco_vib_compute'), (self._publish_loop, 'loco_vib_publish')):
            t = threading.Thread(target=self._guarded, args=(target,), name=name, daemon=True)
            t.start()
            self._threads.append(t)

    def _guarded(self, loop):
        # A bug in a worker must not leave a silent node behind: record it and shut the node down.
        try:
            loop()
        except Exception as exc:  # noqa: BLE001
            if self._stop.is_set() or not self.context.ok():
                return   # shutting down (SIGINT invalidates the context under a running publish)
            import traceback
            self.fatal_error = f'{threading.current_thread().name}: {type(exc).__name__}: {exc}'
            self.get_logger().fatal(traceback.format_exc())
            self._stop.set()
            self.context.try_shutdown()

    def stop(self):
        self._stop.set()
        self._resume.set()
        self._wake.set()
        for t in self._threads:
            t.join(5.0)

    def stamp_ns(self, k):
        """Stamp of block k's first sample, integer ns (exact, no accumulated rounding)."""
        return block_stamp_ns(self.start_ns, k, self.block_size, self.sample_rate_hz)

    def _scenario_step(self, pending):
        """Settings for the next block with the scenario's values (compute thread); None = no change.

        Returns the scenario status of the end of that block. A finished scenario either holds (its
        parameters are freed) or, with scenario_loop, restarts from its initial state."""
        kk, loop_pass, playing = self._scenario_state
        with self._lock:
            loop = self._scenario_loop
        if playing and self._player.finished(kk):
            if loop:
                kk, loop_pass = 0, loop_pass + 1
                start_run(self.sim, self._player, self._seed + loop_pass, base=pending, sensors=self.sensors)
                pending = None
            else:
                playing = False
        base = pending if pending is not None else self.sim.settings
        new = self._player.settings_for_block(kk, base) if playing else base
        if new.values != self.sim.settings.values or pending is not None:
            self.sim.apply_settings(new)
        with self._lock:
            self._scenario_state = (kk + 1 if playing else kk, loop_pass, playing)
            self._settings = new
        return self._player.status(kk + 1, loop_pass, loop)

    def _compute_loop(self):
        k = 0
        consecutive_divergences = 0
        while not self._stop.is_set():
            with self._lock:
                pending, self._pending_settings = self._pending_settings, None
                reset, self._pending_reset = self._pending_reset, False
                seed = self._seed
            scenario_status = None
            if self._player is not None:
                scenario_status = self._scenario_step(pending)
            elif pending is not None:
                self.sim.apply_settings(pending)
            if reset:
                self.sim.reset(seed=seed)
                self.sensors.reset(seed)
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                blk = self.sensors.measure(self.sim.step_block(self.block_size), self.sim.settings)
            except IntegratorDiverged as exc:
                self.sim.reset(seed=seed)
                with self._lock:
                    self._stats.divergences += 1
                    self._stats.last_divergence_wall = time.monotonic()
                    self._stats.last_divergence_msg = str(exc)
                self.get_logger().error(f'integrator diverged before block {k}: {exc}; reset to the static state',
                                        throttle_duration_sec=1.0)
                consecutive_divergences += 1
                if consecutive_divergences > 1:   # diverges again straight after a reset: don't spin hot
                    self._stop.wait(self.block_period_s)
                continue
            consecutive_divergences = 0
            compute_s, compute_cpu_s = time.perf_counter() - t0, time.thread_time() - c0
            with self._lock:
                self._stats.compute_s.append(compute_s)
                self._stats.compute_cpu_s.append(compute_cpu_s)
            item = (k, blk, self.sim.settings, scenario_status)
            while not self._stop.is_set():
                try:
                    self._queue.put(item, timeout=0.1)
                    break
                except queue.Full:
                    continue
            k += 1

    def _next_block(self):
        while not self._stop.is_set():
            try:
                return self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
        return None

    def _publish_loop(self):
        pace = _Pace()
        next_truth_s = 0.0              # simulation time (since start) of the next faults/scenario status
        while not self._stop.is_set():
            item = self._next_block()
            if item is None:
                return
            k, blk, settings, scenario_status = item
            if self.start_ns is None:
                self.start_ns = self.get_clock().now().nanoseconds
                pace.anchor(time.monotonic(), 0, self._rtf)
            late = self._wait_until_due(k, pace)
            if self._stop.is_set():
                return
            self._publish_block(k, blk)
            if (k + 1) * self.block_period_s >= next_truth_s - 1e-12:
                next_truth_s += DIAGNOSTICS_PERIOD_S
                self._publish_truth(k, blk, settings, scenario_status)
            pace.last_publish_wall = time.monotonic()
            with self._lock:
                self._stats.blocks_published += 1
                self._stats.window_blocks += 1
                if late is not None:
                    self._stats.lateness_s.append(late)

    def _wait_until_due(self, k, pace):
        """Wait until block k is due at the current real-time factor; returns how late it is then (s), or
        None when unpaced (real_time_factor ≤ 0) or stopped. A pause, or a change of the factor, re-anchors
        the schedule; more than OVERRUN_FRACTION of a period behind, it counts an overrun and lets
        simulation time slip (re-anchors on now) instead of skipping blocks."""
        while not self._stop.is_set():
            self._wake.clear()   # before reading the state it announces, so no change is missed
            if self.paused:
                self._resume.wait()
                pace.anchor(time.monotonic(), k, self._rtf)
                continue
            rtf = self._rtf
            if rtf <= 0:
                pace.rtf = rtf
                return None
            if rtf != pace.rtf:
                since = time.monotonic() if pace.last_publish_wall is None else pace.last_publish_wall
                pace.anchor(since, k, rtf)
            period = self.block_period_s / rtf
            due = pace.wall + (k - pace.k + 1) * period
            delay = due - time.monotonic()
            if delay > 0 and self._wake.wait(delay):
                continue   # pause or real-time factor changed while waiting: re-evaluate
            now = time.monotonic()
            late = now - due
            if late > OVERRUN_FRACTION * period:
                pace.anchor(now - period, k, rtf)
                with self._lock:
                    self._stats.overruns += 1
                    self._stats.window_overruns += 1
            return late
        return None

    def _publish_block(self, k, blk):
        stamp = self.stamp_ns(k)
        for p in self.points:
            if blk.published.get(p, True):   # dropout / lost block: nothing on that topic
                # CDR bytes (rclpy publishes bytes as they are): no message object, no conversion in rclpy
                self._accel_pubs[p].publish(self._accel_cdr[p].encode(stamp + blk.stamp_offset_ns.get(p, 0),
                                                                       blk.accel[p]))
        names = self.shaft_names
        self._speed_pub.publish(messages.shaft_state_to_jointstate(
            stamp, names,
            [blk.shaft_angle_rad[n][0] for n in names],
            [blk.shaft_speed_rad_s[n][0] for n in names],
            [blk.shaft_torque_nm[n][0] for n in names]))
        end = self.stamp_ns(k + 1)
        self._stats.sim_end_ns = end
        if self._publish_clock and self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=messages.time_from_ns(end)))

    # --- diagnostics (executor thread) ------------------------------------------------------
    def _publish_diagnostics(self):
        """The ``<node>: realtime`` status on /diagnostics: pace, compute load, jitter and divergences over
        the window since the last call (DIAGNOSTICS_PERIOD_S)."""
        now_wall, now_cpu = time.monotonic(), time.process_time()
        start_wall, start_cpu = self._diag_window_start
        self._diag_window_start = (now_wall, now_cpu)
        window = max(now_wall - start_wall, 1e-9)
        st = self._take_window_stats()
        achieved = st['blocks'] * self.block_period_s / window
        values = self._realtime_values(st, achieved, 100.0 * (now_cpu - start_cpu) / window)
        level, message = self._realtime_level(st, achieved, window, now_wall)
        realtime = messages.diagnostic_status(f'{self.get_name()}: realtime', level, message,
                                              self.get_fully_qualified_name(), values)
        self._diag_pub.publish(messages.diagnostic_array(self.get_clock().now().nanoseconds, [realtime]))

    def _take_window_stats(self):
        """A consistent copy of the threads' counters (lateness, compute times in s), and the window's
        block and overrun counts reset to 0."""
        with self._lock:
            st = self._stats
            snap = {'blocks': st.window_blocks, 'overruns_window': st.window_overruns,
                    'n_late': len(st.lateness_s),
                    'lateness': np.array(st.lateness_s) if st.lateness_s else np.zeros(1),
                    'compute': np.array(st.compute_s) if st.compute_s else np.zeros(1),
                    'compute_cpu': np.array(st.compute_cpu_s) if st.compute_cpu_s else np.zeros(1),
                    'last_divergence': st.last_divergence_wall, 'divergence_msg': st.last_divergence_msg,
                    'divergences': st.divergences, 'overruns': st.overruns,
                    'published': st.blocks_published, 'sim_end_ns': st.sim_end_ns}
            st.window_blocks = st.window_overruns = 0
        return snap

    def _realtime_values(self, st, achieved, cpu_percent):
        """The realtime status's key-value pairs (times in ms, factors dimensionless)."""
        lateness, compute, compute_cpu = st['lateness'], st['compute'], st['compute_cpu']
        sim_end = st['sim_end_ns']
        values = {
            'target_real_time_factor': self._rtf,
            'achieved_real_time_factor': achieved,
            'overruns': st['overruns'],
            'overruns_in_window': st['overruns_window'],
            'blocks_published': st['published'],
            'sim_time_s': f'{sim_end / NS_PER_S:.6f}' if sim_end is not None else '',
            'paused': self.paused,
            'cpu_percent_one_core': cpu_percent,
            'publish_jitter_mean_ms': 1e3 * float(np.mean(np.abs(lateness))),
            'publish_jitter_p95_ms': 1e3 * float(np.percentile(np.abs(lateness), 95)),
            'publish_late_max_ms': 1e3 * float(np.max(lateness)),
            'compute_ms_per_block_mean': 1e3 * float(np.mean(compute)),
            'compute_ms_per_block_max': 1e3 * float(np.max(compute)),
            'compute_cpu_ms_per_block_mean': 1e3 * float(np.mean(compute_cpu)),
            'compute_load_percent': 100.0 * float(np.mean(compute_cpu)) / self.block_period_s,
            'jitter_window_blocks': st['n_late'],
            'block_period_ms': 1e3 * self.block_period_s,
            'sample_rate_hz': self.sample_rate_hz,
            'block_size': self.block_size,
            'queue_blocks': self._queue.qsize(),
            'divergences': st['divergences'],
        }
        cache = getattr(self.sim, 'basis_cache', None)
        if cache is not None:      # shared by the axles of one locomotive (loco_vib.ros.multi_axle)
            values['bases_computed'] = cache.computed
            values['bases_requested'] = cache.requests
        return values

    def _realtime_level(self, st, achieved, window, now_wall):
        """(level, message): ERROR for ERROR_HOLD_S after a divergence, WARN on overruns in the window."""
        rtf = self._rtf
        last_div = st['last_divergence']
        if last_div is not None and now_wall - last_div < ERROR_HOLD_S:
            return messages.ERROR, (f'integrator diverged ({st["divergences"]} total), reset to the static state: '
                                    f'{st["divergence_msg"]}')
        if self.paused:
            return messages.OK, 'paused'
        if st['overruns_window'] > 0:
            return messages.WARN, (f'cannot keep real-time factor {rtf:g}: achieved {achieved:.3g}, '
                                   f'{st["overruns_window"]} overruns in the last {window:.1f} s')
        return messages.OK, ('as fast as possible' if rtf <= 0 else
                             f'real-time factor {achieved:.3g} (target {rtf:g})')

    def _publish_truth(self, k, blk, settings, scenario_status):
        """Ground truth of block k as simulated (faults' current values; the scenario's time and event),
        stamped with the simulation time of the block's end (publisher thread, once per simulated second)."""
        statuses = truth_statuses(settings, blk, node=self.get_name(), hardware_id=self.get_fully_qualified_name())
        if scenario_status is not None:
            message, values = scenario_status
            statuses.append({'level': messages.OK, 'name': f'{self.get_name()}: scenario', 'message': message,
                             'hardware_id': self.get_fully_qualified_name(), 'values': level_values(values)})
        self._diag_pub.publish(messages.diagnostic_array(self.stamp_ns(k + 1), [
            messages.diagnostic_status(s['name'], s['level'], s['message'], s['hardware_id'], s['values'])
            for s in statuses]))


def main(argv=None):
    """Console script `simulator` (and `loco-vib sim`): passes argv (with --ros-args) to rclpy."""
    limit_blas_threads()
    return spin_until_shutdown(list(sys.argv if argv is None else argv), 'simulator', SimulatorNode)


if __name__ == '__main__':
    sys.exit(main())
