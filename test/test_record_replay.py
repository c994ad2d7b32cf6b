"""Recorder and replay nodes on a real ROS graph (separate processes), checked with rosbags.

ROS domains 70-79 belong to this file. Run as a script, this file is the test publisher:
``python test/test_record_replay.py publish --count N --period S`` publishes numbered blocks whose
content the tests can recompute (see ``expected_accel``).
"""
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))

T0_NS = 1_765_000_000_000_000_000
N_SAMPLES = 200
RATE_HZ = 20000.0
TOPIC_BE = '/loco_vib/accel/p_best_effort'
TOPIC_REL = '/loco_vib/accel/p_reliable'
TOPIC_OTHER = '/not_ours/chatter'
TOPIC_JUNK = '/loco_vib/junk'                       # a loco_vib name no loco_vib node publishes
TOPIC_WRONG_TYPE = '/loco_vib/accel/p_wrong_type'   # an accel name with a type the simulator never uses
DOMAIN = 70


def expected_accel(k):
    """The (N_SAMPLES, 3) block number k, m/s² (exact in float32)."""
    return (k + np.arange(N_SAMPLES)[:, None] / 8.0 + np.array([0.0, 0.25, 0.5])).astype(np.float32)


def publisher_main(argv):
    """Test publisher: waits for a subscriber on each stream topic, then publishes ``count`` blocks."""
    import argparse

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import String

    from loco_vib.topics import cdr

    ap = argparse.ArgumentParser()
    ap.add_argument('--count', type=int, default=20)
    ap.add_argument('--period', type=float, default=0.02)
    ap.add_argument('--wait', type=float, default=30.0)
    ap.add_argument('--forever', action='store_true')
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('test_publisher')
    be = node.create_publisher(PointCloud2, TOPIC_BE, qos_profile_sensor_data)
    rel = node.create_publisher(PointCloud2, TOPIC_REL, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    clock = node.create_publisher(Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                               durability=DurabilityPolicy.TRANSIENT_LOCAL))
    diag = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    other = node.create_publisher(String, TOPIC_OTHER, 10)
    junk = [node.create_publisher(String, t, 10) for t in (TOPIC_JUNK, TOPIC_WRONG_TYPE)]
    deadline = time.monotonic() + a.wait
    while time.monotonic() < deadline and not rel.get_subscription_count():
        rclpy.spin_once(node, timeout_sec=0.05)
    deadline = time.monotonic() + 2.0  # the others match in the same discovery pass, if recorded at all
    while time.monotonic() < deadline and not (be.get_subscription_count() and clock.get_subscription_count()
                                               and diag.get_subscription_count()):
        rclpy.spin_once(node, timeout_sec=0.05)
    k = 0
    while a.forever or k < a.count:
        stamp = T0_NS + k * 10_000_000
        acc = expected_accel(k)
        # best-effort stream: our own CDR bytes; reliable stream: an rclpy message (Fast CDR serializer)
        be.publish(cdr.encode_accel_block('p_best_effort', stamp, RATE_HZ, acc))
        msg = PointCloud2()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10**9)
        msg.header.frame_id = 'p_reliable'
        msg.height, msg.width, msg.point_step, msg.row_step = 1, N_SAMPLES, 16, 16 * N_SAMPLES
        msg.fields = [PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate('t ax ay az'.split())]
        block = np.empty((N_SAMPLES, 4), '<f4')
        block[:, 0] = np.arange(N_SAMPLES) / RATE_HZ
        block[:, 1:] = acc
        msg.data.frombytes(block.tobytes())
        msg.is_dense = True
        rel.publish(msg)
        clock.publish(cdr.encode_clock(stamp - T0_NS))
        if k % 5 == 0:
            diag.publish(cdr.encode_diagnostic_array(stamp, [{'level': k % 4, 'name': f'block {k}',
                                                              'values': {'k': str(k)}}]))
            other.publish(String(data=f'chatter {k}'))
            for j in junk:
                j.publish(String(data='x' * 100_000))
        k += 1
        t_end = time.monotonic() + a.period
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=max(0.0, t_end - time.monotonic()))
    rel.wait_for_all_acked(rclpy.duration.Duration(seconds=3.0))
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__' and len(sys.argv) > 1 and sys.argv[1] == 'publish':
    sys.exit(publisher_main(sys.argv[2:]))

# ---------------------------------------------------------------------------------------------------
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from rosbags.rosbag2 import Reader as RosbagsReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from foxglove_reader import check_against_rosbags  # noqa: E402
from loco_vib.bag import BagWriter, open_bag
from loco_vib.topics import cdr  # noqa: E402
from loco_vib.bag.qos import qos_profile  # noqa: E402
from ros_harness import RELIABLE_QOS, SENSOR_QOS, RosGraph  # noqa: E402

TS = get_typestore(Stores.ROS2_JAZZY)
HERE = Path(__file__).resolve()


@pytest.fixture(scope='module')
def graph():
    with RosGraph(DOMAIN) as g:
        yield g


def _publisher(graph, count, period=0.02, forever=False, name=None):
    cmd = ['python', str(HERE), 'publish', '--count', str(count), '--period', str(period)]
    return graph.start(cmd + (['--forever'] if forever else []), name=name)


def _wait_exit(proc, timeout):
    deadline = time.monotonic() + timeout
    while proc.alive and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not proc.alive, f'{proc.name} still running after {timeout} s\n{proc.stderr[-3000:]}'
    return proc.returncode


def _decode_blocks(msgs):
    """{block index k: accel} from raw PointCloud2 messages, checking each block's content."""
    out = {}
    for raw in msgs:
        stamp, frame, t, acc = cdr.decode_accel_block(bytes(raw))
        k = (stamp - T0_NS) // 10_000_000
        np.testing.assert_array_equal(acc, expected_accel(k).astype(np.float64))
        np.testing.assert_allclose(t, np.arange(N_SAMPLES) / RATE_HZ, rtol=1e-6)
        out[k] = frame
    return out


def test_record_sigterm_then_rosbags_reads_everything(graph, tmp_path):
    out = tmp_path / 'rec'
    count = 40
    rec = graph.start(['recorder', '--ros-args', '-p', f'output:={out}', '-p', 'discovery_period_s:=0.1',
                       '-r', '__node:=loco_vib_recorder'], name='recorder_a')
    pub = _publisher(graph, count)
    assert _wait_exit(pub, 40) == 0, pub.stderr
    graph.wait_until(lambda: 'wrote' in rec.stderr or rec.alive, 1, 'recorder alive', rec)
    rec.popen.send_signal(signal.SIGTERM)
    assert _wait_exit(rec, 20) == 0, rec.stderr
    assert 'dropped 0' in rec.stderr, rec.stderr
    assert sorted(os.listdir(out)) == ['metadata.yaml', 'rec_0.mcap']

    with RosbagsReader(out) as r:
        conns = {c.topic: c for c in r.connections}
        by_topic = {}
        for c, t, raw in r.messages():
            TS.deserialize_cdr(raw, c.msgtype)
            by_topic.setdefault(c.topic, []).append((t, bytes(raw)))
    # default selection: what loco_vib's nodes publish (name and type) + /clock + /diagnostics
    # (+ /parameter_events); not other topics, not loco_vib-looking names with other types
    assert {TOPIC_BE, TOPIC_REL, '/clock', '/diagnostics'} <= set(conns)
    assert TOPIC_OTHER not in conns and TOPIC_JUNK not in conns and TOPIC_WRONG_TYPE not in conns
    assert set(conns) <= {TOPIC_BE, TOPIC_REL, '/clock', '/diagnostics', '/parameter_events'}
    # the reliable stream is complete and exact; the best-effort one is exact where present
    rel = _decode_blocks(raw for _, raw in by_topic[TOPIC_REL])
    assert sorted(rel) == list(range(count)) and set(rel.values()) == {'p_reliable'}
    be = _decode_blocks(raw for _, raw in by_topic[TOPIC_BE])
    assert len(be) >= count // 2
    assert len(by_topic['/diagnostics']) == count // 5
    # recorded QoS = the publishers' offers; type hash from the installed type description
    assert [q.reliability.name for q in conns[TOPIC_BE].ext.offered_qos_profiles] == ['BEST_EFFORT']
    assert [q.reliability.name for q in conns[TOPIC_REL].ext.offered_qos_profiles] == ['RELIABLE']
    # DDS discovery does not carry history/depth: recorded as unknown/0, exactly what rosbag2 records
    assert conns[TOPIC_REL].ext.offered_qos_profiles[0].history.name == 'UNKNOWN'
    assert conns['/clock'].ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
    for c in conns.values():
        assert c.digest == TS.hash_rihs01(c.msgtype)
    # the recorder's bag opens in Foxglove: every message decodes through the app's reading path
    check_against_rosbags(out)
    assert f'wrote {sum(len(v) for v in by_topic.values())} messages' in rec.stderr
    # log time = receive time, publish time = source timestamp: publish <= log, both wall clock
    with open_bag(out) as bag:
        for topic, _, log_t, raw, pub_t in bag.messages(topics=[TOPIC_REL], with_publish_time=True):
            assert 0 <= log_t - pub_t < 5 * 10**9
            assert abs(log_t - time.time_ns()) < 600 * 10**9


def test_recorder_hard_kill_then_repair(graph, tmp_path):
    out = tmp_path / 'killed'
    rec = graph.start(['recorder', '--ros-args', '-p', f'output:={out}', '-p', 'discovery_period_s:=0.1',
                       '-p', f'topics:=[{TOPIC_REL}]'], name='recorder_k')
    pub = _publisher(graph, 0, period=0.01, forever=True, name='pub_forever')
    mcap = out / 'killed_0.mcap'
    # wait until at least two chunks went to disk (flushed at least once per second)
    graph.wait_until(lambda: mcap.exists() and mcap.stat().st_size > 20_000, 30, 'flushed chunks', rec)
    os.kill(rec.pid, signal.SIGKILL)
    _wait_exit(rec, 10)
    pub.stop()
    assert not (out / 'metadata.yaml').exists()
    with pytest.warns(Warning, match='no summary'):
        bag = open_bag(out)
    with bag:
        assert list(bag.topics) == [TOPIC_REL]
        blocks = _decode_blocks(raw for *_, raw in bag.messages())
    assert len(blocks) > 0 and sorted(blocks) == list(range(min(blocks), min(blocks) + len(blocks)))
    res = graph.run(['loco-vib', 'bag', 'repair', str(out)])
    assert res.returncode == 0 and 'rewrote' in res.stdout, res.stderr
    with RosbagsReader(out) as r:
        assert r.message_count == len(blocks)
        assert sorted(_decode_blocks(raw for _, _, raw in r.messages())) == sorted(blocks)


def _synthetic_bag(path, n=30, dt_ns=20_000_000):
    """Bag with a reliable accel topic, a best-effort one and /clock; message k at T0 + k*dt."""
    with BagWriter(path) as w:
        w.add_topic(TOPIC_REL, 'sensor_msgs/msg/PointCloud2', [qos_profile('reliable', depth=100)])
        w.add_topic(TOPIC_BE, 'sensor_msgs/msg/PointCloud2', [qos_profile('best_effort', depth=5)])
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [qos_profile('reliable', 'transient_local', depth=1)])
        for k in range(n):
            stamp = T0_NS + k * 10_000_000
            t = T0_NS + k * dt_ns
            w.write(TOPIC_REL, cdr.encode_accel_block('p_reliable', stamp, RATE_HZ, expected_accel(k)), t)
            w.write(TOPIC_BE, cdr.encode_accel_block('p_best_effort', stamp, RATE_HZ, expected_accel(k)), t + 1000)
            w.write('/clock', cdr.encode_clock(stamp - T0_NS), t + 2000)
    return n, dt_ns


def test_replay_timing_remap_and_qos(graph, tmp_path):
    bag = tmp_path / 'syn'
    n, dt_ns = _synthetic_bag(bag)
    report = tmp_path / 'report.json'
    rate = 2.0
    sub = graph.subscribe('/remapped', PointCloud2, qos=RELIABLE_QOS)
    sub_be = graph.subscribe(TOPIC_BE, PointCloud2, qos=SENSOR_QOS)
    arrivals = []
    # arrival times: wrap the harness collector's callback (it has no timestamps of its own)
    sub._sub.callback = lambda msg, a=arrivals, s=sub: (a.append(time.monotonic()), s._on_msg(msg))
    proc = graph.start(['replay', '--ros-args', '-p', f'bag:={bag}', '-p', f'rate:={rate}',
                        '-p', 'wait_for_subscribers_s:=20.0', '-p', f'report_file:={report}',
                        '-p', f'topics:=[{TOPIC_REL},{TOPIC_BE}]', '-r', f'{TOPIC_REL}:=/remapped'], name='replay_t')
    msgs = sub.wait_for(n, timeout=40, process=proc)
    assert _wait_exit(proc, 20) == 0, proc.stderr
    # every message, in order, byte-for-byte the recorded payload (raw publish, no re-encoding)
    blocks = _decode_blocks(_serialize(m) for m in msgs)
    assert list(blocks) == list(range(n))
    rep = json.loads(report.read_text())
    assert rep['published'] == {TOPIC_REL: n, TOPIC_BE: n}  # the selected topics only (no /clock)
    timing = rep['timing_error']
    assert timing['messages'] == 2 * n and timing['min_s'] >= 0.0  # never sent before its scheduled time
    # the schedule is the bag's relative log time / rate (recomputed here from the bag), never sent early
    with open_bag(bag) as b:
        log_times = [(tp, t) for tp, _, t, _ in b.messages(topics=[TOPIC_REL, TOPIC_BE])]
    sched = rep['schedule']
    assert [(e['topic'], e['log_time_ns']) for e in sched] == log_times
    for e in sched:
        assert e['scheduled_s'] == pytest.approx((e['log_time_ns'] - log_times[0][1]) / 1e9 / rate, abs=1e-6)
        assert e['sent_s'] >= e['scheduled_s']
    # and the subscriber sees the spacing (loose: only catches a player that ignores timing altogether)
    assert arrivals[-1] - arrivals[0] >= 0.5 * (n - 1) * dt_ns / 1e9 / rate
    sub.destroy()
    sub_be.destroy()


def _serialize(msg):
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


def test_replay_clock_offset_pause_resume_loop(graph, tmp_path):
    bag = tmp_path / 'syn2'
    n, dt_ns = _synthetic_bag(bag, n=20, dt_ns=50_000_000)
    from rosgraph_msgs.msg import Clock
    clock = graph.subscribe('/clock', Clock, qos=RELIABLE_QOS)
    sub = graph.subscribe(TOPIC_REL, PointCloud2, qos=RELIABLE_QOS)
    sub_be = graph.subscribe(TOPIC_BE, PointCloud2, qos=SENSOR_QOS)  # wait_for_subscribers waits for every topic
    offset_blocks = 5
    proc = graph.start(['replay', '--ros-args', '-p', f'bag:={bag}', '-p', 'loop:=true', '-p', 'publish_clock:=true',
                        '-p', 'clock_rate_hz:=50.0', '-p', f'start_offset_s:={offset_blocks * dt_ns / 1e9}',
                        '-p', 'wait_for_subscribers_s:=20.0', '-p', f'topics:=[{TOPIC_REL},{TOPIC_BE}]'],
                       name='replay_loop')
    first = sub.wait_for(3, timeout=40, process=proc)
    assert cdr.decode_accel_block(_serialize(first[0]))[0] == T0_NS + offset_blocks * 10_000_000
    # recorded QoS used for playback; the recorded /clock is replaced by the player's own
    qos = {t: [i.qos_profile for i in graph.node.get_publishers_info_by_topic(t)] for t in (TOPIC_REL, TOPIC_BE)}
    assert [q.reliability for q in qos[TOPIC_BE]] == [ReliabilityPolicy.BEST_EFFORT]
    assert [q.reliability for q in qos[TOPIC_REL]] == [ReliabilityPolicy.RELIABLE]  # (depth is not discoverable)
    assert graph.node.count_publishers('/clock') == 1
    ok = graph.call('/loco_vib_replay/pause', Trigger, Trigger.Request())
    assert ok.success
    again = graph.call('/loco_vib_replay/pause', Trigger, Trigger.Request())
    assert not again.success and 'already paused' in again.message
    count_paused = sub.count
    time.sleep(0.3)
    assert sub.count <= count_paused + 1  # at most one message already in flight when paused
    assert graph.call('/loco_vib_replay/resume', Trigger, Trigger.Request()).success
    assert not graph.call('/loco_vib_replay/resume', Trigger, Trigger.Request()).success
    # loop: the played part of the bag comes round again
    msgs = sub.wait_for(2 * (n - offset_blocks) + 2, timeout=40, process=proc)
    ks = [(cdr.decode_accel_block(_serialize(m))[0] - T0_NS) // 10_000_000 for m in msgs]
    assert ks[:n - offset_blocks] == list(range(offset_blocks, n))
    assert ks[n - offset_blocks:2 * (n - offset_blocks)] == list(range(offset_blocks, n))
    assert proc.stop() == 0
    # /clock comes from the bag's log time (the recorded /clock topic is not replayed with --clock)
    ticks = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock.messages]
    assert ticks and all(T0_NS + offset_blocks * dt_ns <= t <= T0_NS + n * dt_ns for t in ticks)
    first_loop = ticks[:next((i for i in range(1, len(ticks)) if ticks[i] < ticks[i - 1]), len(ticks))]
    assert first_loop == sorted(first_loop) and len(set(first_loop)) == len(first_loop)
    assert len(ticks) > len(first_loop)  # time jumped back: the loop restarted
    clock.destroy()
    sub.destroy()
    sub_be.destroy()


def test_replay_bad_bags(graph, tmp_path):
    res = graph.run(['loco-vib', 'replay', str(tmp_path / 'missing')], timeout=60)
    assert res.returncode == 2 and res.stderr.strip().count('\n') == 0 and 'no such bag' in res.stderr
    (tmp_path / 'junk.mcap').write_bytes(b'junk' * 10)
    res = graph.run(['replay', '--ros-args', '-p', f'bag:={tmp_path / "junk.mcap"}'], timeout=60)
    assert res.returncode == 2 and 'not an MCAP file' in res.stderr
    bag = tmp_path / 'cut'
    _synthetic_bag(bag, n=40)
    mcap = bag / 'cut_0.mcap'
    os.truncate(mcap, os.path.getsize(mcap) * 2 // 3)  # no summary, last chunk cut
    res = graph.run(['loco-vib', 'replay', str(mcap), '--rate', '50'], timeout=60)
    assert res.returncode == 0, res.stderr
    assert 'cut off' in res.stderr and 'published' in res.stderr
    res = graph.run(['loco-vib', 'replay', str(bag), '--topics', '/nope'], timeout=60)
    assert res.returncode == 2 and 'not in the bag' in res.stderr
    # an offset past the last message published nothing and exited 0, as if the bag had been played
    whole = tmp_path / 'whole'
    _synthetic_bag(whole, n=40)
    res = graph.run(['loco-vib', 'replay', str(whole), '--start-offset', '5'], timeout=60)
    span_s = 39 * 0.020                                  # 40 messages 20 ms apart
    assert res.returncode == 2 and res.stderr.strip().splitlines() == [
        f"loco-vib replay: start_offset_s: 5 s is past the bag's end (its messages span {span_s:.3f} s)"], res.stderr


def test_cli_record_duration_and_split(graph, tmp_path):
    out = tmp_path / 'cli'
    pub = _publisher(graph, 0, period=0.01, forever=True, name='pub_cli')
    rec = graph.start(['loco-vib', 'record', '--out', str(out), '--topics', TOPIC_REL, '--duration', '6',
                       '--split-size', '40000', '--ros-args', '-p', 'discovery_period_s:=0.1'], name='cli_record')
    code = _wait_exit(rec, 30)
    pub.stop()
    assert code == 0, rec.stderr
    assert 'dropped 0' in rec.stderr
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    on_disk = sorted(p.name for p in out.glob('*.mcap'))
    assert sorted(info['relative_file_paths']) == on_disk and on_disk[0] == 'cli_0.mcap'
    with RosbagsReader(out) as r:
        assert [c.topic for c in r.connections] == [TOPIC_REL]
        blocks = _decode_blocks(raw for _, _, raw in r.messages())
        assert r.message_count == len(blocks) == info["message_count"] > 0, rec.stderr
    # reliable and recorded without a gap from the first received block on
    assert sorted(blocks) == list(range(min(blocks), min(blocks) + len(blocks)))
    res = graph.run(['loco-vib', 'record', '--out', str(out)], timeout=60)
    assert res.returncode == 2 and 'not empty' in res.stderr and res.stderr.count('\n') == 1


def test_record_duration_counts_from_the_first_subscription(graph, tmp_path):
    """`record --duration 1` started before any publisher: it counted from start-up and ended with an
    empty bag when discovery (0.03 s to over 3 s here) or the publisher came late. It now waits for the
    first message, then records 1 s."""
    out = tmp_path / 'late'
    rec = graph.start(['loco-vib', 'record', '--out', str(out), '--topics', TOPIC_REL, '--duration', '1',
                       '--ros-args', '-p', 'discovery_period_s:=0.1'], name='late_record')
    time.sleep(2.5)                                     # longer than --duration, nothing published yet
    assert rec.alive, rec.stderr
    pub = _publisher(graph, 0, period=0.01, forever=True, name='pub_late')
    code = _wait_exit(rec, 30)
    pub.stop()
    assert code == 0, rec.stderr
    with RosbagsReader(out) as r:
        assert [c.topic for c in r.connections] == [TOPIC_REL]
        stamps = [t for _, t, _ in r.messages()]
    # 1 s from the first message (the spin loop checks every 0.1 s) of 100 blocks/s (fewer on a busy machine)
    assert 0.8 <= (stamps[-1] - stamps[0]) * 1e-9 <= 1.2, stamps
    assert 50 <= len(stamps) <= 125, len(stamps)


def test_replay_timing_stats_are_exact_and_bounded_in_memory():
    """Count, mean, min and max over every message; percentiles over the recent window (numpy as reference)."""
    from loco_vib.ros.replay_node import TimingStats
    rng = np.random.default_rng(0)
    e = rng.normal(1e-4, 5e-5, 2500)
    st = TimingStats(window=1000)
    for v in e:
        st.add(float(v))
    r = st.report()
    assert r['messages'] == 2500 and r['percentiles_over_messages'] == 1000
    assert r['mean_s'] == pytest.approx(e.mean(), rel=1e-12)
    assert (r['min_s'], r['max_s']) == (e.min(), e.max())
    assert r['p50_s'] == pytest.approx(np.percentile(e[-1000:], 50), rel=1e-12)
    assert r['p99_s'] == pytest.approx(np.percentile(e[-1000:], 99), rel=1e-12)
    assert st._buf.nbytes == 8000                       # the buffer does not grow with the message count
    small = TimingStats(window=1000)
    for v in e[:10]:
        small.add(float(v))
    assert small.report()['p99_s'] == pytest.approx(np.percentile(e[:10], 99), rel=1e-12)


def test_recorder_limits_rate_size_and_free_space(graph, tmp_path):
    """max_rate_hz drops what exceeds the rate (counted); max_bag_bytes stops by itself with a finished
    bag; a free-space floor above the free space stops at once with an empty but valid bag."""
    pub = _publisher(graph, 0, period=0.01, forever=True, name='pub_limits')   # 100 blocks/s
    out = tmp_path / 'limited'
    rec = graph.start(['recorder', '--ros-args', '-p', f'output:={out}', '-p', 'discovery_period_s:=0.1',
                       '-p', f'topics:=[{TOPIC_REL}]', '-p', 'max_rate_hz:=20.0', '-p', 'max_bag_bytes:=150000'],
                      name='recorder_limits')
    assert _wait_exit(rec, 60) == 0, rec.stderr
    assert 'max_bag_bytes (150000 bytes) reached' in rec.stderr
    with RosbagsReader(out) as r:
        times = [t for _, t, _ in r.messages()]
        count = r.message_count
    size = sum(p.stat().st_size for p in out.glob('*.mcap'))
    assert 150_000 <= size < 150_000 + 100_000          # one chunk past the limit at most
    limited = int(re.search(r'over max_rate_hz (\d+)', rec.stderr).group(1))
    assert limited > count                              # 100/s offered, 20/s kept
    span_s = (times[-1] - times[0]) / 1e9
    assert count <= 20 * span_s + 20 + 1                 # the rate plus one second of burst
    assert f'wrote {count} messages' in rec.stderr

    out2 = tmp_path / 'floor'
    rec = graph.start(['recorder', '--ros-args', '-p', f'output:={out2}', '-p', f'min_free_bytes:={2**61}'],
                      name='recorder_floor')
    assert _wait_exit(rec, 30) == 0, rec.stderr
    pub.stop()
    assert 'below min_free_bytes' in rec.stderr
    info = yaml.safe_load((out2 / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 0
    with open_bag(out2) as bag:
        assert bag.complete and bag.message_count == 0


def test_recorder_on_a_full_disk_leaves_a_bag_info_and_repair_handle(graph, tmp_path):
    """The file cannot grow past 120 kB (RLIMIT_FSIZE, as a full disk: writes fail with an OSError):
    the recorder stops with a one-line error, writes metadata.yaml, and reports what is on disk."""
    out = tmp_path / 'full'
    limit = 120_000
    shim = ('import os, resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, (%d, %d)); '
            'os.execv(sys.argv[1], sys.argv[1:])' % (limit, limit))
    pub = _publisher(graph, 0, period=0.01, forever=True, name='pub_full')
    rec = graph.start(['python', '-c', shim, str(Path(sys.executable).parent / 'recorder'), '--ros-args',
                       '-p', f'output:={out}', '-p', 'discovery_period_s:=0.1', '-p', f'topics:=[{TOPIC_REL}]'],
                      name='recorder_full')
    code = _wait_exit(rec, 60)
    pub.stop()
    assert code == 1, rec.stderr
    assert 'recording stopped by an error' in rec.stderr and 'File too large' in rec.stderr
    written = int(re.search(r'wrote (\d+) messages', rec.stderr).group(1))
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    res = graph.run(['loco-vib', 'bag', 'info', str(out)])
    assert res.returncode == 0 and re.search(rf'Messages:\s+{written}\b', res.stdout), res.stdout + res.stderr
    res = graph.run(['loco-vib', 'bag', 'repair', str(out)])
    assert res.returncode == 0, res.stderr
    with RosbagsReader(out) as r:
        blocks = _decode_blocks(raw for _, _, raw in r.messages())
    assert written == info['message_count'] == len(blocks) > 0
