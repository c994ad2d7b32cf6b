"""ROS 2 recorder node ``loco_vib_recorder``: records topics as serialized bytes into a rosbag2 MCAP bag.

Parameters:
  output (string, required)       bag directory to create (must not exist or be empty)
  topics (string[])               topics to record (relative names in the recorder's namespace, through its
                                  remap rules); empty = the catalogue's topics (loco_vib.topics:
                                  what the simulator and the monitor publish, in any namespace, with
                                  their types, plus /diagnostics, /clock and /parameter_events)
  duration_s (double, 0 = until stopped)   stop by itself this wall time after the first message
                                  arrives, s (DDS discovery of a publisher takes 0.03 s to over 3 s: a
                                  duration counted from start-up could end before anything arrived)
  max_bag_bytes (int, 0 = off)    stop once the bag's files hold this many bytes
  max_rate_hz (double, 0 = off)   per-topic rate limit: messages beyond it are dropped and counted
  min_free_bytes (int, 256 MiB)   stop cleanly (bag finished) when the disk has less free space
  split_max_bytes (int, 0 = off), split_max_duration_s (double, 0 = off)   file splitting
  discovery_period_s (double 0.5) how often the graph is polled for new topics, s
  queue_depth (int 2000)          subscription history depth and the writer queue length, messages

How: the graph is polled; each wanted topic is subscribed once it has a publisher, with ``raw=True``
(bytes, never deserialized) and a QoS matched to the publishers' offers (RELIABLE only if every
publisher offers it, TRANSIENT_LOCAL only if every publisher offers it; KEEP_LAST(queue_depth)).
Callbacks only enqueue; a writer thread owns the BagWriter, so the executor never blocks on disk.
Messages that do not fit in the full queue are counted as dropped and reported. SIGINT/SIGTERM
finish the bag (summary, metadata.yaml) before exit. log_time = receive time, publish_time = the
publisher's source timestamp (both ns, system clock). A write error (disk full) stops recording; the
file is closed as it is and metadata.yaml written from what is readable on disk, which is also the
count reported. The message class for a raw subscription is imported only for a type that the
ament index lists as an installed interface (never a module a peer names); the schema text comes
from the installed interface files (loco_vib.bag.msgdef).
"""
import gc
import importlib
import queue
import shutil
import sys
import threading
import time

import rclpy
import rclpy.exceptions
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from loco_vib.ros.node_main import (RCLError, StartupError, construct_node, rcl_reason, signal_stopped_context,
                                   wall_timer)
from loco_vib.ros.params import declare_specs
from loco_vib.sim.settings import SettingSpec
from rcl_interfaces.msg import ParameterDescriptor

from loco_vib.bag import BagError, BagWriter
from loco_vib.bag import msgdef
from loco_vib.bag.msgdef import MessageDefinitionError, ament_resource, split_type_name
from loco_vib.bag.qos import qos_profile
from loco_vib.topics import CATALOGUE, is_catalogue_topic

NODE_NAME = 'loco_vib_recorder'
FLUSH_PERIOD_S = 1.0
NS_PER_S = 1_000_000_000


def _string_array(node, name):
    """A STRING_ARRAY parameter declared without default: [] when not set."""
    try:
        return list(node.get_parameter(name).value or [])
    except rclpy.exceptions.ParameterUninitializedException:
        return []


def import_message_type(msg_type):
    """'pkg/msg/Type' -> the rclpy message class, for installed interfaces only.

    The type string comes from the graph, i.e. from any peer: it must name a message the ament index
    lists under ``rosidl_interfaces`` for an installed package; only then is ``pkg.msg`` imported.
    Raises LookupError naming what is wrong.
    """
    try:
        pkg, kind, name = split_type_name(msg_type)
    except MessageDefinitionError as exc:
        raise LookupError(str(exc)) from None
    if kind != 'msg':
        raise LookupError(f'{msg_type}: not a message type')
    try:
        interfaces = ament_resource('rosidl_interfaces', pkg)
    except LookupError:
        raise LookupError(f'{msg_type}: {pkg} is not an installed interface package') from None
    if f'msg/{name}.msg' not in interfaces.split() and f'msg/{name}.idl' not in interfaces.split():
        raise LookupError(f'{msg_type}: {pkg} has no message {name}')
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise LookupError(f'{msg_type}: Python bindings not installed ({exc})') from None


def _duration_dict(d):
    try:
        ns = d.nanoseconds
    except AttributeError:
        return None
    if ns >= 0x7FFFFFFFFFFFFFFF or ns < 0:
        return None  # infinite
    return {'sec': ns // NS_PER_S, 'nsec': ns % NS_PER_S}


def qos_to_dict(q):
    """rclpy QoSProfile -> loco_vib.bag.qos profile dict (v9 strings)."""
    def policy(value, default):
        try:
            return value.name.lower()
        except AttributeError:
            return default
    return qos_profile(reliability=policy(q.reliability, 'unknown'), durability=policy(q.durability, 'unknown'),
                       history=policy(q.history, 'unknown'), depth=q.depth,
                       liveliness=policy(q.liveliness, 'unknown'),
                       deadline=_duration_dict(q.deadline), lifespan=_duration_dict(q.lifespan),
                       liveliness_lease_duration=_duration_dict(q.liveliness_lease_duration),
                       avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)


def adapted_subscription_qos(offers, depth):
    """The subscription QoS matching every offer (rosbag2's rule) with a KEEP_LAST(depth) history.

    Returns (QoSProfile, warning text or None).
    """
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    warning = None
    if offers and not reliable and any(o.reliability == ReliabilityPolicy.RELIABLE for o in offers):
        warning = 'publishers offer mixed reliability; subscribing best effort'
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                     reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                     liveliness=LivelinessPolicy.AUTOMATIC)
    return qos, warning


RECORDER_SPECS = (
    SettingSpec('output', '', 'bag directory to create (must not exist or be empty), start-up only', read_only=True),
    SettingSpec('duration_s', 0.0, 'stop this wall time after the first message arrives (0 = until stopped), '
                'start-up only', 's', 0.0, 1e7,
                read_only=True),
    SettingSpec('max_bag_bytes', 0, 'stop recording once the bag holds this many bytes (0 = off), start-up only',
                'bytes', 0, 2 ** 62, read_only=True),
    SettingSpec('max_rate_hz', 0.0, 'per-topic rate limit; messages beyond it are dropped (0 = off), start-up only',
                'Hz', 0.0, 1e6, read_only=True),
    SettingSpec('min_free_bytes', 256 * 1024 * 1024, 'stop recording (bag finished) below this free disk space, '
                'start-up only', 'bytes', 0, 2 ** 62, read_only=True),
    SettingSpec('split_max_bytes', 0, 'start a new file beyond this size (0 = off), start-up only', 'bytes', 0,
                2 ** 62, read_only=True),
    SettingSpec('split_max_duration_s', 0.0, 'start a new file after this duration (0 = off), start-up only', 's',
                0.0, 1e7, read_only=True),
    SettingSpec('discovery_period_s', 0.5, 'how often the graph is polled for new topics, start-up only', 's',
                0.01, 60.0, read_only=True),
    SettingSpec('queue_depth', 2000, 'subscription depth and writer queue length, start-up only', 'messages', 1,
                1_000_000, read_only=True),
)


class RecorderNode(Node):
    """See the module docstring. Call ``stop()`` (idempotent) to finish the bag."""

    def __init__(self, parameter_overrides=None, **kwargs):
        super().__init__(NODE_NAME, parameter_overrides=parameter_overrides, **kwargs)
        v = declare_specs(self, RECORDER_SPECS)
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description='topics to record (empty = the topics and types loco_vib\'s simulator and monitor '
                        'publish, plus /diagnostics, /clock, /parameter_events), start-up only', read_only=True))
        output = v['output']
        self.topics_wanted = self._resolved(_string_array(self, 'topics'))
        self.duration_s = v['duration_s']
        split_bytes, split_s = v['split_max_bytes'], v['split_max_duration_s']
        period = v['discovery_period_s']
        self.queue_depth = v['queue_depth']
        self.max_bag_bytes, self.min_free_bytes = v['max_bag_bytes'], v['min_free_bytes']
        self.min_interval_ns = int(1e9 / v['max_rate_hz']) if v['max_rate_hz'] else 0
        if not output:
            raise StartupError('output: the bag directory is required (-p output:=DIR)')
        try:
            self.writer = BagWriter(output, split_max_bytes=split_bytes or None,
                                    split_max_duration_s=split_s or None)
        except (BagError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.output = self.writer.out_dir
        self._queue = queue.Queue(maxsize=self.queue_depth)
        self._subs = {}
        self.received = {}
        self.dropped = {}
        self.rate_limited = {}
        self.written = 0
        self.write_error = None
        self.stop_reason = None
        self._stopped = False
        msgdef.typestore()  # built once, before any subscription exists (and so before duration_s counts)
        # The start-up objects (rclpy, mcap, rosbags' typestore) never die: keep them out of the cyclic
        # collector, whose full passes over them otherwise pause the executor while streams arrive.
        gc.freeze()
        self.first_message_at = None        # time.monotonic() of the first message: duration_s counts from it
        self.done = threading.Event()
        self._writer_thread = threading.Thread(target=self._writer_loop, name='bag_writer', daemon=True)
        self._writer_thread.start()
        self._discovery_timer = wall_timer(self, period, self._discover)
        self._status_timer = wall_timer(self, 10.0, self._report_drops)
        self._last_dropped = 0
        self.get_logger().info(
            f'recording to {self.output} ('
            + ', '.join(self.topics_wanted or [t.name for t in CATALOGUE]) + ')')
        self._check_free_space()
        self._discover()

    def _resolved(self, topics):
        """The ``topics`` parameter's names as the graph knows them: a relative name in the recorder's
        namespace (``loco_vib/accel/bearing_left`` in /axle2 is /axle2/loco_vib/...; it was taken as
        /loco_vib/... and nothing was recorded), through the node's remap rules; a name ROS refuses is a
        StartupError naming it."""
        resolved = []
        for t in (t for t in topics if t):
            try:
                resolved.append(self.resolve_topic_name(t))
            except RCLError as exc:
                raise StartupError(f'topics: {t!r}: {rcl_reason(exc)}') from None
        return resolved

    # -- discovery ---------------------------------------------------------------------------------

    def _wanted(self, name, msg_type):
        return name in self.topics_wanted if self.topics_wanted else is_catalogue_topic(name, msg_type)

    def _discover(self):
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or not types or not self._wanted(name, types[0]):
                continue
            infos = [i for i in self.get_publishers_info_by_topic(name)
                     if not (i.node_name == self.get_name() and i.node_namespace == self.get_namespace())]
            if not infos:
                continue
            msg_type = types[0]
            try:
                cls = import_message_type(msg_type)
            except LookupError as exc:
                self.get_logger().warning(f'{name}: not recorded ({exc})')
                self._subs[name] = None
                continue
            offers = [i.qos_profile for i in infos]
            qos, warning = adapted_subscription_qos(offers, self.queue_depth)
            if warning:
                self.get_logger().warning(f'{name}: {warning}')
            self.received[name] = self.dropped[name] = self.rate_limited[name] = 0
            # Definition text and type hash now, before subscribing: the writer thread must not hold the
            # GIL for them (the first builds rosbags' typestore) while messages arrive.
            definition = msgdef.message_definition(msg_type, missing_ok=True)
            meta = {'type_hash': msgdef.type_hash(msg_type), 'message_definition': definition}
            if not self._put(('topic', name, msg_type, [qos_to_dict(o) for o in offers], meta)):
                return
            self._subs[name] = self.create_subscription(
                cls, name, self._make_callback(name), qos, raw=True)
            self.get_logger().info(f'recording {name} [{msg_type}] {qos.reliability.name.lower()}/'
                                   f'{qos.durability.name.lower()} from {len(infos)} publisher(s)')

    def _make_callback(self, name):
        put = self._queue.put_nowait
        clock = time.time_ns
        interval = self.min_interval_ns
        burst = max(NS_PER_S, interval)      # token bucket (credit in ns): bursts of up to 1 s worth
        bucket = {'credit': burst, 'last': None}

        def callback(raw, info):
            t = clock()
            if self.first_message_at is None:
                self.first_message_at = time.monotonic()
            self.received[name] += 1
            if interval:
                if bucket['last'] is not None:
                    bucket['credit'] = min(bucket['credit'] + t - bucket['last'], burst)
                bucket['last'] = t
                if bucket['credit'] < interval:
                    self.rate_limited[name] += 1
                    return
                bucket['credit'] -= interval
            pub = info.get('source_timestamp', t) if isinstance(info, dict) else t
            try:
                put(('msg', name, raw, t, pub))
            except queue.Full:
                self.dropped[name] += 1
        return callback

    def duration_elapsed(self):
        """True once duration_s (if set) has passed since the first message arrived."""
        return bool(self.duration_s) and self.first_message_at is not None \
            and time.monotonic() - self.first_message_at >= self.duration_s

    def _put(self, item):
        """Blocking put for control items, giving up if the writer thread has died."""
        while self._writer_thread.is_alive():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    # -- writer thread -----------------------------------------------------------------------------

    def _writer_loop(self):
        w = self.writer
        last_flush = time.monotonic()
        get = self._queue.get
        while True:
            try:
                item = get(timeout=0.2)
            except queue.Empty:
                item = None
            try:
                if item is None:
                    pass
                elif item[0] == 'msg':
                    w.write(item[1], item[2], item[3], item[4])
                    if self.max_bag_bytes and w.bytes_written >= self.max_bag_bytes:
                        self._stop_by(f'max_bag_bytes ({self.max_bag_bytes} bytes) reached')
                        return
                elif item[0] == 'topic':
                    w.add_topic(item[1], item[2], item[3], **item[4])
                elif item[0] == 'stop':
                    return
                now = time.monotonic()
                if now - last_flush >= FLUSH_PERIOD_S:
                    w.flush()
                    last_flush = now
                    if not self._check_free_space():
                        return
            except Exception as exc:  # noqa: BLE001 - disk full etc.: stop recording, keep the node alive to report
                self.write_error = f'{type(exc).__name__}: {exc}'
                self.done.set()
                return

    def _stop_by(self, reason):
        self.stop_reason = reason
        self.get_logger().warning(f'stopping: {reason}')
        self.done.set()

    def _check_free_space(self):
        """False (and stop) when the bag's disk has less than min_free_bytes free."""
        free = shutil.disk_usage(self.output).free
        if free < self.min_free_bytes:
            self._stop_by(f'free disk space {free} bytes is below min_free_bytes ({self.min_free_bytes} bytes)')
            return False
        return True

    def _report_drops(self):
        total = sum(self.dropped.values())
        if total > self._last_dropped:
            self.get_logger().warning(f'dropped {total - self._last_dropped} messages in the last 10 s '
                                      f'(writer queue full): {self.dropped}')
            self._last_dropped = total

    def stop(self):
        """Stop subscribing, write everything queued, close the bag. Returns a summary dict."""
        if not self._stopped:
            self._stopped = True
            for sub in self._subs.values():
                if sub is not None:
                    self.destroy_subscription(sub)
            self._put(('stop',))
            self._writer_thread.join()
            self._close_writer()
        return self.summary()

    def _close_writer(self):
        """Finish the bag; after a write error keep what is on disk readable and count it."""
        if self.write_error is None:
            try:
                self.writer.close()
                self.written = self.writer.messages_on_disk
                return
            except Exception as exc:  # noqa: BLE001 - e.g. the summary does not fit on a full disk
                self.write_error = f'{type(exc).__name__}: {exc}'
        try:
            self.written = self.writer.close_after_error()
        except Exception as exc:  # noqa: BLE001
            self.written = self.writer.messages_on_disk
            self.write_error += f'; {exc}'

    def summary(self):
        return {'output': self.output, 'received': dict(self.received), 'dropped': dict(self.dropped),
                'rate_limited': dict(self.rate_limited), 'written': self.written, 'files': self.writer.files,
                'error': self.write_error, 'stop_reason': self.stop_reason}


def run(argv, parameter_overrides=None, prog=NODE_NAME):
    """Run the recorder until SIGINT/SIGTERM or duration_s after the first message; returns the exit
    code (2 = bad input)."""
    with signal_stopped_context(argv, prog=prog) as (context, stop):
        node = construct_node(prog, lambda: RecorderNode(parameter_overrides=parameter_overrides, context=context))
        if node is None:
            return 2
        try:
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            crash = None
            try:
                while not (stop.is_set() or node.done.is_set() or node.duration_elapsed()) and context.ok():
                    executor.spin_once(timeout_sec=0.1)
            except Exception as exc:  # noqa: BLE001 - whatever happens, finish the bag first
                crash = f'{type(exc).__name__}: {exc}'
            summary = node.stop()
            if crash:
                summary['error'] = summary['error'] or crash
            total_dropped = sum(summary['dropped'].values())
            print(f'{prog}: wrote {summary["written"]} messages to {summary["output"]} '
                  f'({len(summary["files"])} file(s)); dropped {total_dropped}', file=sys.stderr)
            for name in sorted(summary['received']):
                limited = summary['rate_limited'][name]
                print(f'  {name}: received {summary["received"][name]}, dropped {summary["dropped"][name]}'
                      + (f', over max_rate_hz {limited}' if limited else ''), file=sys.stderr)
            if summary['stop_reason']:
                print(f'{prog}: stopped: {summary["stop_reason"]}', file=sys.stderr)
            if summary['error']:
                print(f'{prog}: recording stopped by an error: {summary["error"]}', file=sys.stderr)
                return 1
            return 0
        finally:
            node.destroy_node()


def main(argv=None):
    """Console script `recorder`: ``recorder --ros-args -p output:=bags/run1``."""
    return run(list(sys.argv if argv is None else argv), prog='recorder')


if __name__ == '__main__':
    sys.exit(main())
