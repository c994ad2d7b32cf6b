"""The monitor node recovers by itself from a bad first block (issue 12, item 1): a block whose t
is spaced 1 ms, then valid 20 kHz blocks published by an rclpy probe. The point must reach full
analysis at 20 kHz, with the one bad block counted. ROS domain 65 (the monitor's range 60-69)."""
import array
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2

from loco_vib.monitor.synthetic import synthesize
from loco_vib.ros.messages import accel_block_to_pointcloud2, diagnostic_level, diagnostic_values

pytestmark = pytest.mark.ros

import ros_harness  # noqa: E402  (the local ROS harness: a missing one fails, never skips)
FS = 20000.0
BLOCK = 1000
T0_NS = 1_765_000_000_000_000_000


def _statuses(msgs, point):
    return [s for m in msgs for s in m.status if s.hardware_id == point]


def _junk_blocks(x):
    """Messages on the point's topic that are not usable blocks, one defect each."""
    out = []
    nan = x.copy()
    nan[10, 2] = np.nan
    out.append(accel_block_to_pointcloud2('bearing_left', T0_NS, FS, nan))
    m = accel_block_to_pointcloud2('bearing_left', T0_NS, FS, x)
    m.fields = m.fields[:3]
    out.append(m)
    m = accel_block_to_pointcloud2('bearing_left', T0_NS, FS, x)
    m.width = 7
    out.append(m)
    m = accel_block_to_pointcloud2('bearing_left', T0_NS, FS, x)
    m.header.frame_id = 'wheel_right'
    out.append(m)
    m = accel_block_to_pointcloud2('bearing_left', T0_NS, FS, x)
    m.data = array.array('B', np.random.default_rng(3).integers(0, 256, len(m.data), dtype=np.uint8).tobytes())
    out.append(m)                     # random bytes in a valid layout: t neither finite nor increasing
    m = accel_block_to_pointcloud2('bearing_left', T0_NS, FS, x[:1])
    out.append(m)                     # one sample before any rate is known
    return out


def test_bad_first_block_then_good_blocks_recovers():
    with ros_harness.RosGraph(domain_id=65) as g:
        node = g.start(['monitor', '--ros-args', '-p', 'points:=[bearing_left]', '-p', 'speed_rpm:=3200.0',
                        '-p', 'publish_spectra:=false'])
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=node)
        diag = g.subscribe('/diagnostics', DiagnosticArray)
        pub = g.node.create_publisher(PointCloud2, '/loco_vib/accel/bearing_left', qos_profile_sensor_data)
        g.wait_until(lambda: g.node.count_subscribers('/loco_vib/accel/bearing_left') >= 1, 20,
                     'monitor subscription', process=node)
        sig = synthesize(3.0, FS, 3200, seed=41).accel
        junk = _junk_blocks(sig[:BLOCK])
        # the monitor's executor is spinning (its 1 Hz status arrives) before the junk: a best-effort
        # queue of 5 behind a node still starting (a fresh clone's first imports) drops what it cannot hold
        g.wait_until(lambda: _statuses(diag.messages, 'bearing_left'), 30, 'a first bearing_left status',
                     process=node)
        for msg in junk:                  # hostile input first: each is counted, none stops the node
            pub.publish(msg)
            time.sleep(0.1)               # paced like a stream (sensor QoS keeps 5 messages)
        # the bad block: 1000 samples whose t says 1 kHz (self-consistent, wrong)
        pub.publish(accel_block_to_pointcloud2('bearing_left', T0_NS, 1000.0, sig[:BLOCK]))
        t_start = time.monotonic()
        for k in range(1, sig.shape[0] // BLOCK):
            stamp = T0_NS + int(round(k * BLOCK / FS * 1e9))
            pub.publish(accel_block_to_pointcloud2('bearing_left', stamp, FS, sig[k * BLOCK:(k + 1) * BLOCK]))
            lag = (k + 1) * BLOCK / FS - (time.monotonic() - t_start)
            if lag > 0:
                time.sleep(lag)

        def analysed():
            st = _statuses(diag.messages, 'bearing_left')
            return st and 'window_end_s' in diagnostic_values(st[-1])
        g.wait_until(analysed, 20, 'an analysed window on bearing_left', process=node)
        last = _statuses(diag.messages, 'bearing_left')[-1]
        v = diagnostic_values(last)
        assert float(v['sample_rate_hz']) == pytest.approx(FS)
        # the relock proves the bad-rate block arrived; a best-effort subscription on a loaded machine may
        # still drop one of the paced junk messages, so their count is bounded rather than exact
        assert v['rate_relocks'] == '1'
        assert len(junk) - 1 <= int(v['malformed_blocks']) <= 1 + len(junk), v['malformed_blocks']
        assert float(v['speed_rpm']) == pytest.approx(3200, rel=1e-3)
        assert diagnostic_level(last) in (0, 1), last.message
        assert node.alive
        assert 'monitoring restarted at that rate' in node.stderr + node.stdout
