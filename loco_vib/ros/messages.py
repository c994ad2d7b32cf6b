"""Conversions between loco_vib arrays and ROS 2 messages (PointCloud2, JointState, diagnostics, time).

Bulk data never goes through Python element loops: numpy arrays are copied into the messages'
``array.array`` fields with ``frombytes`` (one memcpy) and read back with ``np.frombuffer``.

Acceleration block layout (``sensor_msgs/PointCloud2``): height 1, width n, fields
``t`` (s since ``header.stamp``), ``ax``, ``ay``, ``az`` (m/s², axial / lateral / vertical), all
FLOAT32 at offsets 0/4/8/12, point_step 16, little-endian, dense; ``header.stamp`` is the time of
the first sample and ``header.frame_id`` the measurement point name.
"""
import array

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState, PointCloud2, PointField

from loco_vib.topics.cdr import ACCEL_FIELDS, ACCEL_POINT_STEP, pack_accel_points, unpack_accel_points

NS_PER_S = 1_000_000_000

ACCEL_FIELD_NAMES = ACCEL_FIELDS        # the layout is defined once, in loco_vib.topics.cdr
_FLOAT32 = PointField.FLOAT32

OK, WARN, ERROR, STALE = 0, 1, 2, 3


def time_from_ns(stamp_ns):
    """builtin_interfaces/Time from integer nanoseconds (exact; negative values are refused)."""
    stamp_ns = int(stamp_ns)
    if stamp_ns < 0:
        raise ValueError(f'stamp must be >= 0 ns, got {stamp_ns}')
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_time(stamp):
    """Integer nanoseconds from a builtin_interfaces/Time (or anything with sec and nanosec)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _accel_fields():
    return [PointField(name=name, offset=4 * i, datatype=_FLOAT32, count=1)
            for i, name in enumerate(ACCEL_FIELD_NAMES)]


def accel_block_to_pointcloud2(point, stamp_ns, sample_rate_hz, accel_n3):
    """One block of accelerations at one point as a PointCloud2.

    point: measurement point name (frame_id). stamp_ns: time of the first sample, integer ns.
    sample_rate_hz: sample rate, Hz (t of sample k = k / sample_rate_hz, s). accel_n3: (n, 3) array of
    (axial, lateral, vertical) acceleration, m/s².
    """
    buf = pack_accel_points(accel_n3, sample_rate_hz)
    n = buf.shape[0]
    data = array.array('B')
    data.frombytes(buf.tobytes())
    msg = PointCloud2()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = str(point)
    msg.height = 1
    msg.width = n
    msg.fields = _accel_fields()
    msg.is_bigendian = False
    msg.point_step = ACCEL_POINT_STEP
    msg.row_step = ACCEL_POINT_STEP * n
    msg.data = data
    msg.is_dense = True
    return msg


def pointcloud2_to_accel(msg):
    """Inverse of accel_block_to_pointcloud2: (stamp_ns, t_rel_s (n,), accel (n, 3)), float64 copies.

    Raises ValueError naming the offending field when the layout is not the loco_vib block layout.
    """
    fields = [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    try:
        t, accel = unpack_accel_points(fields, msg.height, msg.is_bigendian, msg.point_step, msg.row_step,
                                       msg.width, msg.data)
    except ValueError as exc:
        raise ValueError(f'frame_id {msg.header.frame_id!r}: {exc}') from None
    return ns_from_time(msg.header.stamp), t, accel


def _float64_array(values):
    a = array.array('d')
    a.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return a


def shaft_state_to_jointstate(stamp_ns, names, angle, speed, torque):
    """JointState of the shafts at one instant: position = angle (rad), velocity = speed (rad/s),
    effort = torque (N·m); one entry per name."""
    names = [str(n) for n in names]
    arrays = [np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (angle, speed, torque)]
    for label, a in zip(('angle', 'speed', 'torque'), arrays):
        if a.shape != (len(names),):
            raise ValueError(f'{label} must have one value per shaft name ({len(names)}), got shape {a.shape}')
    msg = JointState()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.name = names
    msg.position = _float64_array(arrays[0])
    msg.velocity = _float64_array(arrays[1])
    msg.effort = _float64_array(arrays[2])
    return msg


def jointstate_to_speeds(msg):
    """(stamp_ns, {shaft name: speed in rad/s}) from a JointState (velocity field)."""
    if len(msg.velocity) != len(msg.name):
        raise ValueError(f'JointState: {len(msg.name)} names but {len(msg.velocity)} velocities')
    speeds = np.frombuffer(msg.velocity, dtype=np.float64) if len(msg.velocity) else np.zeros(0)
    return ns_from_time(msg.header.stamp), {name: float(v) for name, v in zip(msg.name, speeds)}


def _format_value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (float, np.floating)):
        return f'{float(value):.6g}'
    return str(value)


def diagnostic_status(name, level, message, hardware_id='', values=None):
    """DiagnosticStatus with an int level (0 OK, 1 WARN, 2 ERROR, 3 STALE; rclpy stores bytes) and
    values given as a dict (each value formatted as a string: floats with 6 significant digits)."""
    level = int(level)
    if not 0 <= level <= 3:
        raise ValueError(f'diagnostic level must be 0..3, got {level}')
    status = DiagnosticStatus()
    status.level = bytes([level])
    status.name = str(name)
    status.message = str(message)
    status.hardware_id = str(hardware_id)
    status.values = [KeyValue(key=str(k), value=_format_value(v)) for k, v in (values or {}).items()]
    return status


def diagnostic_level(status):
    """The level of a DiagnosticStatus as an int (rclpy gives bytes)."""
    level = status.level
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def diagnostic_values(status):
    """{key: value string} of a DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


def diagnostic_array(stamp_ns, statuses):
    """DiagnosticArray stamped at ``stamp_ns`` (integer ns) holding ``statuses``."""
    msg = DiagnosticArray()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.status = list(statuses)
    return msg
