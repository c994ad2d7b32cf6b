"""rosbag2-compatible bag writer (MCAP storage, no ROS needed).

``BagWriter('bags/run1')`` writes the directory ``bags/run1/`` holding ``run1_0.mcap`` (then
``run1_1.mcap``... after each split) and ``metadata.yaml`` (version 9), the layout `ros2 bag
record` produces in Jazzy:
- MCAP profile ``ros2``; one schema per message type, encoding ``ros2msg`` with the complete
  definition text from the installed interface files; channels with message encoding ``cdr`` and
  metadata ``offered_qos_profiles`` (v9 string form) and ``topic_type_hash`` (RIHS01);
- zstd chunk compression; message log_time = receive time, publish_time = send time (ns);
- at each split and at close: the file's summary and Statistics, a ``rosbag2`` metadata record
  (``serialized_metadata``) and an updated metadata.yaml.
Messages are raw CDR bytes (never decoded here).
"""
import os

from . import msgdef
from .mcapio import McapFileWriter
from .metadata import BagError, FileStats, TopicStats, bag_info_dict, dump_yaml, write_metadata_yaml
from .qos import dump_qos_profiles, qos_profile

LIBRARY = 'loco_vib bag writer'


class _Topic:
    def __init__(self, channel_id, schema_id, name, msg_type, qos_yaml, type_hash, serialization_format):
        self.channel_id = channel_id
        self.schema_id = schema_id
        self.name = name
        self.msg_type = msg_type
        self.qos_yaml = qos_yaml
        self.type_hash = type_hash
        self.serialization_format = serialization_format
        self.message_count = 0


class BagWriter:
    """Write a rosbag2 bag directory; use as a context manager or call ``close()``.

    out_dir: the bag directory (created; must not exist or be empty). File names are
        ``<basename(out_dir)>_<i>.mcap``.
    split_max_bytes: start a new file once the current one holds this many bytes (a file may exceed
        it by up to one chunk); None = no size split.
    split_max_duration_s: start a new file once the current one spans this much log time, s.
    chunk_size: uncompressed bytes per MCAP chunk.
    chunk_max_duration_s: a chunk is also written once its messages span this log time, s, so a hard
        kill loses at most that much (plus the OS cache).
    compression: 'zstd' (chunk compression) or 'none'.
    """

    def __init__(self, out_dir, *, split_max_bytes=None, split_max_duration_s=None, chunk_size=768 * 1024,
                 chunk_max_duration_s=1.0, compression='zstd', custom_data=None):
        self.out_dir = os.path.abspath(os.fspath(out_dir))
        if split_max_bytes is not None and split_max_bytes <= 0:
            raise ValueError(f'split_max_bytes: must be > 0 bytes, got {split_max_bytes}')
        if split_max_duration_s is not None and split_max_duration_s <= 0:
            raise ValueError(f'split_max_duration_s: must be > 0 s, got {split_max_duration_s}')
        if chunk_size <= 0:
            raise ValueError(f'chunk_size: must be > 0 bytes, got {chunk_size}')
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
        self.compression = 'zstd' if compression == 'zstd' else ''
        self.custom_data = dict(custom_data or {})
        self._topics = {}
        self._schemas = {}       # msg_type -> (schema_id, encoding, text bytes)
        self._files = []         # FileStats of finished files
        self._file = None
        self._file_start_ns = None
        self.closed = False
        self._open_file()

    # -- public API ------------------------------------------------------------------------------

    @property
    def files(self):
        """Paths of the bag's MCAP files so far (the current one last)."""
        names = [f.path for f in self._files] + ([os.path.basename(self._file.path)] if self._file else [])
        return [os.path.join(self.out_dir, n) for n in names]

    @property
    def message_count(self):
        return sum(t.message_count for t in self._topics.values())

    @property
    def topics(self):
        """{topic name: msg_type}."""
        return {t.name: t.msg_type for t in self._topics.values()}

    def add_topic(self, name, msg_type, qos_profiles=None, *, type_hash=None, message_definition=None,
                  serialization_format='cdr'):
        """Register a topic before writing to it.

        msg_type: 'pkg/msg/Type'. qos_profiles: the publishers' offered QoS (list of dicts, see
        loco_vib.bag.qos), default one RELIABLE/VOLATILE/KEEP_LAST(10) profile; a str is taken as
        the serialized YAML. type_hash: RIHS01 string (default: from the installed type
        description). message_definition: (encoding, text) to store instead of the installed .msg.
        """
        self._check_open()
        if name in self._topics:
            t = self._topics[name]
            if t.msg_type != msgdef.normalize_type_name(msg_type):
                raise BagError(f'topic {name}: already added with type {t.msg_type}, not {msg_type}')
            return
        if not name.startswith('/'):
            raise ValueError(f'topic name {name!r}: must be absolute (start with /)')
        msg_type = msgdef.normalize_type_name(msg_type)
        if msg_type not in self._schemas:
            if message_definition is None:
                try:
                    message_definition = msgdef.message_definition(msg_type)
                except msgdef.MessageDefinitionError:
                    message_definition = ('unknown', '')  # what rosbag2 writes for types it cannot find
            encoding, text = message_definition
            data = text.encode('utf-8') if isinstance(text, str) else bytes(text)
            self._schemas[msg_type] = (len(self._schemas) + 1, encoding, data)
            self._file.add_schema(self._schemas[msg_type][0], msg_type, encoding, data)
        if qos_profiles is None:
            qos_profiles = [qos_profile()]
        qos_yaml = qos_profiles if isinstance(qos_profiles, str) else dump_qos_profiles(qos_profiles)
        if type_hash is None:
            type_hash = msgdef.type_hash(msg_type)
        topic = _Topic(len(self._topics) + 1, self._schemas[msg_type][0], name, msg_type, qos_yaml, type_hash,
                       serialization_format)
        self._topics[name] = topic
        self._add_channel(topic)

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Append one serialized message. log_time_ns: receive time, publish_time_ns: send time (ns)."""
        t = self._topics.get(topic)
        if t is None:
            self._check_open()
            raise BagError(f'topic {topic}: not added to the bag (call add_topic first)')
        log_time_ns = int(log_time_ns)
        f = self._file
        if self._file_start_ns is None:
            self._file_start_ns = log_time_ns
        elif ((self.split_max_duration_ns is not None
               and log_time_ns - self._file_start_ns >= self.split_max_duration_ns)
              or (self.split_max_bytes is not None
                  and f.bytes_written + f.pending_bytes // 2 >= self.split_max_bytes)):
            self.split()
            f = self._file
            self._file_start_ns = log_time_ns
        f.add_message(t.channel_id, log_time_ns, data,
                      log_time_ns if publish_time_ns is None else int(publish_time_ns))
        t.message_count += 1

    def flush(self):
        """Write the chunk being filled and flush to the OS (call periodically from a recorder)."""
        self._check_open()
        self._file.flush()

    def split(self):
        """Finish the current file (summary + metadata) and continue in the next one."""
        self._check_open()
        self._finish_file()
        self._open_file()
        for msg_type, (schema_id, encoding, data) in self._schemas.items():
            self._file.add_schema(schema_id, msg_type, encoding, data)
        for topic in self._topics.values():
            self._add_channel(topic)

    def close(self):
        """Finish the current file and write metadata.yaml. Safe to call twice."""
        if self.closed:
            return
        self._finish_file()
        self.closed = True

    def metadata(self):
        """The current ``rosbag2_bagfile_information`` dict (as metadata.yaml would hold it now)."""
        files = list(self._files)
        if self._file is not None and self._file.message_count:
            files.append(self._file_stats(self._file))
        topics = [TopicStats(t.name, t.msg_type, t.qos_yaml, t.type_hash, t.serialization_format, t.message_count)
                  for t in self._topics.values()]
        return bag_info_dict(topics, files, self.custom_data)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False

    # -- internals -------------------------------------------------------------------------------

    def _check_open(self):
        if self.closed:
            raise BagError(f'{self.out_dir}: bag writer is closed')

    def _open_file(self):
        path = os.path.join(self.out_dir, f'{self.name}_{len(self._files)}.mcap')
        try:
            self._file = McapFileWriter(path, profile='ros2', library=LIBRARY, chunk_size=self.chunk_size,
                                        compression=self.compression or 'none',
                                        chunk_max_duration_ns=self.chunk_max_duration_ns)
        except OSError as exc:
            raise BagError(f'{path}: cannot create ({exc.strerror})') from None
        self._file_start_ns = None

    def _add_channel(self, topic):
        meta = {'offered_qos_profiles': topic.qos_yaml, 'topic_type_hash': topic.type_hash}
        self._file.add_channel(topic.channel_id, topic.schema_id, topic.name, topic.serialization_format, meta)

    @staticmethod
    def _file_stats(f):
        start = f.message_start_time or 0
        end = f.message_end_time or start
        return FileStats(os.path.basename(f.path), start, end - start, f.message_count)

    def _finish_file(self):
        f = self._file
        f.flush()
        stats = self._file_stats(f)
        files = self._files + [stats]
        topics = [TopicStats(t.name, t.msg_type, t.qos_yaml, t.type_hash, t.serialization_format, t.message_count)
                  for t in self._topics.values()]
        info = bag_info_dict(topics, files, self.custom_data)
        f.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(info)})
        f.finish()
        self._files.append(stats)
        self._file = None
        write_metadata_yaml(self.out_dir, info)
