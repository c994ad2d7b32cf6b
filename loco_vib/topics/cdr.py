"""CDR (little-endian XCDR1, what ROS 2 puts on the wire and in bags) of loco_vib's messages, by rosbags.

Thin helpers over rosbags' Jazzy typestore (``serialize_cdr`` / ``deserialize_cdr``): integer-ns
stamps in, plain values out, and the one definition of the accel point layout (numpy, kept here
because it is loco_vib's own layout). Decoders raise ValueError naming the message and what is wrong.
"""
import struct

import numpy as np

from ..bag.msgdef import typestore

POINTFIELD_FLOAT32 = 7
ACCEL_FIELDS = ('t', 'ax', 'ay', 'az')
ACCEL_POINT_STEP = 16
DIAGNOSTIC_LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
_ENCAPSULATION_CDR_LE = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')     # builtin_interfaces/Time: int32 sec, uint32 nanosec


def _type(name):
    return typestore().types[name]


def _sec_nanosec(stamp_ns):
    """(sec, nanosec) of builtin_interfaces/Time for integer ns (floor division, as rclpy Time)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    if not -2**31 <= sec < 2**31:
        raise ValueError(f'stamp_ns: {stamp_ns} ns is outside the int32 seconds range of builtin_interfaces/Time')
    return sec, nanosec


def _time(stamp_ns):
    """builtin_interfaces/Time of integer ns."""
    sec, nanosec = _sec_nanosec(stamp_ns)
    return _type('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def _header(stamp_ns, frame_id):
    return _type('std_msgs/msg/Header')(stamp=_time(stamp_ns), frame_id=frame_id)


def _ns(t):
    if not 0 <= t.nanosec < 1_000_000_000:
        raise ValueError(f'stamp.nanosec = {t.nanosec} is not below 1e9')
    return t.sec * 1_000_000_000 + t.nanosec


def _serialize(msg):
    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def deserialize(raw, msg_type):
    """rosbags message object of ``raw``; ValueError (one line, naming the type) if it does not decode."""
    what = msg_type.rsplit('/', 1)[-1]
    head = bytes(raw[:4])
    if len(head) < 4:
        raise ValueError(f'{what}: {len(raw)} bytes is shorter than the 4-byte CDR header')
    if head != _ENCAPSULATION_CDR_LE:
        kind = 'big-endian CDR is not supported' if head[:2] == b'\x00\x00' else 'unsupported CDR encapsulation'
        raise ValueError(f'{what}: {kind} (header {head.hex()}, expected 00010000)')
    try:
        return typestore().deserialize_cdr(raw, msg_type)
    except Exception as exc:  # noqa: BLE001 - rosbags raises struct/index/value errors on bad input
        raise ValueError(f'{what}: truncated or corrupt CDR ({type(exc).__name__}: {exc})') from None


def decode_header(raw):
    """(stamp_ns, frame_id) of any message whose first field is a std_msgs/msg/Header.

    Read by hand because only the prefix is wanted: the typestore decodes whole messages of a known type.
    """
    head = bytes(raw[:16])
    if len(head) < 16 or head[:4] != _ENCAPSULATION_CDR_LE:
        raise ValueError(f'Header: {len(raw)} bytes do not start with a little-endian CDR header and a stamp')
    sec, nanosec, n = np.frombuffer(head, dtype='<i4', count=3, offset=4).tolist()
    nanosec &= 0xFFFFFFFF
    if not 0 <= nanosec < 1_000_000_000 or n < 1 or 16 + n > len(raw):
        raise ValueError('Header: corrupt stamp or frame_id length')
    frame_id = bytes(raw[16:16 + n - 1]).decode('utf-8', errors='replace')
    return sec * 1_000_000_000 + nanosec, frame_id


def encode_clock(stamp_ns):
    """rosgraph_msgs/msg/Clock carrying ``stamp_ns`` (integer ns)."""
    return _serialize(_type('rosgraph_msgs/msg/Clock')(clock=_time(stamp_ns)))


def decode_clock(raw):
    """rosgraph_msgs/msg/Clock -> stamp in integer ns."""
    return _ns(deserialize(raw, 'rosgraph_msgs/msg/Clock').clock)


def encode_point_cloud(stamp_ns, frame_id, fields, points_bytes, *, width, height=1, point_step,
                       row_step=None, is_bigendian=False, is_dense=True):
    """sensor_msgs/msg/PointCloud2. fields: sequence of (name, offset_bytes, datatype, count)."""
    field = _type('sensor_msgs/msg/PointField')
    msg = _type('sensor_msgs/msg/PointCloud2')(
        header=_header(stamp_ns, frame_id), height=height, width=width,
        fields=[field(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields],
        is_bigendian=is_bigendian, point_step=point_step,
        row_step=point_step * width if row_step is None else row_step,
        data=np.frombuffer(points_bytes, dtype=np.uint8), is_dense=is_dense)
    return _serialize(msg)


def pack_accel_points(accel_n3, sample_rate_hz):
    """The loco_vib accel point layout: (n, 4) little-endian float32 rows (t, ax, ay, az).

    t = k / sample_rate_hz (s since the block stamp); accel_n3 (n, 3) in m/s². The one definition of
    the layout, used by the bag encoder and by the ROS message conversion.
    """
    accel = np.asarray(accel_n3)
    if accel.ndim != 2 or accel.shape[1] != 3:
        raise ValueError(f'accel_n3: expected shape (n, 3), got {accel.shape}')
    if not sample_rate_hz > 0:
        raise ValueError(f'sample_rate_hz: must be > 0, got {sample_rate_hz!r}')
    block = np.empty((accel.shape[0], 4), dtype='<f4')
    block[:, 0] = np.arange(accel.shape[0]) / float(sample_rate_hz)
    block[:, 1:] = accel
    return block


def unpack_accel_points(fields, height, is_bigendian, point_step, row_step, width, data):
    """Validate a PointCloud2's layout against pack_accel_points and return (t (n,) s, accel (n, 3) m/s²).

    fields: [(name, offset, datatype, count)]. Raises ValueError naming the offending field.
    """
    expected = [(name, 4 * i, POINTFIELD_FLOAT32, 1) for i, name in enumerate(ACCEL_FIELDS)]
    if list(fields) != expected:
        raise ValueError(f'PointCloud2.fields: expected {expected} (t, ax, ay, az FLOAT32), got {list(fields)}')
    if height != 1:
        raise ValueError(f'PointCloud2.height: expected 1, got {height}')
    if is_bigendian:
        raise ValueError('PointCloud2.is_bigendian: big-endian point data is not supported')
    if point_step != ACCEL_POINT_STEP:
        raise ValueError(f'PointCloud2.point_step: expected {ACCEL_POINT_STEP}, got {point_step}')
    n = int(width)
    if row_step != ACCEL_POINT_STEP * n:
        raise ValueError(f'PointCloud2.row_step: expected {ACCEL_POINT_STEP * n} for width {n}, got {row_step}')
    raw = np.frombuffer(data, dtype=np.uint8)
    if raw.size != ACCEL_POINT_STEP * n:
        raise ValueError(f'PointCloud2.data: expected {ACCEL_POINT_STEP * n} bytes for width {n}, got {raw.size}')
    block = raw.view('<f4').reshape(n, 4).astype(np.float64)
    return block[:, 0].copy(), block[:, 1:].copy()


def encode_accel_block(point, stamp_ns, sample_rate_hz, accel_n3):
    """One block of accelerations as sensor_msgs/msg/PointCloud2 (height 1, width n).

    point: measurement point name (header.frame_id); stamp_ns: time of the first sample, integer ns;
    sample_rate_hz: sampling rate, Hz; accel_n3: (n, 3) accelerations (axial, lateral, vertical), m/s².
    Fields t, ax, ay, az are FLOAT32 at offsets 0/4/8/12; t = k / sample_rate_hz is the time of
    sample k in seconds since header.stamp.
    """
    block = pack_accel_points(accel_n3, sample_rate_hz)
    fields = [(name, 4 * i, POINTFIELD_FLOAT32, 1) for i, name in enumerate(ACCEL_FIELDS)]
    return encode_point_cloud(stamp_ns, point, fields, block.view(np.uint8).ravel(), width=block.shape[0],
                              point_step=ACCEL_POINT_STEP)


class AccelBlockEncoder:
    """encode_accel_block for a stream of blocks of one point: same bytes, a fraction of the CPU.

    The simulator node publishes these bytes as they are (rclpy ``Publisher.publish(bytes)``), four
    points per block per axle. Everything but the stamp and the points is the same in every block of a
    point, so rosbags serializes one block at construction and each block only splices its stamp (CDR
    offset 4, the Header's first field, fixed width) and its points (the message's ``data`` bytes, after
    the fixed-length prefix, before the trailing ``is_dense``) into that template. Not thread-safe (one
    packing buffer): one encoder per publishing thread.

    point: header.frame_id; sample_rate_hz: Hz; n: samples per block (``encode`` refuses other sizes).
    """

    def __init__(self, point, sample_rate_hz, n):
        self.n = int(n)
        self._block = pack_accel_points(np.zeros((self.n, 3)), sample_rate_hz)   # t column filled once
        template = encode_accel_block(point, 0, sample_rate_hz, np.zeros((self.n, 3)))
        data_end = len(template) - 1                       # then is_dense (bool, no alignment)
        self._head = template[:4]
        self._prefix = template[12:data_end - ACCEL_POINT_STEP * self.n]
        self._suffix = template[data_end:]

    def encode(self, stamp_ns, accel_n3):
        """CDR of the block: ``stamp_ns`` integer ns of the first sample, ``accel_n3`` (n, 3) m/s²."""
        accel = np.asarray(accel_n3)
        if accel.shape != (self.n, 3):
            raise ValueError(f'accel_n3: expected shape ({self.n}, 3) for this encoder, got {accel.shape}')
        self._block[:, 1:] = accel
        return b''.join((self._head, _STAMP.pack(*_sec_nanosec(stamp_ns)), self._prefix, self._block.tobytes(),
                         self._suffix))


def decode_accel_block(raw):
    """Inverse of encode_accel_block: (stamp_ns, frame_id, t (n,) s, accel (n, 3) m/s²) as float64.

    Raises ValueError naming the field when the layout is not the loco_vib accel layout.
    """
    m = deserialize(raw, 'sensor_msgs/msg/PointCloud2')
    t, accel = unpack_accel_points([(f.name, f.offset, f.datatype, f.count) for f in m.fields], m.height,
                                   m.is_bigendian, m.point_step, m.row_step, m.width, m.data)
    return _ns(m.header.stamp), m.header.frame_id, t, accel


def encode_joint_state(stamp_ns, names, position, velocity=(), effort=(), frame_id=''):
    """sensor_msgs/msg/JointState: names (strings), position (rad or m), velocity (rad/s or m/s),
    effort (N·m or N); each array either empty or as long as names."""
    names = [str(n) for n in names]
    arrays = {}
    for label, arr in (('position', position), ('velocity', velocity), ('effort', effort)):
        arrays[label] = np.ascontiguousarray(arr, dtype=np.float64).ravel()
        if arrays[label].size not in (0, len(names)):
            raise ValueError(f'JointState.{label}: {arrays[label].size} values for {len(names)} names')
    msg = _type('sensor_msgs/msg/JointState')(header=_header(stamp_ns, frame_id), name=names, **arrays)
    return _serialize(msg)


def decode_joint_state(raw):
    """sensor_msgs/msg/JointState -> dict(stamp_ns, frame_id, name [str], position, velocity, effort)."""
    m = deserialize(raw, 'sensor_msgs/msg/JointState')
    return {'stamp_ns': _ns(m.header.stamp), 'frame_id': m.header.frame_id, 'name': list(m.name),
            'position': np.asarray(m.position, np.float64), 'velocity': np.asarray(m.velocity, np.float64),
            'effort': np.asarray(m.effort, np.float64)}


def encode_diagnostic_array(stamp_ns, statuses, frame_id=''):
    """diagnostic_msgs/msg/DiagnosticArray.

    statuses: iterable of dicts {level: int 0..3 (OK, WARN, ERROR, STALE), name, message,
    hardware_id, values: {key: value}} (all strings; missing keys count as '' / {}).
    """
    status_t, kv_t = _type('diagnostic_msgs/msg/DiagnosticStatus'), _type('diagnostic_msgs/msg/KeyValue')
    out = []
    for i, st in enumerate(statuses):
        level = st.get('level', 0)
        if isinstance(level, bytes):
            level = level[0] if level else 0
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= 3:
            raise ValueError(f'statuses[{i}].level: must be an int 0..3 (OK, WARN, ERROR, STALE), got {level!r}')
        out.append(status_t(level=int(level), name=str(st.get('name', '')), message=str(st.get('message', '')),
                            hardware_id=str(st.get('hardware_id', '')),
                            values=[kv_t(key=str(k), value=str(v)) for k, v in (st.get('values') or {}).items()]))
    msg = _type('diagnostic_msgs/msg/DiagnosticArray')(header=_header(stamp_ns, frame_id), status=out)
    return _serialize(msg)


def decode_diagnostic_array(raw):
    """diagnostic_msgs/msg/DiagnosticArray -> (stamp_ns, [status dicts as in encode_diagnostic_array])."""
    m = deserialize(raw, 'diagnostic_msgs/msg/DiagnosticArray')
    return _ns(m.header.stamp), [{'level': int(s.level), 'name': s.name, 'message': s.message,
                                  'hardware_id': s.hardware_id, 'values': {kv.key: kv.value for kv in s.values}}
                                 for s in m.status]

