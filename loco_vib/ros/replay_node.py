"""ROS 2 replay node ``loco_vib_replay``: publishes the serialized messages of a bag with their timing.

Parameters:
  bag (string, required)        bag directory (with or without metadata.yaml) or a bare .mcap file
  rate (double 1.0)             playback speed factor (2.0 = twice as fast), > 0
  loop (bool false)             start again at the end
  start_offset_s (double 0.0)   skip this much bag time from the first message, s
  topics (string[])             topics to play (empty = all)
  publish_clock (bool false)    publish rosgraph_msgs/Clock on /clock with the bag's time (a recorded
                                /clock is then not replayed), at clock_rate_hz
  clock_rate_hz (double 100.0)
  wait_for_subscribers_s (double 0.0)  before starting, wait up to this long until every publisher
                                has a matched subscription (useful for tests and pipelines)
  queue_depth (int 100)         minimum publisher history depth
  report_file (string '')       write the timing report (JSON) here at the end
Services: ~/pause, ~/resume (std_srvs/Trigger).

Message k (bag log time T_k) is sent at wall time W_0 + (T_k - T_0) / rate (+ time spent paused),
where T_0 is the first played log time and W_0 the start. The send error is measured per message
(actual send time minus scheduled time) and reported (mean, p50, p99, max). Topic names go through
ROS remapping (``--ros-args -r /old:=/new``). Each topic is published with the recorded QoS: RELIABLE
if every recorded offer was, TRANSIENT_LOCAL if every one was, else BEST_EFFORT/VOLATILE; topics
with no recorded QoS use RELIABLE/VOLATILE (rosbag2's default).
"""
import gc
import json
import math
import sys
import threading
import time

import numpy as np
import rclpy
import rclpy.exceptions
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from loco_vib.ros.node_main import StartupError, construct_node, signal_stopped_context
from loco_vib.ros.params import declare_specs
from loco_vib.ros.topic_qos import rclpy_qos
from loco_vib.sim.settings import SettingSpec
from rcl_interfaces.msg import ParameterDescriptor
from loco_vib.bag import BagError, open_bag
from loco_vib.outputs import OutputError, check_writable, output_file
from loco_vib.topics import CLOCK
from loco_vib.topics.cdr import encode_clock
from loco_vib.ros.recorder_node import import_message_type

NODE_NAME = 'loco_vib_replay'
NS_PER_S = 1_000_000_000
MAX_SLEEP_S = 0.05  # the player wakes at least this often to notice pause/stop
READ_AHEAD = 1000  # messages read ahead of the schedule
SCHEDULE_LOG_MAX = 10000  # per-message schedule entries kept for the report


def _string_array(node, name):
    """A STRING_ARRAY parameter declared without default: [] when not set."""
    try:
        return list(node.get_parameter(name).value or [])
    except rclpy.exceptions.ParameterUninitializedException:
        return []


def playback_qos(profiles, min_depth):
    """Publisher QoS for a topic from its recorded offers (list of loco_vib.bag.qos dicts)."""
    if not profiles:
        return QoSProfile(depth=max(10, min_depth), history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    reliable = all(p['reliability'] == 'reliable' for p in profiles)
    latched = all(p['durability'] == 'transient_local' for p in profiles)
    depth = max([p['depth'] for p in profiles] + [min_depth])
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class TimingStats:
    """Send-time error (actual - scheduled), s: count, mean, min and max over every message; the
    percentiles over the most recent ``window`` messages (a bounded buffer: a replay may loop for days)."""

    def __init__(self, window=100_000):
        self._buf = np.empty(int(window))
        self._n = 0
        self._sum = 0.0
        self._min = math.inf
        self._max = -math.inf

    def add(self, err_s):
        self._buf[self._n % self._buf.size] = err_s
        self._n += 1
        self._sum += err_s
        self._min = min(self._min, err_s)
        self._max = max(self._max, err_s)

    def report(self):
        if not self._n:
            return {'messages': 0}
        recent = self._buf[:min(self._n, self._buf.size)]
        return {'messages': self._n, 'mean_s': self._sum / self._n, 'p50_s': float(np.percentile(recent, 50)),
                'p99_s': float(np.percentile(recent, 99)), 'max_s': float(self._max), 'min_s': float(self._min),
                'percentiles_over_messages': int(recent.size)}


REPLAY_SPECS = (
    SettingSpec('bag', '', 'bag directory or .mcap file to play, start-up only', read_only=True),
    SettingSpec('rate', 1.0, 'playback rate (1 = original timing), start-up only', '1', 0.001, 1000.0, read_only=True),
    SettingSpec('loop', False, 'play the bag again and again, start-up only', read_only=True),
    SettingSpec('start_offset_s', 0.0, 'skip this much of the bag, start-up only', 's', 0.0, 1e9, read_only=True),
    SettingSpec('publish_clock', False, 'publish /clock from the bag time, start-up only', read_only=True),
    SettingSpec('clock_rate_hz', 100.0, '/clock publishing rate, start-up only', 'Hz', 0.1, 10000.0, read_only=True),
    SettingSpec('wait_for_subscribers_s', 0.0, 'wait this long for subscribers before playing, start-up only', 's',
                0.0, 3600.0, read_only=True),
    SettingSpec('queue_depth', 100, 'publisher history depth, start-up only', 'messages', 1, 100000, read_only=True),
    SettingSpec('report_file', '', 'write a JSON timing report here at the end (empty = none), start-up only',
                read_only=True),
)


class ReplayNode(Node):
    """See the module docstring. ``start()`` launches the player thread; ``finished`` is set at the end."""

    def __init__(self, parameter_overrides=None, **kwargs):
        super().__init__(NODE_NAME, parameter_overrides=parameter_overrides, **kwargs)
        v = declare_specs(self, REPLAY_SPECS)
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description='topics to play (empty = all), start-up only', read_only=True))
        self.rate = v['rate']
        self.loop = v['loop']
        self.start_offset_ns = int(v['start_offset_s'] * NS_PER_S)
        self.publish_clock = v['publish_clock']
        self.wait_for_subscribers_s = v['wait_for_subscribers_s']
        self.report_file = v['report_file']
        if self.report_file:      # written at the end: refused now, not after the whole (looping) playback
            try:
                check_writable(self.report_file)
            except OutputError as exc:
                raise StartupError(f'report_file {exc}') from None
        self.bag_warnings = []
        self.bag = self._open_bag(v['bag'])
        if self.start_offset_ns > self.bag.duration_ns:
            raise StartupError(f"start_offset_s: {v['start_offset_s']:g} s is past the bag's end (its messages "
                               f'span {self.bag.duration_ns / NS_PER_S:.3f} s)')
        topics = [t if t.startswith('/') else '/' + t for t in _string_array(self, 'topics') if t]
        self._pubs = self._make_topic_publishers(v['bag'], self._selected_topics(topics), v['queue_depth'])
        self._clock_pub = None
        if self.publish_clock:
            from rosgraph_msgs.msg import Clock
            # the catalogue's offer, as the simulator's /clock (transient local): a subscriber written
            # for the live simulator's clock gets the replay's too
            self._clock_pub = self.create_publisher(Clock, CLOCK.name, rclpy_qos(CLOCK))
            self._clock_period_s = 1.0 / v['clock_rate_hz']
            encode_clock(0)  # builds rosbags' typestore now, not at the first /clock of the playback
        gc.freeze()  # start-up objects stay: no full collector passes over them during playback
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self._lock = threading.Lock()
        self._paused = False
        self._pause_started = None
        self._paused_total_s = 0.0
        self._stop = threading.Event()
        self.finished = threading.Event()
        self.timing = TimingStats()
        self.published = {name: 0 for name in self._pubs}
        self.schedule = []  # (loop, topic, log_time_ns, scheduled_s, sent_s) since the start of each loop
        self.loops = 0
        self.error = None
        self._thread = threading.Thread(target=self._play, name='player', daemon=True)
        played = sum(self.bag.topics[t].message_count for t in self._pubs)      # of the topics played
        self.get_logger().info(f'playing {self.bag.path}: {len(self._pubs)} of {len(self.bag.topics)} topics, '
                               f'{played} messages, {self.bag.duration_ns / NS_PER_S:.3f} s at rate {self.rate:g}'
                               + (' (loop)' if self.loop else ''))

    def _open_bag(self, path):
        """The bag at ``path`` (required), with at least one topic; any problem is a StartupError."""
        if not path:
            raise StartupError('bag: the bag to play is required (-p bag:=PATH)')
        try:
            bag = open_bag(path, warn=self._bag_warning)
        except BagError as exc:
            raise StartupError(str(exc)) from None
        if not bag.topics:
            raise StartupError(f'{path}: the bag has no topics')
        return bag

    def _selected_topics(self, topics):
        """The topics to play: ``topics`` (each must be in the bag) or all of the bag's, without /clock
        when the node publishes its own."""
        missing = [t for t in topics if t not in self.bag.topics]
        if missing:
            raise StartupError(f'topics: {", ".join(missing)} not in the bag (it has '
                               f'{", ".join(sorted(self.bag.topics))})')
        selected = topics or sorted(self.bag.topics)
        if self.publish_clock:
            selected = [t for t in selected if t != CLOCK.name]
        return selected

    def _make_topic_publishers(self, path, selected, depth):
        """A publisher per selected topic with an installed message type, at the QoS the bag recorded
        (history ``depth``); a topic without one is skipped with a warning, none at all a StartupError."""
        pubs = {}
        for name in selected:
            info = self.bag.topics[name]
            try:
                cls = import_message_type(info.msg_type)
            except LookupError as exc:  # only installed interfaces are imported, whatever the bag says
                self.get_logger().warning(f'{name}: not played ({exc})')
                continue
            pubs[name] = self.create_publisher(cls, name, playback_qos(info.qos_profiles, depth))
        if not pubs:
            raise StartupError(f'{path}: none of the selected topics has an installed message type')
        return pubs

    def _bag_warning(self, text):
        self.bag_warnings.append(text)
        self.get_logger().warning(text)

    # -- services ----------------------------------------------------------------------------------

    def _on_pause(self, request, response):
        with self._lock:
            if self._paused:
                response.success, response.message = False, 'already paused'
            else:
                self._paused = True
                self._pause_started = time.monotonic()
                response.success, response.message = True, 'paused'
        return response

    def _on_resume(self, request, response):
        with self._lock:
            if not self._paused:
                response.success, response.message = False, 'not paused'
            else:
                self._paused = False
                self._paused_total_s += time.monotonic() - self._pause_started
                self._pause_started = None
                response.success, response.message = True, 'resumed'
        return response

    @property
    def paused(self):
        return self._paused

    # -- player ------------------------------------------------------------------------------------

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)

    def _wait_for_subscribers(self):
        deadline = time.monotonic() + self.wait_for_subscribers_s
        pubs = list(self._pubs.values()) + ([self._clock_pub] if self._clock_pub else [])
        while time.monotonic() < deadline and not self._stop.is_set():
            if all(p.get_subscription_count() > 0 for p in pubs):
                return
            time.sleep(0.02)
        missing = [p.topic_name for p in pubs if p.get_subscription_count() == 0]
        if missing:
            self.get_logger().warning(f'starting without subscribers on {", ".join(missing)}')

    def _play(self):
        try:
            if self.wait_for_subscribers_s > 0:
                self._wait_for_subscribers()
            while not self._stop.is_set():
                self._play_once()
                self.loops += 1
                if not self.loop or self._stop.is_set():
                    break
            for pub in self._pubs.values():
                if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                    pub.wait_for_all_acked(Duration(seconds=2.0))
        except Exception as exc:  # noqa: BLE001 - reported by the main loop
            self.error = f'{type(exc).__name__}: {exc}'
        finally:
            self.finished.set()

    def _sleep_until(self, target_fn):
        """Sleep until monotonic time target_fn() (re-evaluated: pausing moves it); False if stopped."""
        while not self._stop.is_set():
            if self._paused:
                time.sleep(0.01)
                continue
            left = target_fn() - time.monotonic()
            if left <= 0:
                return True
            time.sleep(min(left, MAX_SLEEP_S))
        return False

    def _prefetched(self, t0):
        """The bag's messages from log time t0, read ahead by a thread (chunk decompression happens
        off the publishing thread's schedule; zstd releases the GIL)."""
        import queue
        q = queue.Queue(maxsize=READ_AHEAD)
        done = object()
        failure = []

        def reader():
            try:
                for topic, _, log_time, raw in self.bag.messages(topics=list(self._pubs), start_time_ns=t0):
                    while not self._stop.is_set():
                        try:
                            q.put((topic, log_time, raw), timeout=0.1)
                            break
                        except queue.Full:
                            continue
                    if self._stop.is_set():
                        return
            except Exception as exc:  # noqa: BLE001 - re-raised in the player thread
                failure.append(exc)
            finally:
                while True:
                    try:
                        q.put(done, timeout=0.1)
                        return
                    except queue.Full:
                        if self._stop.is_set():
                            return

        thread = threading.Thread(target=reader, name='bag_reader', daemon=True)
        thread.start()
        try:
            while True:
                try:
                    item = q.get(timeout=0.1)
                except queue.Empty:
                    if self._stop.is_set():
                        return
                    continue
                if item is done:
                    break
                yield item
            if failure:
                raise failure[0]
        finally:
            thread.join(1.0)

    def _play_once(self):
        t0 = self.bag.start_time_ns + self.start_offset_ns
        wall0 = time.monotonic()
        with self._lock:
            pause_base = self._paused_total_s
        rate = self.rate

        def scheduled(log_time):
            return wall0 + (log_time - t0) / NS_PER_S / rate + (self._paused_total_s - pause_base)

        # /clock ticks are virtual messages every clock_period_s of wall time (= rate x that of bag time)
        clock_step_ns = int(self._clock_period_s * rate * NS_PER_S) if self._clock_pub is not None else 0
        next_clock = t0
        for topic, log_time, raw in self._prefetched(t0):
            while clock_step_ns and next_clock <= log_time:
                tick = next_clock
                if not self._sleep_until(lambda: scheduled(tick)):
                    return
                self._clock_pub.publish(encode_clock(max(tick, 0)))
                next_clock += clock_step_ns
            if not self._sleep_until(lambda: scheduled(log_time)):
                return
            self._pubs[topic].publish(raw)
            sent = time.monotonic()
            due = scheduled(log_time)
            self.timing.add(sent - due)
            if len(self.schedule) < SCHEDULE_LOG_MAX:
                self.schedule.append((self.loops, topic, log_time, due - wall0, sent - wall0))
            self.published[topic] += 1

    def report(self):
        rep = {'bag': self.bag.path, 'rate': self.rate, 'loops': self.loops, 'published': dict(self.published),
               'timing_error': self.timing.report(), 'bag_warnings': list(self.bag_warnings), 'error': self.error,
               'schedule': [{'loop': lp, 'topic': tp, 'log_time_ns': lt, 'scheduled_s': due, 'sent_s': sent}
                            for lp, tp, lt, due, sent in self.schedule]}
        return rep


def run(argv, parameter_overrides=None, prog=NODE_NAME):
    """Run the player until the bag ends (unless loop), SIGINT or SIGTERM; returns the exit code."""
    with signal_stopped_context(argv, prog=prog) as (context, stop):
        node = construct_node(prog, lambda: ReplayNode(parameter_overrides=parameter_overrides, context=context))
        if node is None:
            return 2
        try:
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            node.start()
            while not stop.is_set() and not node.finished.is_set() and context.ok():
                executor.spin_once(timeout_sec=0.05)
            node.stop()
            rep = node.report()
            t = rep['timing_error']
            n_pub = sum(rep['published'].values())
            line = f'{prog}: published {n_pub} messages'
            if t.get('messages'):
                line += (f'; send time error vs schedule: mean {t["mean_s"] * 1e3:.3f} ms, '
                         f'p50 {t["p50_s"] * 1e3:.3f} ms, p99 {t["p99_s"] * 1e3:.3f} ms, max {t["max_s"] * 1e3:.3f} ms')
            print(line, file=sys.stderr)
            if node.report_file:
                try:
                    with output_file(node.report_file) as tmp, open(tmp, 'w', encoding='utf-8') as f:
                        json.dump(rep, f, indent=1)
                except OutputError as exc:           # e.g. the disk filled during the playback
                    print(f'{prog}: report_file {exc}', file=sys.stderr)
                    return 1
            if rep['error']:
                print(f'{prog}: playback stopped by an error: {rep["error"]}', file=sys.stderr)
                return 1
            return 0
        finally:
            node.bag.close()
            node.destroy_node()


def main(argv=None):
    """Console script `replay`: ``replay --ros-args -p bag:=bags/run1 -p rate:=2.0``."""
    return run(list(sys.argv if argv is None else argv), prog='replay')


if __name__ == '__main__':
    sys.exit(main())
