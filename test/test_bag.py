"""loco_vib.bag against independent readers: rosbags (its own MCAP + CDR code) and the mcap library."""
import os
import re
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest
import yaml

from loco_vib.bag import BagError, BagWarning, BagWriter, msgdef, open_bag, repair_bag
from loco_vib.topics import cdr
from loco_vib.bag.qos import dump_qos_profiles, parse_qos_profiles, qos_profile

from mcap.reader import make_reader  # noqa: E402
from rosbags.rosbag2 import Reader as RosbagsReader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402
from cli_process import CLI

TS = get_typestore(Stores.ROS2_JAZZY)
TYPES = ['sensor_msgs/msg/PointCloud2', 'sensor_msgs/msg/JointState', 'rosgraph_msgs/msg/Clock',
         'diagnostic_msgs/msg/DiagnosticArray', 'rcl_interfaces/msg/ParameterEvent', 'std_msgs/msg/Header']
T0 = 1_765_000_000_123_456_789  # an epoch time in ns with a non-zero nanosecond part

# Every key rosbag2 Jazzy writes in metadata.yaml (rosbag2_storage yaml.hpp, version 9).
TOP_KEYS = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
            'topics_with_message_count', 'compression_format', 'compression_mode', 'relative_file_paths',
            'files', 'custom_data', 'ros_distro'}
TOPIC_KEYS = {'name', 'type', 'serialization_format', 'offered_qos_profiles', 'type_description_hash'}


@pytest.fixture(autouse=True)
def _ament_prefix(monkeypatch):
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.environ.get('AMENT_PREFIX_PATH') or sys.prefix)


# --- message definitions and type hashes ------------------------------------------------------

def _strip(text):
    """Field/constant lines of one .msg section with comments dropped and type names normalized."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            line = re.sub(r'\s*=\s*', '=', ' '.join(line.split()))
            out.append(re.sub(r'^(\w+)/(\w+)(\[|\s)', r'\1/msg/\2\3', line))
    return out


def _sections(text):
    parts = re.split(r'^={80}\nMSG: (\S+)\n', text, flags=re.M)
    sections = {'': _strip(parts[0])}
    for name, body in zip(parts[1::2], parts[2::2]):
        sections[msgdef.normalize_type_name(name)] = _strip(body)
    return sections


# The dependency sections rosbag2_cpp's LocalMessageDefinitionSource writes (worked out by hand from
# its rule: each type's field types as spelled, sorted, depth first, each once) -- the names
# Foxglove's parser resolves, since they are what the fields reference.
ROSBAG2_SECTIONS = {
    'sensor_msgs/msg/PointCloud2': ['sensor_msgs/PointField', 'std_msgs/Header', 'builtin_interfaces/Time'],
    'sensor_msgs/msg/JointState': ['std_msgs/Header', 'builtin_interfaces/Time'],
    'rosgraph_msgs/msg/Clock': ['builtin_interfaces/Time'],
    'diagnostic_msgs/msg/DiagnosticArray': ['diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue',
                                            'std_msgs/Header', 'builtin_interfaces/Time'],
    'rcl_interfaces/msg/ParameterEvent': ['builtin_interfaces/Time', 'rcl_interfaces/Parameter',
                                          'rcl_interfaces/ParameterValue'],
    'std_msgs/msg/Header': ['builtin_interfaces/Time'],
}


@pytest.mark.parametrize('msg_type', TYPES)
def test_msgdef_matches_rosbags(msg_type):
    encoding, text = msgdef.message_definition(msg_type)
    assert encoding == 'ros2msg'
    # rosbags parses our text into exactly the field definitions of its Jazzy store
    parsed = get_types_from_msg(text, msg_type)
    for name, fielddefs in parsed.items():
        assert fielddefs == TS.fielddefs[name], name
    ref_text, _ = TS.generate_msgdef(msg_type, ros_version=2)
    ours, ref = _sections(text), _sections(ref_text)
    assert set(ours) == set(ref)  # the same dependency set, each once
    for name in ref:
        # rosbags drops comments and rewrites bare names; compare field lines without the package prefix
        def bare(lines):
            return [re.sub(r'^\w+/msg/', '', ln) for ln in lines]
        assert bare(ours[name]) == bare(ref[name]), name
    # the ros2msg delimiter of rosbag2: a newline, 80 '=', then 'MSG: <name as the field spells it>'
    assert re.findall(r'^MSG: (.*)$', text, flags=re.M) == ROSBAG2_SECTIONS[msg_type]
    assert text.count('\n' + '=' * 80 + '\nMSG: ') == len(ROSBAG2_SECTIONS[msg_type])
    # the text starts with the installed .msg file itself, comments included
    pkg, _, name = msg_type.split('/')
    with open(os.path.join(sys.prefix, 'share', pkg, 'msg', name + '.msg'), encoding='utf-8') as f:
        assert text.startswith(f.read())


@pytest.mark.parametrize('msg_type', TYPES)
def test_type_hash_matches_rosbags(msg_type):
    h = msgdef.type_hash(msg_type)
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', h)
    assert h == TS.hash_rihs01(msg_type)


def test_msgdef_dependencies_and_errors():
    deps = msgdef.msg_dependencies('Header header\nPointField[] f  # c\nfoo/Bar[<=3] b\nstring<=5 s\nint8 X=1\n', 'pkg')
    assert deps == ['foo/Bar', 'pkg/Header', 'pkg/PointField']  # rosbag2: sorted, as spelled
    with pytest.raises(msgdef.MessageDefinitionError, match='no_such_pkg'):
        msgdef.message_definition('no_such_pkg/msg/Nothing')
    assert msgdef.type_hash('no_such_pkg/msg/Nothing') == ''
    with pytest.raises(msgdef.MessageDefinitionError, match='pkg/msg/Type'):
        msgdef.normalize_type_name('justonename')


# --- CDR --------------------------------------------------------------------------------------

def test_accel_block_against_rosbags():
    rng = np.random.default_rng(1)
    accel = rng.normal(scale=30.0, size=(1000, 3))
    raw = cdr.encode_accel_block('axlebox_left', T0, 20480.0, accel)
    assert raw[:4] == b'\x00\x01\x00\x00'
    msg = TS.deserialize_cdr(raw, 'sensor_msgs/msg/PointCloud2')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(T0, 10**9)
    assert msg.header.frame_id == 'axlebox_left'
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 1000, 16, 16000)
    assert not msg.is_bigendian and msg.is_dense
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ('t', 0, 7, 1), ('ax', 4, 7, 1), ('ay', 8, 7, 1), ('az', 12, 7, 1)]
    block = np.frombuffer(msg.data.tobytes(), dtype='<f4').reshape(1000, 4)
    np.testing.assert_array_equal(block[:, 1:], accel.astype(np.float32))
    np.testing.assert_array_equal(block[:, 0], (np.arange(1000) / 20480.0).astype(np.float32))
    # rosbags re-serializes to the same bytes (zero padding on both sides), and we decode its bytes
    ref = TS.serialize_cdr(msg, 'sensor_msgs/msg/PointCloud2')
    assert ref == raw
    stamp, frame, t, a = cdr.decode_accel_block(bytes(ref))
    assert (stamp, frame) == (T0, 'axlebox_left')
    np.testing.assert_array_equal(a, accel.astype(np.float32).astype(np.float64))
    np.testing.assert_allclose(t, np.arange(1000) / 20480.0, rtol=1e-7)


def test_accel_block_rejects_malformed():
    good = cdr.encode_accel_block('p', T0, 1000.0, np.zeros((8, 3)))
    with pytest.raises(ValueError, match='truncated'):
        cdr.decode_accel_block(good[:-20])
    with pytest.raises(ValueError, match='CDR header'):
        cdr.decode_accel_block(b'\x00\x01')
    with pytest.raises(ValueError, match='encapsulation'):
        cdr.decode_accel_block(b'\x07\x07\x00\x00' + good[4:])
    bad_fields = cdr.encode_point_cloud(T0, 'p', [('x', 0, 7, 1), ('y', 4, 7, 1), ('z', 8, 7, 1)], b'\0' * 12 * 8,
                                        width=8, point_step=12)
    with pytest.raises(ValueError, match='PointCloud2.fields'):
        cdr.decode_accel_block(bad_fields)
    fields = [(n, 4 * i, 7, 1) for i, n in enumerate(cdr.ACCEL_FIELDS)]
    with pytest.raises(ValueError, match='PointCloud2.data'):
        cdr.decode_accel_block(cdr.encode_point_cloud(T0, 'p', fields, b'\0' * 16 * 7, width=8, point_step=16))
    with pytest.raises(ValueError, match='row_step'):
        cdr.decode_accel_block(cdr.encode_point_cloud(T0, 'p', fields, b'\0' * 128, width=8, point_step=16,
                                                      row_step=100))
    with pytest.raises(ValueError, match='height'):
        cdr.decode_accel_block(cdr.encode_point_cloud(T0, 'p', fields, b'\0' * 128, width=4, height=2,
                                                      point_step=16))
    with pytest.raises(ValueError, match=r'accel_n3: expected shape \(n, 3\)'):
        cdr.encode_accel_block('p', T0, 1000.0, np.zeros((8, 2)))
    with pytest.raises(ValueError, match='sample_rate_hz'):
        cdr.encode_accel_block('p', T0, 0.0, np.zeros((8, 3)))
    # a huge claimed sequence length must not allocate: clean ValueError
    raw = bytearray(good)
    raw[4 + 8 + 4 + 2 + 2 + 4 + 4:4 + 8 + 4 + 2 + 2 + 4 + 4 + 4] = (2**31).to_bytes(4, 'little')
    with pytest.raises(ValueError):
        cdr.decode_accel_block(bytes(raw))


def test_joint_state_clock_diagnostics_against_rosbags():
    raw = cdr.encode_joint_state(T0, ['motor_shaft', 'axle'], [1.5, -2.25], [314.0, 51.0], [2000.0, 11000.0])
    msg = TS.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
    assert msg.name == ['motor_shaft', 'axle']
    np.testing.assert_array_equal(msg.position, [1.5, -2.25])
    np.testing.assert_array_equal(msg.velocity, [314.0, 51.0])
    np.testing.assert_array_equal(msg.effort, [2000.0, 11000.0])
    assert TS.serialize_cdr(msg, 'sensor_msgs/msg/JointState') == raw
    # odd-length strings force the 8-byte alignment of the float64 arrays to insert padding
    ref = TS.serialize_cdr(TS.types['sensor_msgs/msg/JointState'](
        header=TS.types['std_msgs/msg/Header'](stamp=TS.types['builtin_interfaces/msg/Time'](sec=3, nanosec=4),
                                               frame_id='f'),
        name=['a'], position=np.array([7.0]), velocity=np.array([], dtype=np.float64),
        effort=np.array([8.0])), 'sensor_msgs/msg/JointState')
    d = cdr.decode_joint_state(bytes(ref))
    assert d['stamp_ns'] == 3_000_000_004 and d['frame_id'] == 'f' and d['name'] == ['a']
    assert list(d['position']) == [7.0] and list(d['velocity']) == [] and list(d['effort']) == [8.0]
    ours = TS.deserialize_cdr(cdr.encode_joint_state(3_000_000_004, ['a'], [7.0], [], [8.0], frame_id='f'),
                              'sensor_msgs/msg/JointState')
    assert TS.serialize_cdr(ours, 'sensor_msgs/msg/JointState') == ref
    with pytest.raises(ValueError, match='JointState.position'):
        cdr.encode_joint_state(T0, ['a', 'b'], [1.0], [], [])

    for ns in (0, T0, -1, 2**31 * 10**9 - 1):
        msg = TS.deserialize_cdr(cdr.encode_clock(ns), 'rosgraph_msgs/msg/Clock')
        assert msg.clock.sec * 10**9 + msg.clock.nanosec == ns
        assert cdr.decode_clock(TS.serialize_cdr(msg, 'rosgraph_msgs/msg/Clock')) == ns
    with pytest.raises(ValueError, match='int32'):
        cdr.encode_clock(2**31 * 10**9)

    statuses = [{'level': 2, 'name': 'loco_vib_monitor: axlebox_left bpfo', 'message': 'band above threshold',
                 'hardware_id': 'bearing_left', 'values': {'rms_g': '0.31', 'peak_hz': '93.5'}},
                {'level': 0, 'name': 'x', 'message': '', 'hardware_id': '', 'values': {}},
                {'level': 3, 'name': 'é', 'message': 'stale', 'hardware_id': 'h', 'values': {'k': ''}}]
    raw = cdr.encode_diagnostic_array(T0, statuses)
    msg = TS.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
    got = [{'level': s.level, 'name': s.name, 'message': s.message, 'hardware_id': s.hardware_id,
            'values': {kv.key: kv.value for kv in s.values}} for s in msg.status]
    assert got == statuses
    stamp, decoded = cdr.decode_diagnostic_array(bytes(TS.serialize_cdr(msg, 'diagnostic_msgs/msg/DiagnosticArray')))
    assert stamp == T0 and decoded == statuses
    with pytest.raises(ValueError, match=r'statuses\[0\].level'):
        cdr.encode_diagnostic_array(T0, [{'level': 4}])


# --- writing and reading bags ------------------------------------------------------------------

def _stream(n_blocks=40, points=('axlebox_left', 'axlebox_right'), block=1000, rate_hz=20480.0):
    """A loco_vib-like stream: (topic, type, raw, log_time) tuples in log-time order."""
    rng = np.random.default_rng(7)
    out = []
    dt = int(block / rate_hz * 1e9)
    for k in range(n_blocks):
        t = T0 + k * dt
        for j, p in enumerate(points):
            # a sine plus noise: compressible enough that zstd chunks are kept compressed
            acc = np.round(np.sin(np.arange(block)[:, None] * 0.01 * (j + 1) + np.arange(3)) * 8, 2)
            acc = acc + np.round(rng.normal(size=(block, 3)), 1)
            out.append((f'/loco_vib/accel/{p}', 'sensor_msgs/msg/PointCloud2',
                        cdr.encode_accel_block(p, t, rate_hz, acc), t + 1000 + j))
        out.append(('/loco_vib/joint_states', 'sensor_msgs/msg/JointState',
                    cdr.encode_joint_state(t, ['motor_shaft', 'axle'], [k, k / 5.0], [335.0, 67.0], [2e3, 1e4]),
                    t + 5000))
        out.append(('/clock', 'rosgraph_msgs/msg/Clock', cdr.encode_clock(t - T0), t + 6000))
        if k % 10 == 0:
            out.append(('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                        cdr.encode_diagnostic_array(t, [{'level': k % 4, 'name': f's{k}', 'values': {'k': str(k)}}]),
                        t + 7000))
    return out


QOS = {'/loco_vib/accel/axlebox_left': [qos_profile('best_effort', depth=5)],
       '/loco_vib/accel/axlebox_right': [qos_profile('best_effort', depth=5), qos_profile('best_effort', depth=5)],
       '/clock': [qos_profile('reliable', 'transient_local', depth=1)]}


def mcap_write_stream(w, stream):
    """Start the mcap library's Writer ``w`` and add the stream (a ros2msg schema and a channel per topic)."""
    w.start(profile='ros2', library='test')
    ids = {}
    for topic, msg_type, raw, t in stream:
        if topic not in ids:
            sid = w.register_schema(msg_type, 'ros2msg', msgdef.message_definition(msg_type)[1].encode())
            ids[topic] = w.register_channel(topic, 'cdr', sid)
        w.add_message(ids[topic], log_time=t, data=raw, publish_time=t)


def _write(out_dir, stream, **kw):
    with BagWriter(out_dir, **kw) as w:
        for topic, msg_type, raw, t in stream:
            w.add_topic(topic, msg_type, QOS.get(topic))
            w.write(topic, raw, t, publish_time_ns=t - 500)
    return w


def _rosbags_read_all(path):
    with RosbagsReader(path) as r:
        conns = {c.topic: c for c in r.connections}
        msgs = []
        for c, t, raw in r.messages():
            TS.deserialize_cdr(raw, c.msgtype)  # every message decodes against the Jazzy store
            msgs.append((c.topic, t, bytes(raw)))
        facts = {'message_count': r.message_count, 'duration': r.duration}
        return facts, conns, msgs


def test_bag_roundtrip_rosbags_and_mcap(tmp_path):
    stream = _stream()
    out = tmp_path / 'run1'
    _write(out, stream)
    assert sorted(os.listdir(out)) == ['metadata.yaml', 'run1_0.mcap']
    expected = [(tp, t, raw) for tp, _, raw, t in stream]

    # rosbags on the directory and on the bare file
    for path in (out, out / 'run1_0.mcap'):
        r, conns, msgs = _rosbags_read_all(path)
        assert sorted(msgs, key=lambda m: m[1]) == sorted(expected, key=lambda m: m[1])
        assert set(conns) == {tp for tp, *_ in stream}
        assert conns['/loco_vib/accel/axlebox_left'].msgtype == 'sensor_msgs/msg/PointCloud2'
        qos = conns['/loco_vib/accel/axlebox_right'].ext.offered_qos_profiles
        assert len(qos) == 2 and all(q.reliability.name == 'BEST_EFFORT' and q.depth == 5 for q in qos)
        assert conns['/clock'].ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
        # the embedded schema text registers in a fresh store and decodes the messages
        ts2 = get_typestore(Stores.EMPTY)
        for c in conns.values():
            ts2.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        assert ts2.deserialize_cdr(msgs[0][2], conns[msgs[0][0]].msgtype) is not None
    r, conns, _ = _rosbags_read_all(out)
    assert r['message_count'] == len(stream)
    assert r['duration'] == max(t for *_, t in stream) - min(t for *_, t in stream) + 1
    for c in conns.values():
        assert c.digest == TS.hash_rihs01(c.msgtype)

    # the mcap library
    with open(out / 'run1_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(stream)
        assert summary.statistics.message_start_time == min(t for *_, t in stream)
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        for s in summary.schemas.values():
            assert s.data.decode() == msgdef.message_definition(s.name)[1]
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert ch.metadata['topic_type_hash'] == TS.hash_rihs01(summary.schemas[ch.schema_id].name)
            assert parse_qos_profiles(ch.metadata['offered_qos_profiles']) == parse_qos_profiles(
                dump_qos_profiles(QOS.get(ch.topic, [qos_profile()])))
        assert summary.chunk_indexes and {ci.compression for ci in summary.chunk_indexes} == {'zstd'}
        n = 0
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            n += 1
            assert message.publish_time == message.log_time - 500
        assert n == len(stream)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        serialized = yaml.safe_load(meta['rosbag2']['serialized_metadata'])
        assert serialized['message_count'] == len(stream) and serialized['version'] == 9

    # our reader: same messages in log-time order, topics/QoS/hash, filters
    with open_bag(out) as bag:
        assert bag.complete and not bag.warnings
        got = [(tp, t, raw) for tp, _, t, raw in bag.messages()]
        assert got == sorted(expected, key=lambda m: m[1])
        assert bag.message_count == len(stream)
        assert bag.topics['/clock'].qos_profiles[0]['durability'] == 'transient_local'
        assert bag.topics['/clock'].type_hash == TS.hash_rihs01('rosgraph_msgs/msg/Clock')
        t_mid = stream[len(stream) // 2][3]
        sel = list(bag.messages(topics=['/clock', '/diagnostics'], start_time_ns=t_mid))
        assert sel == [(tp, ty, t, raw) for tp, ty, raw, t in sorted(stream, key=lambda m: m[3])
                       if tp in ('/clock', '/diagnostics') and t >= t_mid]


def test_metadata_yaml_has_rosbag2_keys(tmp_path):
    stream = _stream(n_blocks=10)
    _write(tmp_path / 'bag', stream, custom_data={'scenario': 'healthy'})
    with open(tmp_path / 'bag' / 'metadata.yaml') as f:
        doc = yaml.safe_load(f)
    info = doc['rosbag2_bagfile_information']
    assert set(info) == TOP_KEYS
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap' and info['ros_distro'] == 'jazzy'
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['custom_data'] == {'scenario': 'healthy'}
    assert info['message_count'] == len(stream)
    assert info['starting_time']['nanoseconds_since_epoch'] == min(t for *_, t in stream)
    assert info['relative_file_paths'] == ['bag_0.mcap'] == [f['path'] for f in info['files']]
    assert set(info['files'][0]) == {'path', 'starting_time', 'duration', 'message_count'}
    for entry in info['topics_with_message_count']:
        tm = entry['topic_metadata']
        assert set(tm) == TOPIC_KEYS
        assert isinstance(tm['offered_qos_profiles'], str)  # v9: a YAML string, like rosbag2's YAML::Dump
        qos = yaml.safe_load(tm['offered_qos_profiles'])
        assert qos[0]['history'] in ('keep_last', 'keep_all') and 'liveliness_lease_duration' in qos[0]
        assert tm['type_description_hash'] == TS.hash_rihs01(tm['type'])
        assert entry['message_count'] == sum(1 for tp, *_ in stream if tp == tm['name'])


def test_splits_by_size_and_duration(tmp_path):
    stream = _stream(n_blocks=60)
    span_s = (stream[-1][3] - stream[0][3]) / 1e9
    w = _write(tmp_path / 'dur', stream, split_max_duration_s=span_s / 3.5, chunk_size=64 * 1024)
    assert len(w.files) == 4
    w = _write(tmp_path / 'size', stream, split_max_bytes=400_000, chunk_size=64 * 1024)
    sizes = [os.path.getsize(p) for p in w.files]
    assert len(sizes) >= 3 and all(s < 400_000 + 64 * 1024 + 20_000 for s in sizes)
    for name in ('dur', 'size'):
        path = tmp_path / name
        info = yaml.safe_load(open(path / 'metadata.yaml'))['rosbag2_bagfile_information']
        files = sorted(os.listdir(path))
        assert info['relative_file_paths'] == [f'{name}_{i}.mcap' for i in range(len(files) - 1)]
        assert sum(f['message_count'] for f in info['files']) == len(stream) == info['message_count']
        r, conns, msgs = _rosbags_read_all(path)
        assert len(msgs) == len(stream)
        for p in info['relative_file_paths']:  # every file is a complete bag on its own
            with open(path / p, 'rb') as f:
                summary = make_reader(f).get_summary()
                assert summary.statistics.message_count == next(
                    x['message_count'] for x in info['files'] if x['path'] == p)
                assert len(summary.channels) == len(conns)
        with open_bag(path) as bag:
            assert [m[3] for m in bag.messages()] == [raw for *_, raw, _ in sorted(stream, key=lambda m: m[3])]


def _killed_bag(path, stream):
    """What a hard-killed recorder leaves: chunks flushed so far, no summary, no metadata.yaml."""
    w = BagWriter(path, chunk_size=100_000)
    for topic, msg_type, raw, t in stream:
        w.add_topic(topic, msg_type, QOS.get(topic))
        w.write(topic, raw, t)
    w._file.abort()
    return w


def test_killed_and_truncated_bag_recovery(tmp_path):
    stream = _stream(n_blocks=40)
    ordered = [(tp, t, raw) for tp, _, raw, t in sorted(stream, key=lambda m: m[3])]
    _killed_bag(tmp_path / 'killed', stream)
    path = tmp_path / 'killed'
    assert not (path / 'metadata.yaml').exists()
    with pytest.warns(BagWarning, match='no summary'):
        bag = open_bag(path)
    with bag:
        got = [(tp, t, raw) for tp, _, t, raw in bag.messages()]
    # everything but the chunk that was being filled is there, in order
    assert 0 < len(stream) - len(got) <= 100_000 // 16_000 * 2 + 10
    assert got == ordered[:len(got)]

    # cut a file in the middle of a chunk
    mcap_path = path / 'killed_0.mcap'
    size = os.path.getsize(mcap_path)
    os.truncate(mcap_path, size * 6 // 10)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        with open_bag(mcap_path) as bag:
            cut = [(tp, t, raw) for tp, _, t, raw in bag.messages()]
            n_info = bag.message_count
    assert any('cut off' in str(c.message) for c in caught)
    assert 0 < len(cut) < len(got) and cut == ordered[:len(cut)] and n_info == len(cut)

    # repair: rosbags then reads the directory (it needs metadata.yaml) and the bare file
    report = repair_bag(path)
    assert report['files_rewritten'] == [str(mcap_path)] and report['message_count'] == len(cut)
    assert (path / 'killed_0.mcap.orig').exists()
    r, conns, msgs = _rosbags_read_all(path)
    assert [(tp, t, raw) for tp, t, raw in msgs] == cut
    assert conns['/clock'].ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
    with open(mcap_path, 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == len(cut)
    with open_bag(path) as bag:
        assert bag.complete and not bag.warnings
    report = repair_bag(path)
    assert report['files_rewritten'] == []  # nothing left to repair


@pytest.mark.filterwarnings('ignore::loco_vib.bag.BagWarning')
@pytest.mark.parametrize('with_summary', [True, False])
def test_corrupt_chunk_in_the_middle(tmp_path, with_summary):
    stream = _stream(n_blocks=40)
    path = tmp_path / 'bag'
    if with_summary:
        _write(path, stream, chunk_size=100_000)
    else:
        _killed_bag(path, stream)
    mcap_path = path / 'bag_0.mcap'
    with open_bag(mcap_path) as bag:
        chunks = sorted(bag.files[0].chunks, key=lambda c: c.chunk_start_offset)  # mcap ChunkIndex records
        before = {t for _, _, t, _ in bag.messages()}
        assert len(chunks) >= 5
        victim = chunks[len(chunks) // 2]
        victim_times = sorted(m.log_time for m in bag.files[0].chunk_messages(victim))  # mcap Message records
    with open(mcap_path, 'r+b') as f:  # overwrite part of the compressed payload
        f.seek(victim.chunk_start_offset + victim.chunk_length - victim.compressed_size * 2 // 3)
        f.write(b'\xde\xad\xbe\xef' * 64)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        with open_bag(mcap_path) as bag:
            got = list(bag.messages())
    assert any('damaged' in str(c.message) for c in caught)
    times = {t for _, _, t, _ in got}
    assert sorted(before - times) == victim_times  # exactly the damaged chunk's messages are lost
    assert len(got) == len(before) - len(victim_times)

    # a chunk header destroyed in the scan path: resync to the next chunk
    if not with_summary:
        with open(mcap_path, 'r+b') as f:
            f.seek(chunks[1].chunk_start_offset)
            f.write(b'\x00' * 40)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            with open_bag(mcap_path) as bag:
                got2 = list(bag.messages())
        assert any('unreadable data' in str(c.message) for c in caught)
        assert len(got2) < len(got) and [m[2] for m in got2] == sorted(m[2] for m in got2)


def test_reads_rosbags_written_bag(tmp_path):
    """A bag by another tool (rosbags' writer: schemas/channels its own way, v9 metadata)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    stream = _stream(n_blocks=5)
    out = tmp_path / 'other'
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, msg_type, raw, t in stream:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg_type, typestore=TS)
            w.write(conns[topic], t, raw)
    for path in (out, next(out.glob('*.mcap'))):
        with open_bag(path) as bag:
            assert bag.complete
            assert [(tp, t, raw) for tp, _, t, raw in bag.messages()] == [
                (tp, t, raw) for tp, _, raw, t in sorted(stream, key=lambda m: m[3])]
            assert bag.topics['/clock'].msg_type == 'rosgraph_msgs/msg/Clock'


def test_errors_are_one_line(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        open_bag(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no .mcap files'):
        open_bag(tmp_path / 'empty')
    (tmp_path / 'junk.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='not an MCAP file'):
        open_bag(tmp_path / 'junk.mcap')
    _write(tmp_path / 'exists', _stream(n_blocks=1))
    with pytest.raises(BagError, match='not empty'):
        BagWriter(tmp_path / 'exists')
    with BagWriter(tmp_path / 'w') as w:
        with pytest.raises(BagError, match='add_topic'):
            w.write('/nope', b'\x00\x01\x00\x00', 1)
        with pytest.raises(ValueError, match='absolute'):
            w.add_topic('relative', 'rosgraph_msgs/msg/Clock')
    with pytest.raises(BagError, match='closed'):
        w.add_topic('/x', 'rosgraph_msgs/msg/Clock')


def test_cli_info_and_repair(tmp_path):
    stream = _stream(n_blocks=20)
    _killed_bag(tmp_path / 'k', stream)
    env = dict(os.environ)
    cmd = [*CLI, 'bag']
    res = subprocess.run(cmd + ['info', str(tmp_path / 'k')], capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    assert 'incomplete' in res.stdout and 'warning: ' in res.stderr
    assert re.search(r'/loco_vib/accel/axlebox_left\s+sensor_msgs/msg/PointCloud2\s+\d+\s+best_effort/volatile',
                     res.stdout)
    res = subprocess.run(cmd + ['repair', str(tmp_path / 'k')], capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 0 and 'rewrote' in res.stdout
    res = subprocess.run(cmd + ['info', str(tmp_path / 'k')], capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 0 and 'incomplete' not in res.stdout and res.stderr == ''
    res = subprocess.run(cmd + ['info', str(tmp_path / 'nope')], capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and 'no such bag' in res.stderr
    shutil.rmtree(tmp_path / 'k')


@pytest.mark.filterwarnings('ignore::loco_vib.bag.BagWarning')
@pytest.mark.parametrize('chunked', [True, False])
def test_reads_mcap_library_files_finished_or_not(tmp_path, chunked):
    """Files by the mcap library: its schemas/channels sit inside chunks, or there are no chunks at all."""
    from mcap.writer import Writer
    stream = _stream(n_blocks=12)
    ordered = [(tp, t, raw) for tp, _, raw, t in sorted(stream, key=lambda m: m[3])]
    for finish in (True, False):
        path = tmp_path / f'lib_{finish}.mcap'
        with open(path, 'wb') as f:
            w = Writer(f, chunk_size=50_000, use_chunking=chunked)
            mcap_write_stream(w, stream)
            if finish:
                w.finish()
            else:
                w.flush()  # a writer killed after its last flush: no summary
        with open_bag(path) as bag:
            assert bag.complete == finish
            got = [(tp, t, raw) for tp, _, t, raw in bag.messages()]
            assert got == ordered
            assert bag.topics['/clock'].msg_type == 'rosgraph_msgs/msg/Clock'
            assert bag.message_count == len(stream)
