"""loco_vib.topics.cdr.AccelBlockEncoder: the CDR bytes the simulator node publishes (issue 16).

References: rosbags' serialization of the whole message (cdr.encode_accel_block), rclpy's own
deserializer and serializer (the node's subscribers and the recorder read these bytes), and the CDR
alignment rule for where padding may differ (rclpy leaves padding bytes uninitialised).
"""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2

from loco_vib.ros import messages
from loco_vib.topics import cdr


@pytest.mark.parametrize('point, n, fs', [('bearing_left', 1000, 20000.0), ('wheel_right', 7, 12000.0),
                                          ('p', 1, 50000.0), ('abc', 999, 20000.0)])
def test_encoder_bytes_are_rosbags_serialization_of_the_block(point, n, fs):
    enc = cdr.AccelBlockEncoder(point, fs, n)
    rng = np.random.default_rng(n)
    for _ in range(5):      # the encoder reuses its buffer: every block must come out as its own
        accel = rng.standard_normal((n, 3)) * 300
        stamp = int(rng.integers(0, 2**31 * 10**9))
        assert enc.encode(stamp, accel) == cdr.encode_accel_block(point, stamp, fs, accel)


def _pointcloud2_padding(raw):
    """Byte positions of CDR alignment padding in a PointCloud2 (XCDR1: each primitive aligned to its
    size, counted from the end of the 4-byte encapsulation header), by walking its fields."""
    pad, pos = set(), 4

    def align(k):
        nonlocal pos
        while (pos - 4) % k:
            pad.add(pos)
            pos += 1

    def u32():
        nonlocal pos
        align(4)
        v = int.from_bytes(raw[pos:pos + 4], 'little')
        pos += 4
        return v

    def skip(n):
        nonlocal pos
        pos += n

    def string():
        skip(u32())

    u32(), u32()                       # stamp sec, nanosec
    string()                           # frame_id
    u32(), u32()                       # height, width
    for _ in range(u32()):             # fields
        string()
        u32()                          # offset
        skip(1)                        # datatype (uint8)
        u32()                          # count
    skip(1)                            # is_bigendian
    u32(), u32()                       # point_step, row_step
    skip(u32())                        # data
    skip(1)                            # is_dense
    assert pos == len(raw)
    return pad


def test_encoder_bytes_decode_with_rclpy_like_the_message_object():
    rng = np.random.default_rng(3)
    accel = rng.standard_normal((1000, 3)) * 50
    stamp = 1_765_000_000_987_654_321
    raw = cdr.AccelBlockEncoder('bearing_right', 20000.0, 1000).encode(stamp, accel)
    obj = messages.accel_block_to_pointcloud2('bearing_right', stamp, 20000.0, accel)
    dec = deserialize_message(raw, PointCloud2)
    assert dec == obj                                   # every field, the 16000 data bytes included
    ref = serialize_message(obj)
    assert len(ref) == len(raw)
    differ = {i for i in range(len(raw)) if raw[i] != ref[i]}
    pad = _pointcloud2_padding(raw)
    assert differ <= pad, sorted(differ - pad)          # only where rclpy left its padding uninitialised
    assert all(raw[i] == 0 for i in pad)
    s, t, a = messages.pointcloud2_to_accel(dec)
    assert s == stamp
    np.testing.assert_array_equal(a, accel.astype(np.float32).astype(float))
    np.testing.assert_array_equal(t, (np.arange(1000) / 20000.0).astype(np.float32).astype(float))


def test_encoder_refuses_other_block_sizes_and_stamps_out_of_range():
    enc = cdr.AccelBlockEncoder('bearing_left', 20000.0, 10)
    with pytest.raises(ValueError, match=r'accel_n3: expected shape \(10, 3\)'):
        enc.encode(0, np.zeros((11, 3)))
    with pytest.raises(ValueError, match='stamp_ns'):
        enc.encode(2**31 * 10**9, np.zeros((10, 3)))
