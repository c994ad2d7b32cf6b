"""rosbag2 bag writer on ``mcap.writer.Writer``: ``BagWriter('bags/run1')`` -> ``run1_0.mcap`` (``_1``...
after a split) + ``metadata.yaml`` v9, as `ros2 bag record` writes them in Jazzy: profile ``ros2``,
``ros2msg`` schemas with rosbag2's text (msgdef), ``cdr`` channels with ``offered_qos_profiles`` and
``topic_type_hash`` metadata, zstd chunks, summary, Statistics and a ``rosbag2`` metadata record.

Kept here because mcap does not do it: each chunk goes to the OS when it closes (the file is flushed;
chunks also close after ``chunk_max_duration_s`` of log time), so a hard kill loses at most the open
chunk; Schema/Channel records are repeated outside the chunks so that one damaged chunk cannot hide
a channel from ``bag repair``; splitting; metadata.yaml.
"""
import contextlib
import math
import os
import shutil
import threading
import types

import mcap.writer
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from . import msgdef
from .metadata import METADATA_FILE, BagError, FileStats, TopicInfo, bag_info_dict, write_metadata_yaml
from .qos import dump_qos_profiles, dump_yaml, qos_profile

# mcap 1.6 compresses chunks with zstandard.compress at level 3 (a new context per chunk) and has no
# option for the level (1.6.0 is the newest release). Level 1 gives nearly the same ratio on
# accelerometer data (0.73 against 0.72 on bags/sample) in 40 % of the time, and one compressor per
# thread saves a further 10 % (ZstdCompressor is not thread-safe). mcap.writer calls the module
# global ``zstandard.compress``; it is replaced once by a shim that compresses at level 1 only while
# a McapFile of this thread is closing a chunk (``_level1_chunks``), and otherwise is
# ``zstandard.compress`` itself, so any other mcap Writer in the process writes what mcap writes.
_compressors = threading.local()


class _ScopedZstd(types.ModuleType):
    """Stand-in for the ``zstandard`` module in mcap.writer (which uses only ``compress``)."""

    def __init__(self):
        super().__init__('zstandard')

    def __getattr__(self, name):
        return getattr(zstandard, name)

    @staticmethod
    def compress(data, *args, **kwargs):
        if getattr(_compressors, 'depth', 0) and not args and not kwargs:
            if not hasattr(_compressors, 'zstd'):
                _compressors.zstd = zstandard.ZstdCompressor(level=1)
            return _compressors.zstd.compress(data)
        return zstandard.compress(data, *args, **kwargs)


@contextlib.contextmanager
def _level1_chunks():
    """Chunks closed by this thread inside the block are compressed at zstd level 1."""
    _compressors.depth = getattr(_compressors, 'depth', 0) + 1
    try:
        yield
    finally:
        _compressors.depth -= 1


if mcap.writer.zstandard is zstandard:    # once (a second import of this module finds the shim)
    mcap.writer.zstandard = _ScopedZstd()


class McapFile(Writer):
    """One MCAP file (see the module docstring): chunks of ``chunk_size`` uncompressed bytes or
    ``chunk_max_duration_ns`` of log time; ids by name in ``schema_ids``, by topic in ``channel_ids``."""

    def __init__(self, path, chunk_size=768 * 1024, chunk_max_duration_ns=math.inf,
                 compression=CompressionType.ZSTD):
        self.path, self.stream, self.chunk_size = path, open(path, 'xb'), chunk_size
        super().__init__(self.stream, chunk_size=1 << 62, compression=compression)   # chunks closed here
        self.chunk_max_duration_ns = chunk_max_duration_ns
        self.message_count = self.on_disk = self.pending = 0   # messages accepted, on disk; open chunk bytes
        self.chunk_start, self.first, self.last = math.inf, math.inf, 0   # log times, ns
        self.schema_ids, self.channel_ids = {}, {}
        self.start(profile='ros2', library='loco_vib bag writer (mcap)')

    def _outside_chunks(self, record):
        record.write(builder := RecordBuilder())
        self.stream.write(builder.end())

    def register_schema(self, name, encoding, data):
        self.schema_ids[name] = sid = super().register_schema(name, encoding, data)
        self._outside_chunks(Schema(id=sid, name=name, encoding=encoding, data=data))
        return sid

    def register_channel(self, topic, message_encoding, schema_id, metadata):
        self.channel_ids[topic] = cid = super().register_channel(topic, message_encoding, schema_id, metadata)
        self._outside_chunks(Channel(id=cid, topic=topic, message_encoding=message_encoding,
                                     schema_id=schema_id, metadata=metadata))
        return cid

    def add_message(self, channel_id, log_time, data, publish_time):
        Writer.add_message(self, channel_id, log_time, data, publish_time)   # (faster than super() here)
        self.message_count += 1
        self.pending += 31 + len(data)   # the Message record's size
        if log_time < self.chunk_start:   # compares, not min/max: this runs for every message
            self.chunk_start, self.first = log_time, min(self.first, log_time)
        if log_time > self.last:
            self.last = log_time
        if self.pending >= self.chunk_size or log_time - self.chunk_start >= self.chunk_max_duration_ns:
            self.flush()

    def flush(self):
        """Close the open chunk and flush the file to the OS."""
        with _level1_chunks():
            super().flush()
        self.on_disk, self.chunk_start, self.pending = self.message_count, math.inf, 0

    def close(self, info):
        """Write the open chunk, a ``rosbag2`` metadata record (info: metadata.yaml's dict), the summary."""
        self.flush()
        self.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(info)})
        with _level1_chunks():   # the chunk is empty after flush(); finish() would close any other
            self.finish()
        self.stream.close()

    def abort(self):
        """Close without the open chunk and the summary: what a crash leaves."""
        with contextlib.suppress(OSError):   # a full disk: the buffer is lost, the chunks before it are not
            self.stream.close()


def check_new_bag_directory(path):
    """BagError when ``path`` cannot be a new bag's directory: it is a file or a directory that is not
    empty (a missing or empty directory is fine). Returns ``path``."""
    if os.path.exists(path) and (not os.path.isdir(path) or os.listdir(path)):
        raise BagError(f'{path}: exists and is a file or a bag directory that is not empty')
    return path


def remove_bag_directory(path):
    """Remove the bag directory ``path`` (to write a new bag there); BagError, nothing removed, when it
    is not one: a file, or a directory holding anything but ``*.mcap``, ``*.mcap.orig`` (``bag repair``'s
    backups) and ``metadata.yaml``. A missing path is fine."""
    if not os.path.lexists(path):
        return
    if os.path.islink(path) or not os.path.isdir(path):
        raise BagError(f'{path}: exists and is not a bag directory: not removed')
    other = sorted(e for e in os.listdir(path) if not (e.endswith(('.mcap', '.mcap.orig')) or e == METADATA_FILE)
                   or not os.path.isfile(os.path.join(path, e)))
    if other:
        raise BagError(f'{path}: not a bag directory (holds {", ".join(other[:3])}{", ..." if len(other) > 3 else ""})'
                       ': not removed')
    shutil.rmtree(path)


def create_bag_directory(path):
    """Create the directory of a new bag at ``path`` (check_new_bag_directory first); BagError when it
    cannot be created. Returns ``path``."""
    check_new_bag_directory(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise BagError(f'{path}: cannot create bag directory ({exc.strerror})') from None
    return path


class BagWriter(contextlib.AbstractContextManager):
    """Write a rosbag2 bag directory; use as a context manager or call ``close()``.

    out_dir: the bag directory (created; must not exist or be empty); files ``<basename>_<i>.mcap``.
    split_max_bytes / split_max_duration_s: start a new file beyond this size (bytes, exceeded by at
        most one chunk) / log-time span (s); None = off. Each file holds at least one chunk.
        chunk_size: uncompressed bytes per chunk.
    chunk_max_duration_s: a chunk is also closed once its messages span this log time, s.
    compression: 'zstd' or 'none'. custom_data: metadata.yaml's custom_data mapping.
    """

    def __init__(self, out_dir, *, split_max_bytes=None, split_max_duration_s=None, chunk_size=768 * 1024,
                 chunk_max_duration_s=1.0, compression='zstd', custom_data=None):
        self.out_dir = os.path.abspath(os.fspath(out_dir))
        for name, value, unit in (('split_max_bytes', split_max_bytes, 'bytes'),
                                  ('split_max_duration_s', split_max_duration_s, 's'),
                                  ('chunk_size', chunk_size, 'bytes')):
            if value is not None and value <= 0:
                raise ValueError(f'{name}: must be > 0 {unit}, got {value}')
        if compression not in ('zstd', 'none', ''):
            raise ValueError(f'compression: must be zstd|none, got {compression!r}')
        create_bag_directory(self.out_dir)
        self.name = os.path.basename(self.out_dir.rstrip(os.sep)) or 'bag'
        self._splitting = split_max_bytes is not None or split_max_duration_s is not None
        self._split_bytes = math.inf if split_max_bytes is None else split_max_bytes
        self._split_ns = math.inf if split_max_duration_s is None else int(split_max_duration_s * 1e9)
        chunk_ns = math.inf if chunk_max_duration_s is None else int(chunk_max_duration_s * 1e9)
        compression = CompressionType.ZSTD if compression == 'zstd' else CompressionType.NONE
        self._file_args = (int(chunk_size), chunk_ns, compression)
        self.custom_data = dict(custom_data or {})
        self._topics, self._schemas = {}, {}   # schemas: msg_type -> (encoding, bytes)
        self.files, self._file_stats, self._file = [], [], None   # files: paths, the current one last
        self.closed, self._bytes_finished, self._on_disk_finished = False, 0, 0
        self._open_file()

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
        """Bytes of the bag's MCAP files so far (the open chunk excluded)."""
        return self._bytes_finished + (self._file.stream.tell() if self._file else 0)

    def add_topic(self, name, msg_type, qos_profiles=None, *, type_hash=None, message_definition=None,
                  serialization_format='cdr'):
        """Register a topic before writing to it. msg_type: 'pkg/msg/Type'; qos_profiles: the offered
        QoS (list of loco_vib.bag.qos dicts, or the YAML string), default one reliable/volatile
        keep_last(10); type_hash: RIHS01 (default: rosbags'); message_definition: (encoding, text)."""
        self._check_open()
        if (known := self._topics.get(name)) is not None:   # the common case of a recorder loop: cheap
            if known.msg_type != msg_type and known.msg_type != msgdef.normalize_type_name(msg_type):
                raise BagError(f'topic {name}: already added with type {known.msg_type}, not {msg_type}')
            return
        msg_type = msgdef.normalize_type_name(msg_type)
        if not name.startswith('/'):
            raise ValueError(f'topic name {name!r}: must be absolute (start with /)')
        if msg_type not in self._schemas:
            encoding, text = message_definition or msgdef.message_definition(msg_type, missing_ok=True)
            self._schemas[msg_type] = (encoding, text.encode() if isinstance(text, str) else bytes(text))
        qos = [qos_profile()] if qos_profiles is None else qos_profiles
        self._topics[name] = t = TopicInfo(
            name, msg_type, qos if isinstance(qos, str) else dump_qos_profiles(qos),
            msgdef.type_hash(msg_type) if type_hash is None else type_hash, serialization_format)
        self._add_channel(t)

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Append one serialized message. log_time_ns: receive time, publish_time_ns: send time (ns)."""
        t = self._topics.get(topic)
        if t is None or self.closed:
            self._check_open()
            raise BagError(f'topic {topic}: not added to the bag (call add_topic first)')
        log_time_ns, f = int(log_time_ns), self._file
        # a file holds at least one written chunk (f.on_disk): a split below a file's header (its
        # schemas and channels, ~1 kB a topic) or below one message's span would start a file per
        # message, each split rewriting metadata.yaml, and a recorder stopped then took minutes
        if self._splitting and f.on_disk and (log_time_ns - f.first >= self._split_ns
                                              or f.stream.tell() >= self._split_bytes):
            self._finish_file()   # and go on in the next file
            f = self._open_file()
        f.add_message(f.channel_ids[topic], log_time_ns, data,
                      log_time_ns if publish_time_ns is None else int(publish_time_ns))
        t.message_count += 1

    def flush(self):
        """Write the chunk being filled to the OS (call periodically from a recorder)."""
        self._check_open()
        self._file.flush()

    def close(self):
        """Finish the current file and write metadata.yaml. Safe to call twice."""
        if not self.closed:
            self._finish_file()
            self.closed = True

    def close_after_error(self):
        """After a failed write (disk full...): close the file as a crash would leave it and write
        metadata.yaml from what is readable on disk. Returns that count; BagError if even
        metadata.yaml cannot be written (the .mcap files stay for ``bag repair``)."""
        from .reader import open_bag  # the reader counts what really is on disk
        if not self.closed:
            self.closed = True
            if self._file is not None:  # None when a split could not create the next file
                self._file.abort()
                self._file = None
            with open_bag(self.out_dir, warn=lambda _text: None) as bag:
                self._on_disk_finished = bag.verify()
                try:
                    write_metadata_yaml(self.out_dir, bag.info())
                except OSError as exc:
                    raise BagError(f'{self.out_dir}: cannot write metadata.yaml ({exc.strerror}); '
                                   "run 'loco-vib bag repair' once there is space") from None
        return self.messages_on_disk

    def __exit__(self, *exc):
        self.close()

    def _check_open(self):
        if self.closed:
            raise BagError(f'{self.out_dir}: bag writer is closed')

    def _add_channel(self, t):
        f, meta = self._file, {'offered_qos_profiles': t.qos_yaml, 'topic_type_hash': t.type_hash}
        if t.msg_type not in f.schema_ids:
            f.register_schema(t.msg_type, *self._schemas[t.msg_type])
        f.register_channel(t.name, t.serialization_format, f.schema_ids[t.msg_type], meta)

    def _open_file(self):
        path = os.path.join(self.out_dir, f'{self.name}_{len(self.files)}.mcap')
        try:
            self._file = McapFile(path, *self._file_args)
        except OSError as exc:
            raise BagError(f'{path}: cannot create ({exc.strerror})') from None
        self.files.append(path)
        for t in self._topics.values():   # those of the files before a split
            self._add_channel(t)
        return self._file

    def _finish_file(self):
        """Write the file's summary and metadata.yaml (the bag as far as written)."""
        f = self._file
        self._file_stats.append(FileStats(os.path.basename(f.path), f.message_count, f.first, f.last))
        info = bag_info_dict(self._topics.values(), self._file_stats, self.custom_data)
        f.close(info)
        self._bytes_finished += os.path.getsize(f.path)
        self._on_disk_finished += f.on_disk
        self._file = None
        write_metadata_yaml(self.out_dir, info)
