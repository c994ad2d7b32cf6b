"""rosbag2-compatible bag writer on the mcap library (``mcap.writer.Writer``), no ROS needed.

``BagWriter('bags/run1')`` writes the directory ``bags/run1/`` holding ``run1_0.mcap`` (then
``run1_1.mcap``... after each split) and ``metadata.yaml`` (version 9), the layout `ros2 bag
record` produces in Jazzy: MCAP profile ``ros2``; one schema per type, encoding ``ros2msg`` with the
definition text rosbag2 writes (msgdef); channels with message encoding ``cdr`` and metadata
``offered_qos_profiles`` (v9 string) and ``topic_type_hash`` (RIHS01); zstd chunks; log_time =
receive time, publish_time = send time (ns); at each split and at close the file's summary and
Statistics, a ``rosbag2`` metadata record (``serialized_metadata``) and an updated metadata.yaml.

Kept here because mcap does not do it: every chunk goes to the OS as soon as it is complete
(unbuffered file; chunks also close after ``chunk_max_duration_s`` of log time), so a hard kill
loses at most the open chunk; Schema and Channel records are also written outside the chunks, so
one damaged chunk cannot hide a channel from ``bag repair``; splitting; metadata.yaml.
"""
import os

import mcap.writer
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from . import msgdef
from .metadata import BagError, FileStats, TopicStats, bag_info_dict, dump_yaml, write_metadata_yaml
from .qos import dump_qos_profiles, qos_profile

LIBRARY = 'loco_vib bag writer (mcap)'
ZSTD_LEVEL = 1


class _ZstdLevel:
    """mcap 1.6 compresses chunks with ``zstandard.compress`` at zstd's default level 3; on accelerometer
    data level 1 gives the same ratio (0.70 vs 0.70 on bench_bag's stream) in 2/3 of the time, so the
    writer module is handed this stand-in for its ``zstandard`` name (it only calls ``compress``)."""

    def __init__(self, level):
        self.compress = zstandard.ZstdCompressor(level=level).compress


mcap.writer.zstandard = _ZstdLevel(ZSTD_LEVEL)


class _UnbufferedFile:
    """The stream handed to mcap's Writer: every write goes straight to the OS; counts bytes."""

    def __init__(self, path):
        self._f = open(path, 'xb', buffering=0)
        self.pos = 0

    def write(self, data):
        view = memoryview(data)
        while view:
            n = self._f.write(view)
            if not n:
                raise OSError(f'{self._f.name}: write returned 0 bytes')
            view = view[n:]
            self.pos += n
        return len(data)

    def tell(self):
        return self.pos

    def flush(self):
        pass

    def close(self):
        self._f.close()


class _Topic:
    def __init__(self, name, msg_type, qos_yaml, type_hash, serialization_format):
        self.name, self.msg_type, self.qos_yaml = name, msg_type, qos_yaml
        self.type_hash, self.serialization_format = type_hash, serialization_format
        self.channel_id = None
        self.message_count = 0

    def stats(self):
        return TopicStats(self.name, self.msg_type, self.qos_yaml, self.type_hash, self.serialization_format,
                          self.message_count)


class _McapFile:
    """One MCAP file being written: mcap's Writer plus chunk timing and what is safely on disk."""

    def __init__(self, path, chunk_size, chunk_max_duration_ns, compression):
        self.path = path
        self.stream = _UnbufferedFile(path)
        self.mcap = Writer(self.stream, chunk_size=1 << 62, compression=compression)  # chunks closed here
        self.mcap.start(profile='ros2', library=LIBRARY)
        self.chunk_size, self.chunk_max_duration_ns = chunk_size, chunk_max_duration_ns
        self.schema_ids = {}
        self.pending = self.pending_count = 0
        self.chunk_start = None
        self.start = self.end = None
        self.message_count = self.on_disk = 0

    def add_schema(self, msg_type, encoding, data):
        self.schema_ids[msg_type] = self.mcap.register_schema(msg_type, encoding, data)
        self._outside_chunks(Schema(id=self.schema_ids[msg_type], name=msg_type, encoding=encoding, data=data))

    def add_channel(self, topic, schema_id):
        meta = {'offered_qos_profiles': topic.qos_yaml, 'topic_type_hash': topic.type_hash}
        cid = self.mcap.register_channel(topic.name, topic.serialization_format, schema_id, meta)
        self._outside_chunks(Channel(id=cid, topic=topic.name, message_encoding=topic.serialization_format,
                                     schema_id=schema_id, metadata=meta))
        return cid

    def _outside_chunks(self, record):
        builder = RecordBuilder()
        record.write(builder)
        self.stream.write(builder.end())

    def add_message(self, channel_id, log_time, data, publish_time):
        self.mcap.add_message(channel_id, log_time, data, publish_time)
        self.pending += 31 + len(data)
        self.pending_count += 1
        self.message_count += 1
        if self.chunk_start is None:
            self.chunk_start = log_time
        self.start = log_time if self.start is None else min(self.start, log_time)
        self.end = log_time if self.end is None else max(self.end, log_time)
        if self.pending >= self.chunk_size or (self.chunk_max_duration_ns is not None
                                               and log_time - self.chunk_start >= self.chunk_max_duration_ns):
            self.flush()

    def flush(self):
        """Write the open chunk (mcap finalizes it) straight to the OS."""
        self.mcap.flush()
        self.on_disk += self.pending_count
        self.pending = self.pending_count = 0
        self.chunk_start = None

    def stats(self):
        start = self.start or 0
        return FileStats(os.path.basename(self.path), start, (self.end or start) - start, self.message_count)

    def abort(self):
        """Close without the open chunk and the summary: what a crash leaves (tests, error paths)."""
        self.stream.close()

    def finish(self, info):
        self.flush()
        self.mcap.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(info)})
        self.mcap.finish()
        self.stream.close()


class BagWriter:
    """Write a rosbag2 bag directory; use as a context manager or call ``close()``.

    out_dir: the bag directory (created; must not exist or be empty). File names are
        ``<basename(out_dir)>_<i>.mcap``.
    split_max_bytes: start a new file once the current one holds this many bytes (a file may exceed
        it by up to one chunk); None = no size split.
    split_max_duration_s: start a new file once the current one spans this much log time, s.
    chunk_size: uncompressed bytes per MCAP chunk.
    chunk_max_duration_s: a chunk is also written once its messages span this log time, s, so a hard
        kill loses at most that much.
    compression: 'zstd' (chunk compression) or 'none'.
    """

    def __init__(self, out_dir, *, split_max_bytes=None, split_max_duration_s=None, chunk_size=768 * 1024,
                 chunk_max_duration_s=1.0, compression='zstd', custom_data=None):
        self.out_dir = os.path.abspath(os.fspath(out_dir))
        for name, value, unit in (('split_max_bytes', split_max_bytes, 'bytes'),
                                  ('split_max_duration_s', split_max_duration_s, 's'), ('chunk_size', chunk_size, 'bytes')):
            if value is not None and value <= 0:
                raise ValueError(f'{name}: must be > 0 {unit}, got {value}')
        if compression not in ('zstd', 'none', ''):
            raise ValueError(f'compression: must be zstd|none, got {compression!r}')
        if os.path.exists(self.out_dir):
            if not os.path.isdir(self.out_dir):
                raise BagError(f'{self.out_dir}: exists and is not a directory')
            if os.listdir(self.out_dir):
                raise BagError(f'{self.out_dir}: bag directory already exists and is not empty')
        try:
            os.makedirs(self.out_dir, exist_ok=True)
        except OSError as exc:
            raise BagError(f'{self.out_dir}: cannot create bag directory ({exc.strerror})') from None
        self.name = os.path.basename(self.out_dir.rstrip(os.sep)) or 'bag'
        self.split_max_bytes = split_max_bytes
        self.split_max_duration_ns = None if split_max_duration_s is None else int(split_max_duration_s * 1e9)
        self.chunk_size = int(chunk_size)
        self.chunk_max_duration_ns = None if chunk_max_duration_s is None else int(chunk_max_duration_s * 1e9)
        self.compression = CompressionType.ZSTD if compression == 'zstd' else CompressionType.NONE
        self.custom_data = dict(custom_data or {})
        self._topics = {}
        self._schemas = {}       # msg_type -> (encoding, text bytes)
        self._files = []         # FileStats of finished files
        self._bytes_finished = 0
        self._on_disk_finished = 0
        self._file = None
        self.closed = False
        self._open_file()

    @property
    def files(self):
        """Paths of the bag's MCAP files so far (the current one last)."""
        names = [f.path for f in self._files] + ([os.path.basename(self._file.path)] if self._file else [])
        return [os.path.join(self.out_dir, n) for n in names]

    @property
    def message_count(self):
        """Messages accepted by write() (the open chunk included)."""
        return sum(t.message_count for t in self._topics.values())

    @property
    def messages_on_disk(self):
        """Messages in chunks already handed to the OS (what a crash now would keep)."""
        return self._on_disk_finished + (self._file.on_disk if self._file else 0)

    @property
    def bytes_written(self):
        """Bytes of the bag's MCAP files on disk so far."""
        return self._bytes_finished + (self._file.stream.pos if self._file else 0)

    @property
    def topics(self):
        """{topic name: msg_type}."""
        return {t.name: t.msg_type for t in self._topics.values()}

    def add_topic(self, name, msg_type, qos_profiles=None, *, type_hash=None, message_definition=None,
                  serialization_format='cdr'):
        """Register a topic before writing to it.

        msg_type: 'pkg/msg/Type'. qos_profiles: the publishers' offered QoS (list of dicts, see
        loco_vib.bag.qos), default one RELIABLE/VOLATILE/KEEP_LAST(10) profile; a str is taken as
        the serialized YAML. type_hash: RIHS01 string (default: rosbags' hash of the definition).
        message_definition: (encoding, text) to store instead of the installed .msg.
        """
        self._check_open()
        msg_type = msgdef.normalize_type_name(msg_type)
        if name in self._topics:
            if self._topics[name].msg_type != msg_type:
                raise BagError(f'topic {name}: already added with type {self._topics[name].msg_type}, not {msg_type}')
            return
        if not name.startswith('/'):
            raise ValueError(f'topic name {name!r}: must be absolute (start with /)')
        if msg_type not in self._schemas:
            if message_definition is None:
                try:
                    message_definition = msgdef.message_definition(msg_type)
                except msgdef.MessageDefinitionError:
                    message_definition = ('unknown', '')  # what rosbag2 writes for types it cannot find
            encoding, text = message_definition
            self._schemas[msg_type] = (encoding, text.encode('utf-8') if isinstance(text, str) else bytes(text))
            self._file.add_schema(msg_type, *self._schemas[msg_type])
        qos = [qos_profile()] if qos_profiles is None else qos_profiles
        topic = _Topic(name, msg_type, qos if isinstance(qos, str) else dump_qos_profiles(qos),
                       msgdef.type_hash(msg_type) if type_hash is None else type_hash, serialization_format)
        self._topics[name] = topic
        topic.channel_id = self._file.add_channel(topic, self._file.schema_ids[msg_type])

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Append one serialized message. log_time_ns: receive time, publish_time_ns: send time (ns)."""
        t = self._topics.get(topic)
        if t is None:
            self._check_open()
            raise BagError(f'topic {topic}: not added to the bag (call add_topic first)')
        log_time_ns = int(log_time_ns)
        f = self._file
        if f.start is not None and (
                (self.split_max_duration_ns is not None and log_time_ns - f.start >= self.split_max_duration_ns)
                or (self.split_max_bytes is not None and f.stream.pos + f.pending // 2 >= self.split_max_bytes)):
            self.split()
            f = self._file
        f.add_message(t.channel_id, log_time_ns, data, log_time_ns if publish_time_ns is None else int(publish_time_ns))
        t.message_count += 1

    def flush(self):
        """Write the chunk being filled to the OS (call periodically from a recorder)."""
        self._check_open()
        self._file.flush()

    def split(self):
        """Finish the current file (summary + metadata) and continue in the next one."""
        self._check_open()
        self._finish_file()
        self._open_file()
        for msg_type, (encoding, data) in self._schemas.items():
            self._file.add_schema(msg_type, encoding, data)
        for topic in self._topics.values():
            topic.channel_id = self._file.add_channel(topic, self._file.schema_ids[topic.msg_type])

    def close(self):
        """Finish the current file and write metadata.yaml. Safe to call twice."""
        if not self.closed:
            self._finish_file()
            self.closed = True

    def close_after_error(self):
        """After a failed write (disk full...): close the file as a crash would leave it, then write
        metadata.yaml from what is readable on disk. Returns the readable message count; raises
        BagError when even metadata.yaml cannot be written (the .mcap files stay for ``bag repair``)."""
        from .reader import open_bag  # the reader counts what really is on disk
        if self.closed:
            return self.messages_on_disk
        self.closed = True
        if self._file is not None:
            self._file.abort()
            self._file = None
        with open_bag(self.out_dir, warn=lambda _text: None) as bag:
            count = self._on_disk_finished = bag.verify()
            try:
                write_metadata_yaml(self.out_dir, bag.info())
            except OSError as exc:
                raise BagError(f'{self.out_dir}: cannot write metadata.yaml ({exc.strerror}); '
                               "run 'loco-vib bag repair' once there is space") from None
        return count

    def metadata(self):
        """The current ``rosbag2_bagfile_information`` dict (as metadata.yaml would hold it now)."""
        files = list(self._files) + ([self._file.stats()] if self._file and self._file.message_count else [])
        return bag_info_dict([t.stats() for t in self._topics.values()], files, self.custom_data)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False

    def _check_open(self):
        if self.closed:
            raise BagError(f'{self.out_dir}: bag writer is closed')

    def _open_file(self):
        path = os.path.join(self.out_dir, f'{self.name}_{len(self._files)}.mcap')
        try:
            self._file = _McapFile(path, self.chunk_size, self.chunk_max_duration_ns, self.compression)
        except OSError as exc:
            raise BagError(f'{path}: cannot create ({exc.strerror})') from None

    def _finish_file(self):
        f = self._file
        f.flush()
        files = self._files + [f.stats()]
        info = bag_info_dict([t.stats() for t in self._topics.values()], files, self.custom_data)
        f.finish(info)
        self._files.append(files[-1])
        self._bytes_finished += f.stream.pos
        self._on_disk_finished += f.on_disk
        self._file = None
        write_metadata_yaml(self.out_dir, info)
