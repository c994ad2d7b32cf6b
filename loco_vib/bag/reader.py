"""Read rosbag2 MCAP bags (directory with or without metadata.yaml, or a bare .mcap), no ROS needed.

``open_bag(path)`` returns a ``Bag``: ``bag.topics`` ({name: TopicInfo}), ``bag.message_count``,
``bag.start_time_ns`` / ``bag.end_time_ns`` / ``bag.duration_ns`` (log time, ns), and
``bag.messages(topics=None, start_time_ns=None, end_time_ns=None)`` yielding
``(topic, msg_type, log_time_ns, raw_cdr_bytes)`` in log-time order across all files.

Damage handling: a file without summary (recorder killed) is scanned record by record; a chunk
cut off by the end of the file, a chunk that fails decompression or its CRC, and garbage between
records are skipped with a ``BagWarning`` (also collected in ``bag.warnings``), and reading goes
on with the rest. A missing path, a file that is not MCAP or a directory without bag files raise
``BagError`` with a one-line message.
"""
import glob
import heapq
import mmap
import os
import re
import struct
import warnings
import zlib

from . import mcapio as m
from .metadata import METADATA_FILE, BagError, BagWarning, read_metadata_yaml
from .qos import parse_qos_profiles

_REC = struct.Struct('<BQ')
_U64 = struct.Struct('<Q')
_MAX_PLAUSIBLE_CHUNK = 1 << 34


class TopicInfo:
    """One topic of a bag: name, msg_type ('pkg/msg/Type'), serialization_format, qos_profiles (list
    of dicts), qos_yaml (the recorded string), type_hash, message_count, schema_encoding,
    schema_text (the embedded message definition)."""

    def __init__(self, name, msg_type, serialization_format='cdr', qos_yaml='', type_hash='', schema_encoding='',
                 schema_text=''):
        self.name = name
        self.msg_type = msg_type
        self.serialization_format = serialization_format
        self.qos_yaml = qos_yaml or ''
        try:
            self.qos_profiles = parse_qos_profiles(self.qos_yaml)
        except ValueError:
            self.qos_profiles = []
        self.type_hash = type_hash or ''
        self.schema_encoding = schema_encoding
        self.schema_text = schema_text
        self.message_count = 0

    def __repr__(self):
        return f'TopicInfo({self.name!r}, {self.msg_type!r}, count={self.message_count})'


class _Chunk:
    __slots__ = ('file', 'offset', 'start', 'end', 'compression', 'data_offset', 'data_size', 'uncompressed_size',
                 'crc', 'channels', 'counts', 'loose')

    def __init__(self, file, offset, start, end):
        self.file = file
        self.offset = offset
        self.start = start
        self.end = end
        self.compression = ''
        self.data_offset = 0
        self.data_size = 0
        self.uncompressed_size = 0
        self.crc = 0
        self.channels = None   # set of channel ids present, None = unknown
        self.counts = None     # {channel_id: count} from message indexes, None = unknown
        self.loose = None      # list of (offset, length) of Message records outside chunks


class _File:
    """One MCAP file: channels, schemas, chunk list; mmap-backed."""

    def __init__(self, path, warn):
        self.path = path
        self.warn = warn
        self.schemas = {}     # id -> (name, encoding, data)
        self.channels = {}    # id -> (schema_id, topic, message_encoding, metadata)
        self.chunks = []
        self.statistics = None
        self.metadata = {}
        self.complete = False
        try:
            self._fh = open(path, 'rb')
        except OSError as exc:
            raise BagError(f'{path}: cannot open ({exc.strerror})') from None
        size = os.fstat(self._fh.fileno()).st_size
        if size < len(m.MAGIC) or self._read(0, 8) != m.MAGIC:
            self._fh.close()
            raise BagError(f'{path}: not an MCAP file (bad magic)')
        self.size = size
        self.buf = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        if not self._read_summary():
            self._scan()

    def close(self):
        try:
            self.buf.close()
        except (BufferError, ValueError):
            pass
        self._fh.close()

    def _read(self, offset, n):
        self._fh.seek(offset)
        return self._fh.read(n)

    # -- summary path ----------------------------------------------------------------------------

    def _read_summary(self):
        buf, size = self.buf, self.size
        if size < 8 + 9 + 20 + 8 or buf[size - 8:size] != m.MAGIC:
            return False
        fpos = size - 8 - 29
        opcode, length = _REC.unpack_from(buf, fpos)
        if opcode != m.OP_FOOTER or length != 20:
            return False
        summary_start, summary_offset_start, crc = struct.unpack_from('<QQI', buf, fpos + 9)
        if summary_start == 0 or summary_start > fpos:
            return False
        if crc and zlib.crc32(buf[summary_start:fpos + 9 + 16]) != crc:
            self.warn(f'{self.path}: summary CRC mismatch; scanning the file instead')
            return False
        end = summary_offset_start if summary_offset_start else fpos
        chunks = []
        try:
            pos = summary_start
            while pos < end:
                opcode, length = _REC.unpack_from(buf, pos)
                body = memoryview(buf)[pos + 9:pos + 9 + length]
                pos += 9 + length
                if opcode == m.OP_SCHEMA:
                    sid, name, enc, data = m.parse_schema(body)
                    self.schemas[sid] = (name, enc, data)
                elif opcode == m.OP_CHANNEL:
                    cid, sid, topic, enc, meta = m.parse_channel(body)
                    self.channels[cid] = (sid, topic, enc, meta)
                elif opcode == m.OP_STATISTICS:
                    self.statistics = m.parse_statistics(body)
                elif opcode == m.OP_CHUNK_INDEX:
                    ci = m.parse_chunk_index(body)
                    c = _Chunk(self, ci['offset'], ci['start'], ci['end'])
                    c.channels = set(ci['channels'])
                    chunks.append((c, ci))
                elif opcode == m.OP_METADATA_INDEX:
                    offset, mlen = struct.unpack_from('<QQ', body, 0)
                    op2, len2 = _REC.unpack_from(buf, offset)
                    if op2 == m.OP_METADATA:
                        name, meta = m.parse_metadata(memoryview(buf)[offset + 9:offset + 9 + len2])
                        self.metadata[name] = meta
                del body
        except (struct.error, ValueError, UnicodeDecodeError) as exc:
            self.warn(f'{self.path}: unreadable summary ({exc}); scanning the file instead')
            self.schemas.clear()
            self.channels.clear()
            return False
        if not chunks and self.statistics and self.statistics['message_count']:
            self.complete = True  # an unchunked but finished file: its messages are found by scanning
            return False
        for c, ci in chunks:
            try:
                self._fill_chunk_header(c)
            except ValueError as exc:
                self.warn(f'{self.path}: chunk at offset {c.offset}: {exc}; skipped')
                continue
            self.chunks.append(c)
        self.complete = True
        return True

    def _fill_chunk_header(self, c):
        buf = self.buf
        if c.offset + 9 > self.size:
            raise ValueError('offset past the end of the file')
        opcode, length = _REC.unpack_from(buf, c.offset)
        if opcode != m.OP_CHUNK:
            raise ValueError(f'expected a chunk record, found opcode 0x{opcode:02x}')
        if c.offset + 9 + length > self.size:
            raise ValueError('chunk runs past the end of the file')
        head = buf[c.offset + 9:c.offset + 9 + min(length, 4096)]
        start, end, usize, crc, comp, rsize, hlen = m.parse_chunk_header(head)
        if hlen + rsize != length:
            raise ValueError('chunk record length does not match its content')
        c.start, c.end, c.uncompressed_size, c.crc, c.compression = start, end, usize, crc, comp
        c.data_offset = c.offset + 9 + hlen
        c.data_size = rsize

    # -- scanning path (no summary) --------------------------------------------------------------

    def _scan(self):
        buf, size = self.buf, self.size
        pos = 8
        last_chunk = None
        loose = None
        saw_data_end = False
        while pos < size:
            if pos + 9 > size:
                self.warn(f'{self.path}: file ends inside a record header at offset {pos} (truncated)')
                break
            opcode, length = _REC.unpack_from(buf, pos)
            body_end = pos + 9 + length
            if not self._plausible(opcode, length, pos):
                nxt = self._resync(pos + 1)
                if nxt is None:
                    self.warn(f'{self.path}: unreadable data from offset {pos} to the end; skipped')
                    break
                self.warn(f'{self.path}: unreadable data at offsets {pos}..{nxt}; skipped to the next chunk')
                pos = nxt
                last_chunk = None
                continue
            if body_end > size:
                what = 'chunk' if opcode == m.OP_CHUNK else f'record (opcode 0x{opcode:02x})'
                self.warn(f'{self.path}: last {what} at offset {pos} is cut off by the end of the file '
                          f'(truncated, {body_end - size} bytes missing); the messages before it are read')
                break
            body = memoryview(buf)[pos + 9:body_end]
            try:
                if opcode == m.OP_CHUNK:
                    c = _Chunk(self, pos, 0, 0)
                    self._fill_chunk_header(c)
                    self.chunks.append(c)
                    last_chunk = c
                elif opcode == m.OP_MESSAGE_INDEX and last_chunk is not None:
                    cid = struct.unpack_from('<H', body, 0)[0]
                    n = struct.unpack_from('<I', body, 2)[0] // 16
                    if last_chunk.counts is None:
                        last_chunk.counts = {}
                        last_chunk.channels = set()
                    last_chunk.counts[cid] = n
                    last_chunk.channels.add(cid)
                elif opcode == m.OP_SCHEMA:
                    sid, name, enc, data = m.parse_schema(body)
                    self.schemas.setdefault(sid, (name, enc, data))
                elif opcode == m.OP_CHANNEL:
                    cid, sid, topic, enc, meta = m.parse_channel(body)
                    self.channels.setdefault(cid, (sid, topic, enc, meta))
                elif opcode == m.OP_MESSAGE:
                    cid, _, log_time, _, _ = m.parse_message(body)
                    if loose is None or loose is not last_chunk:
                        loose = _Chunk(self, pos, log_time, log_time)
                        loose.loose = []
                        loose.counts = {}
                        loose.channels = set()
                        self.chunks.append(loose)
                        last_chunk = loose
                    loose.loose.append((pos + 9, length))
                    loose.start = min(loose.start, log_time)
                    loose.end = max(loose.end, log_time)
                    loose.counts[cid] = loose.counts.get(cid, 0) + 1
                    loose.channels.add(cid)
                elif opcode == m.OP_METADATA:
                    name, meta = m.parse_metadata(body)
                    self.metadata[name] = meta
                elif opcode == m.OP_DATA_END:
                    saw_data_end = True
                    break
            except (struct.error, ValueError, UnicodeDecodeError) as exc:
                self.warn(f'{self.path}: damaged record (opcode 0x{opcode:02x}) at offset {pos}: {exc}; skipped')
            del body
            pos = body_end
        if not saw_data_end:
            self.warn(f'{self.path}: no summary (recording was not closed cleanly); read sequentially. '
                      "Run 'loco-vib bag repair' to rewrite it with a summary")
        # channels written inside chunks (other writers) are only found by opening the chunks
        unknown = [c for c in self.chunks
                   if c.loose is None and (c.channels is None or c.channels - set(self.channels))]
        for c in unknown:
            try:
                records = self.chunk_records(c)
            except ValueError:
                continue
            self._learn_records(records)

    def _plausible(self, opcode, length, pos):
        if opcode == 0 or (0x0F < opcode < 0x80):
            return False
        if length > self.size:  # lengths beyond the file size are garbage unless the file was cut
            return opcode == m.OP_CHUNK and length < _MAX_PLAUSIBLE_CHUNK and pos + 9 + 28 <= self.size
        return True

    def _resync(self, start):
        """Offset of the next byte sequence that parses as a whole Chunk record, or None."""
        buf, size = self.buf, self.size
        pos = start
        while True:
            pos = buf.find(b'\x06', pos)
            if pos < 0 or pos + 9 + 40 > size:
                return None
            try:
                _, length = _REC.unpack_from(buf, pos)
                if pos + 9 + length <= size:
                    start_t, end_t, usize, crc, comp, rsize, hlen = m.parse_chunk_header(
                        buf[pos + 9:pos + 9 + min(length, 64)])
                    if comp in m.KNOWN_COMPRESSIONS and hlen + rsize == length and start_t <= end_t \
                            and usize < _MAX_PLAUSIBLE_CHUNK:
                        return pos
            except (struct.error, ValueError, UnicodeDecodeError):
                pass
            pos += 1

    def _learn_records(self, records):
        for opcode, body in m.iter_chunk_messages(records):
            if opcode == m.OP_SCHEMA:
                sid, name, enc, data = m.parse_schema(body)
                self.schemas.setdefault(sid, (name, enc, data))
            elif opcode == m.OP_CHANNEL:
                cid, sid, topic, enc, meta = m.parse_channel(body)
                self.channels.setdefault(cid, (sid, topic, enc, meta))

    # -- chunk contents --------------------------------------------------------------------------

    def chunk_records(self, c):
        """Decompressed, CRC-checked records of a chunk; ValueError if damaged."""
        data = self.buf[c.data_offset:c.data_offset + c.data_size]
        records = m.decompress(c.compression, data, c.uncompressed_size)
        if len(records) != c.uncompressed_size:
            raise ValueError(f'decompressed to {len(records)} bytes, expected {c.uncompressed_size}')
        if c.crc and zlib.crc32(records) != c.crc:
            raise ValueError('CRC mismatch')
        return records

    def chunk_messages(self, c):
        """List of (log_time, channel_id, publish_time, data bytes) of a chunk (file order);
        ValueError if the chunk is damaged."""
        try:
            return self._chunk_messages(c)
        except (struct.error, UnicodeDecodeError) as exc:
            raise ValueError(f'unparsable record ({exc})') from None

    def _chunk_messages(self, c):
        out = []
        if c.loose is not None:
            for off, length in c.loose:
                cid, _, log_time, pub, data = m.parse_message(memoryview(self.buf)[off:off + length])
                out.append((log_time, cid, pub, bytes(data)))
            return out
        records = self.chunk_records(c)
        for opcode, body in m.iter_chunk_messages(records):
            if opcode == m.OP_MESSAGE:
                cid, _, log_time, pub, data = m.parse_message(body)
                out.append((log_time, cid, pub, bytes(data)))
            elif opcode == m.OP_CHANNEL:
                cid, sid, topic, enc, meta = m.parse_channel(body)
                self.channels.setdefault(cid, (sid, topic, enc, meta))
            elif opcode == m.OP_SCHEMA:
                sid, name, enc, data = m.parse_schema(body)
                self.schemas.setdefault(sid, (name, enc, data))
        return out


def _file_sort_key(path):
    match = re.search(r'_(\d+)\.mcap$', path)
    return (int(match.group(1)) if match else -1, path)


class Bag:
    """An opened bag; see the module docstring. Close with ``close()`` or use as a context manager."""

    def __init__(self, path, *, warn=None):
        self.path = os.path.abspath(os.fspath(path))
        self.warnings = []
        self._warn_cb = warn
        self.metadata = None
        if not os.path.exists(self.path):
            raise BagError(f'{path}: no such bag (directory or .mcap file)')
        if os.path.isdir(self.path):
            self.directory = self.path
            meta_path = os.path.join(self.path, METADATA_FILE)
            files = []
            if os.path.isfile(meta_path):
                self.metadata = read_metadata_yaml(meta_path)
                if self.metadata.get('storage_identifier', 'mcap') != 'mcap':
                    raise BagError(f'{path}: storage {self.metadata.get("storage_identifier")!r} is not supported '
                                   '(only mcap)')
                for rel in self.metadata.get('relative_file_paths') or []:
                    full = os.path.join(self.path, rel)
                    if os.path.isfile(full):
                        files.append(full)
                    else:
                        self._warn(f'{full}: listed in metadata.yaml but missing; skipped')
            present = sorted(glob.glob(os.path.join(self.path, '*.mcap')), key=_file_sort_key)
            for p in present:  # files written after the last metadata.yaml update (killed recording)
                if p not in files:
                    files.append(p)
            if not files:
                raise BagError(f'{path}: no .mcap files in the bag directory')
        else:
            self.directory = os.path.dirname(self.path)
            files = [self.path]
        self.files = []
        try:
            for p in files:
                self.files.append(_File(p, self._warn))
        except BagError:
            self.close()
            raise
        self._build_topics()

    def _warn(self, text):
        self.warnings.append(text)
        if self._warn_cb is not None:
            self._warn_cb(text)
        else:
            warnings.warn(text, BagWarning, stacklevel=3)

    @property
    def complete(self):
        """True when every file has its summary (closed cleanly)."""
        return all(f.complete for f in self.files)

    def _build_topics(self):
        self.topics = {}
        meta_topics = {}
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            tm = entry.get('topic_metadata') or {}
            if tm.get('name'):
                meta_topics[tm['name']] = tm
        for f in self.files:
            for cid, (sid, topic, enc, meta) in f.channels.items():
                if topic in self.topics:
                    continue
                name, s_enc, s_data = f.schemas.get(sid, ('', '', b''))
                tm = meta_topics.get(topic, {})
                qos = meta.get('offered_qos_profiles') or tm.get('offered_qos_profiles') or ''
                if not isinstance(qos, str):
                    from .qos import dump_qos_profiles
                    qos = dump_qos_profiles(parse_qos_profiles(qos))
                self.topics[topic] = TopicInfo(
                    topic, name or tm.get('type', ''), enc or tm.get('serialization_format', 'cdr'), qos,
                    meta.get('topic_type_hash') or tm.get('type_description_hash', ''), s_enc,
                    s_data.decode('utf-8', 'replace'))
        for f in self.files:
            for c in f.chunks:
                counts = c.counts
                if counts is None and not f.complete:
                    try:
                        counts = {}
                        for _, cid, _, _ in f.chunk_messages(c):
                            counts[cid] = counts.get(cid, 0) + 1
                    except ValueError:
                        counts = {}
                    c.counts = counts
                    c.channels = set(counts)
            if f.complete and f.statistics is not None:
                per_channel = f.statistics['channel_message_counts']
            else:
                per_channel = {}
                for c in f.chunks:
                    for cid, n in (c.counts or {}).items():
                        per_channel[cid] = per_channel.get(cid, 0) + n
            for cid, n in per_channel.items():
                ch = f.channels.get(cid)
                if ch is not None and ch[1] in self.topics:
                    self.topics[ch[1]].message_count += n
        starts = [c.start for f in self.files for c in f.chunks]
        ends = [c.end for f in self.files for c in f.chunks]
        self.start_time_ns = min(starts) if starts else 0
        self.end_time_ns = max(ends) if ends else 0

    @property
    def message_count(self):
        return sum(t.message_count for t in self.topics.values())

    @property
    def duration_ns(self):
        return self.end_time_ns - self.start_time_ns

    def messages(self, topics=None, start_time_ns=None, end_time_ns=None, with_publish_time=False, files=None):
        """Yield (topic, msg_type, log_time_ns, raw bytes) in log-time order (ties: file order).

        topics: iterable of topic names (None = all); start_time_ns / end_time_ns: inclusive log-time
        window. with_publish_time: yield a 5th item, the publish time in ns. files: restrict to these
        MCAP file paths of the bag.
        """
        wanted = None if topics is None else set(topics)
        chunks = []
        for f in self.files:
            if files is not None and f.path not in files:
                continue
            ids = None
            if wanted is not None:
                ids = {cid for cid, ch in f.channels.items() if ch[1] in wanted}
            for c in f.chunks:
                if start_time_ns is not None and c.end < start_time_ns:
                    continue
                if end_time_ns is not None and c.start > end_time_ns:
                    continue
                if ids is not None and c.channels is not None and not (c.channels & ids):
                    continue
                chunks.append(c)
        chunks.sort(key=lambda c: c.start)
        heap = []
        seq = 0
        i = 0
        while i < len(chunks) or heap:
            while i < len(chunks) and (not heap or chunks[i].start <= heap[0][0]):
                c = chunks[i]
                i += 1
                try:
                    msgs = c.file.chunk_messages(c)
                except ValueError as exc:
                    self._warn(f'{c.file.path}: chunk at offset {c.offset} '
                               f'(log time {c.start}..{c.end} ns) is damaged ({exc}); its messages are skipped')
                    continue
                for log_time, cid, pub, data in msgs:
                    if start_time_ns is not None and log_time < start_time_ns:
                        continue
                    if end_time_ns is not None and log_time > end_time_ns:
                        continue
                    ch = c.file.channels.get(cid)
                    if ch is None:
                        continue
                    topic = ch[1]
                    if wanted is not None and topic not in wanted:
                        continue
                    heapq.heappush(heap, (log_time, seq, topic, pub, data))
                    seq += 1
            if heap:
                log_time, _, topic, pub, data = heapq.heappop(heap)
                info = self.topics.get(topic)
                msg_type = info.msg_type if info else ''
                if with_publish_time:
                    yield topic, msg_type, log_time, data, pub
                else:
                    yield topic, msg_type, log_time, data

    def close(self):
        for f in getattr(self, 'files', []):
            f.close()
        self.files = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def open_bag(path, *, warn=None):
    """Open a bag directory (with or without metadata.yaml) or a bare .mcap file.

    warn: callable(str) receiving damage warnings; default ``warnings.warn(..., BagWarning)``.
    Raises BagError (one-line message) when the path is missing or not a readable bag.
    """
    return Bag(path, warn=warn)
