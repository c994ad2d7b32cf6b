"""Little-endian CDR (XCDR1, the encoding ROS 2 puts on the wire and in bags) for loco_vib's messages.

Every serialized message starts with the 4-byte encapsulation header ``00 01 00 00`` (CDR_LE);
alignment of each primitive (its own size, at most 8) is counted from the byte after that header.
Padding is written as zeros (rclpy/Fast CDR may leave other values in padding: compare decoded
values, not raw bytes).

Types: builtin_interfaces/msg/Time, std_msgs/msg/Header, sensor_msgs/msg/PointCloud2,
sensor_msgs/msg/JointState, rosgraph_msgs/msg/Clock, diagnostic_msgs/msg/DiagnosticArray.
Time stamps are integer nanoseconds since the clock's epoch (ROS Time ``sec``/``nanosec`` inside).
"""
import struct

import numpy as np

ENCAPSULATION_CDR_LE = b'\x00\x01\x00\x00'

POINTFIELD_FLOAT32 = 7
ACCEL_FIELDS = ('t', 'ax', 'ay', 'az')
ACCEL_POINT_STEP = 16

DIAGNOSTIC_LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}

_U32 = struct.Struct('<I')
_I32 = struct.Struct('<i')
_TIME = struct.Struct('<iI')


def split_stamp(stamp_ns):
    """Integer ns -> (sec, nanosec) with 0 <= nanosec < 1e9 (floor division, as rclpy Time)."""
    stamp_ns = int(stamp_ns)
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    if not -2**31 <= sec < 2**31:
        raise ValueError(f'stamp_ns: {stamp_ns} ns is outside the int32 seconds range of builtin_interfaces/Time')
    return sec, nanosec


class CdrWriter:
    """Append-only little-endian CDR buffer; offsets are relative to the end of the header."""

    def __init__(self):
        self._parts = [ENCAPSULATION_CDR_LE]
        self._pos = 0

    def _align(self, n):
        pad = -self._pos % n
        if pad:
            self._parts.append(b'\x00' * pad)
            self._pos += pad

    def raw(self, data):
        self._parts.append(data)
        self._pos += len(data)

    def u8(self, v):
        self.raw(bytes((v,)))

    def bool(self, v):
        self.raw(b'\x01' if v else b'\x00')

    def u32(self, v):
        self._align(4)
        self.raw(_U32.pack(v))

    def i32(self, v):
        self._align(4)
        self.raw(_I32.pack(v))

    def time(self, stamp_ns):
        self._align(4)
        self.raw(_TIME.pack(*split_stamp(stamp_ns)))

    def string(self, s):
        b = s.encode('utf-8')
        self.u32(len(b) + 1)
        self.raw(b + b'\x00')

    def header(self, stamp_ns, frame_id):
        self.time(stamp_ns)
        self.string(frame_id)

    def f64_sequence(self, values):
        arr = np.ascontiguousarray(values, dtype='<f8').ravel()
        self.u32(arr.size)
        if arr.size:
            self._align(8)
            self.raw(arr.tobytes())

    def string_sequence(self, strings):
        self.u32(len(strings))
        for s in strings:
            self.string(s)

    def getvalue(self):
        return b''.join(self._parts)


class CdrReader:
    """Sequential little-endian CDR reader; raises ValueError (naming ``what``) on short or bad data."""

    def __init__(self, raw, what='message'):
        self.what = what
        self.buf = memoryview(raw)
        if len(self.buf) < 4:
            raise ValueError(f'{what}: {len(self.buf)} bytes is shorter than the 4-byte CDR header')
        header = bytes(self.buf[:4])
        if header[1] != 0x01 or header[0] != 0x00:
            if header[:2] == b'\x00\x00':
                raise ValueError(f'{what}: big-endian CDR is not supported (header {header.hex()})')
            raise ValueError(f'{what}: unsupported CDR encapsulation header {header.hex()} (expected 00010000)')
        self.pos = 4

    def _align(self, n):
        self.pos += -(self.pos - 4) % n

    def _need(self, n, field):
        if self.pos + n > len(self.buf):
            raise ValueError(f'{self.what}: truncated at {field} (needs {n} bytes at offset {self.pos}, '
                             f'{len(self.buf)} bytes in total)')

    def u8(self, field='uint8'):
        self._need(1, field)
        v = self.buf[self.pos]
        self.pos += 1
        return v

    def bool(self, field='bool'):
        return bool(self.u8(field))

    def u32(self, field='uint32'):
        self._align(4)
        self._need(4, field)
        v = _U32.unpack_from(self.buf, self.pos)[0]
        self.pos += 4
        return v

    def time(self, field='stamp'):
        self._align(4)
        self._need(8, field)
        sec, nanosec = _TIME.unpack_from(self.buf, self.pos)
        self.pos += 8
        if nanosec >= 1_000_000_000:
            raise ValueError(f'{self.what}: {field}.nanosec = {nanosec} is not below 1e9')
        return sec * 1_000_000_000 + nanosec

    def string(self, field='string'):
        n = self.u32(field)
        if n == 0:  # tolerated: some writers encode an empty string without the terminator
            return ''
        self._need(n, field)
        b = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        if b[-1:] != b'\x00':
            raise ValueError(f'{self.what}: {field} is not NUL-terminated')
        try:
            return b[:-1].decode('utf-8')
        except UnicodeDecodeError as exc:
            raise ValueError(f'{self.what}: {field} is not valid UTF-8 ({exc.reason})') from None

    def count(self, field, item_size):
        n = self.u32(field + ' length')
        if n * item_size > len(self.buf) - self.pos:
            raise ValueError(f'{self.what}: truncated or corrupt: {field} claims {n} elements, more than the remaining '
                             f'{len(self.buf) - self.pos} bytes hold')
        return n

    def f64_sequence(self, field):
        n = self.count(field, 8)
        if n:
            self._align(8)
        self._need(8 * n, field)
        arr = np.frombuffer(self.buf, dtype='<f8', count=n, offset=self.pos).astype(np.float64)
        self.pos += 8 * n
        return arr

    def bytes_sequence(self, field):
        n = self.count(field, 1)
        self._need(n, field)
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def string_sequence(self, field):
        n = self.count(field, 4)
        return [self.string(f'{field}[{i}]') for i in range(n)]


# --- builtin_interfaces / rosgraph_msgs ---------------------------------------------------------

def encode_time(stamp_ns):
    """builtin_interfaces/msg/Time from integer ns."""
    w = CdrWriter()
    w.time(stamp_ns)
    return w.getvalue()


def encode_clock(stamp_ns):
    """rosgraph_msgs/msg/Clock carrying ``stamp_ns`` (integer ns)."""
    return encode_time(stamp_ns)


def decode_clock(raw):
    """rosgraph_msgs/msg/Clock -> stamp in integer ns."""
    return CdrReader(raw, 'Clock').time('clock')


def decode_header(raw):
    """(stamp_ns, frame_id) of any message whose first field is a std_msgs/msg/Header."""
    r = CdrReader(raw, 'Header')
    return r.time('header.stamp'), r.string('header.frame_id')


# --- sensor_msgs/PointCloud2 --------------------------------------------------------------------

def encode_point_cloud(stamp_ns, frame_id, fields, points_bytes, *, width, height=1, point_step,
                       row_step=None, is_bigendian=False, is_dense=True):
    """sensor_msgs/msg/PointCloud2.

    fields: sequence of (name, offset_bytes, datatype, count); points_bytes: the data blob.
    """
    row_step = point_step * width if row_step is None else row_step
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    w.u32(height)
    w.u32(width)
    w.u32(len(fields))
    for name, offset, datatype, count in fields:
        w.string(name)
        w.u32(offset)
        w.u8(datatype)
        w.u32(count)
    w.bool(is_bigendian)
    w.u32(point_step)
    w.u32(row_step)
    w.u32(len(points_bytes))
    w.raw(bytes(points_bytes))
    w.bool(is_dense)
    return w.getvalue()


def decode_point_cloud(raw):
    """sensor_msgs/msg/PointCloud2 -> dict(stamp_ns, frame_id, height, width, fields[(name, offset,
    datatype, count)], is_bigendian, point_step, row_step, data (memoryview), is_dense)."""
    r = CdrReader(raw, 'PointCloud2')
    out = {'stamp_ns': r.time('header.stamp'), 'frame_id': r.string('header.frame_id'),
           'height': r.u32('height'), 'width': r.u32('width')}
    n_fields = r.count('fields', 13)
    fields = []
    for i in range(n_fields):
        name = r.string(f'fields[{i}].name')
        offset = r.u32(f'fields[{i}].offset')
        datatype = r.u8(f'fields[{i}].datatype')
        count = r.u32(f'fields[{i}].count')
        fields.append((name, offset, datatype, count))
    out['fields'] = fields
    out['is_bigendian'] = r.bool('is_bigendian')
    out['point_step'] = r.u32('point_step')
    out['row_step'] = r.u32('row_step')
    out['data'] = r.bytes_sequence('data')
    out['is_dense'] = r.bool('is_dense')
    return out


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
    n = accel.shape[0]
    block = np.empty((n, 4), dtype='<f4')
    block[:, 0] = np.arange(n) / float(sample_rate_hz)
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
    n = block.shape[0]
    fields = [(name, 4 * i, POINTFIELD_FLOAT32, 1) for i, name in enumerate(ACCEL_FIELDS)]
    return encode_point_cloud(stamp_ns, point, fields, block.tobytes(), width=n, point_step=ACCEL_POINT_STEP)


def decode_accel_block(raw):
    """Inverse of encode_accel_block: (stamp_ns, frame_id, t (n,) s, accel (n, 3) m/s²) as float64.

    Raises ValueError naming the field when the layout is not the loco_vib accel layout.
    """
    pc = decode_point_cloud(raw)
    t, accel = unpack_accel_points(pc['fields'], pc['height'], pc['is_bigendian'], pc['point_step'],
                                   pc['row_step'], pc['width'], pc['data'])
    return pc['stamp_ns'], pc['frame_id'], t, accel


# --- sensor_msgs/JointState ---------------------------------------------------------------------

def encode_joint_state(stamp_ns, names, position, velocity=(), effort=(), frame_id=''):
    """sensor_msgs/msg/JointState: names (strings), position (rad or m), velocity (rad/s or m/s),
    effort (N·m or N); each array either empty or as long as names."""
    names = list(names)
    for label, arr in (('position', position), ('velocity', velocity), ('effort', effort)):
        size = np.size(arr)
        if size not in (0, len(names)):
            raise ValueError(f'JointState.{label}: {size} values for {len(names)} names')
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    w.string_sequence(names)
    w.f64_sequence(position)
    w.f64_sequence(velocity)
    w.f64_sequence(effort)
    return w.getvalue()


def decode_joint_state(raw):
    """sensor_msgs/msg/JointState -> dict(stamp_ns, frame_id, name [str], position, velocity, effort)."""
    r = CdrReader(raw, 'JointState')
    return {'stamp_ns': r.time('header.stamp'), 'frame_id': r.string('header.frame_id'),
            'name': r.string_sequence('name'), 'position': r.f64_sequence('position'),
            'velocity': r.f64_sequence('velocity'), 'effort': r.f64_sequence('effort')}


# --- diagnostic_msgs/DiagnosticArray ------------------------------------------------------------

def encode_diagnostic_array(stamp_ns, statuses, frame_id=''):
    """diagnostic_msgs/msg/DiagnosticArray.

    statuses: iterable of dicts {level: int 0..3 (OK, WARN, ERROR, STALE), name, message,
    hardware_id, values: {key: value}} (all strings; missing keys count as '' / {}).
    """
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    statuses = list(statuses)
    w.u32(len(statuses))
    for i, st in enumerate(statuses):
        level = st.get('level', 0)
        if isinstance(level, bytes):
            level = level[0] if level else 0
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= 3:
            raise ValueError(f'statuses[{i}].level: must be an int 0..3 (OK, WARN, ERROR, STALE), got {level!r}')
        w.u8(int(level))
        w.string(str(st.get('name', '')))
        w.string(str(st.get('message', '')))
        w.string(str(st.get('hardware_id', '')))
        values = st.get('values') or {}
        w.u32(len(values))
        for key, value in values.items():
            w.string(str(key))
            w.string(str(value))
    return w.getvalue()


def decode_diagnostic_array(raw):
    """diagnostic_msgs/msg/DiagnosticArray -> (stamp_ns, [status dicts as in encode_diagnostic_array])."""
    r = CdrReader(raw, 'DiagnosticArray')
    stamp_ns = r.time('header.stamp')
    r.string('header.frame_id')
    statuses = []
    for i in range(r.count('status', 17)):
        level = r.u8(f'status[{i}].level')
        st = {'level': level, 'name': r.string(f'status[{i}].name'),
              'message': r.string(f'status[{i}].message'),
              'hardware_id': r.string(f'status[{i}].hardware_id')}
        values = {}
        for j in range(r.count(f'status[{i}].values', 8)):
            key = r.string(f'status[{i}].values[{j}].key')
            values[key] = r.string(f'status[{i}].values[{j}].value')
        st['values'] = values
        statuses.append(st)
    return stamp_ns, statuses
