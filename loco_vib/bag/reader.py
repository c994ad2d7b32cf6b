"""Read rosbag2 MCAP bags (directory with or without metadata.yaml, or a bare .mcap) on the mcap library.

``open_bag(path)`` -> ``Bag``: ``topics`` ({name: TopicInfo}), ``message_count``, ``start_time_ns`` /
``end_time_ns`` / ``duration_ns`` (log time, ns), ``messages(topics, start_time_ns, end_time_ns)``
yielding ``(topic, msg_type, log_time_ns, raw_cdr_bytes)`` in log-time order across files, and
``verify()`` (read every chunk, CRCs checked, counts set to what is readable).

mcap parses the records, the summary (SeekingReader) and the chunks (``breakup_chunk``: decompression,
CRC). Kept here because mcap stops at the first damage: a file without a summary (recorder killed)
is walked record by record, and a truncated or corrupt chunk or garbage between records is skipped
with a ``BagWarning`` (also in ``bag.warnings``). A missing path, a file that is not MCAP or a
directory without bag files raise ``BagError`` with a one-line message.
"""
import dataclasses
import glob
import heapq
import io
import mmap
import os
import re
import struct
import warnings
import zlib

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from .metadata import METADATA_FILE, BagError, BagWarning, FileStats, TopicStats, bag_info_dict, read_metadata_yaml
from .qos import dump_qos_profiles, parse_qos_profiles

MAGIC = b'\x89MCAP0\r\n'
_REC = struct.Struct('<BQ')
_CHUNK_HEAD = struct.Struct('<QQQII')   # start, end, uncompressed size, crc, compression string length
_MAX_CHUNK = 1 << 31   # larger uncompressed chunks are taken for damage (rosbag2 writes MBs)
_COMPRESSIONS = (b'', b'zstd', b'lz4')


@dataclasses.dataclass
class TopicInfo(TopicStats):
    """One topic: TopicStats plus qos_profiles (list of dicts), schema_encoding, schema_text."""
    schema_encoding: str = ''
    schema_text: str = ''

    @property
    def qos_profiles(self):
        try:
            return parse_qos_profiles(self.qos_yaml)
        except ValueError:
            return []


class _Segment:
    """A Chunk record (offset, data_offset/data_size of its compressed records) or a run of loose
    Message records (``loose`` = their offsets); start/end log time, counts {channel: n} or None."""

    def __init__(self, file, offset, start, end, loose=None):
        self.file, self.offset, self.start, self.end, self.loose = file, offset, start, end, loose
        self.data_offset = self.data_size = 0
        self.counts = self.channels = None


def _read(record_type, view, *args):
    return record_type.read(ReadDataStream(io.BytesIO(view)), *args)


class _File:
    """One MCAP file: schemas, channels, segments, metadata records; mmap-backed."""

    def __init__(self, path, warn):
        self.path, self.warn = path, warn
        self.schemas, self.channels, self.metadata, self.segments = {}, {}, {}, []
        self.statistics = None
        try:
            self._fh = open(path, 'rb')
        except OSError as exc:
            raise BagError(f'{path}: cannot open ({exc.strerror})') from None
        self.size = os.fstat(self._fh.fileno()).st_size
        if self.size < 8 or self._fh.read(8) != MAGIC:
            self._fh.close()
            raise BagError(f'{path}: not an MCAP file (bad magic)')
        self.buf = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        self.complete = self._read_summary()
        if not self.segments:
            self._scan(warn_no_summary=not self.complete)

    @property
    def chunks(self):
        return self.segments

    def close(self):
        try:
            self.buf.close()
        except (BufferError, ValueError):
            pass
        self._fh.close()

    def _read_summary(self):
        """Schemas, channels, statistics, chunk list from the summary; False if there is none usable."""
        buf, size = self.buf, self.size
        if size < 8 + 9 + 20 + 8 or buf[size - 8:] != MAGIC:
            return False
        fpos = size - 8 - 29
        summary_start, _, crc = struct.unpack_from('<QQI', buf, fpos + 9)
        if buf[fpos] != Opcode.FOOTER or not 8 < summary_start <= fpos:
            return False
        if crc and zlib.crc32(buf[summary_start:fpos + 9 + 16]) != crc:
            self.warn(f'{self.path}: summary CRC mismatch; scanning the file instead')
            return False
        try:
            self._fh.seek(0)
            reader = SeekingReader(self._fh)
            summary = reader.get_summary()
            self.metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        except Exception as exc:  # noqa: BLE001 - any damage in the summary: fall back to scanning
            self.warn(f'{self.path}: unreadable summary ({exc}); scanning the file instead')
            self.metadata = {}
            return False
        self.schemas, self.channels, self.statistics = dict(summary.schemas), dict(summary.channels), summary.statistics
        for ci in summary.chunk_indexes:
            seg = _Segment(self, ci.chunk_start_offset, ci.message_start_time, ci.message_end_time)
            seg.channels = set(ci.message_index_offsets)
            try:
                self._fill_chunk(seg)
                self.segments.append(seg)
            except ValueError as exc:
                self.warn(f'{self.path}: chunk at offset {seg.offset}: {exc}; skipped')
        return True

    def _fill_chunk(self, seg):
        """Check the Chunk record at seg.offset and locate its compressed records; ValueError if bad."""
        buf, pos = self.buf, seg.offset
        if pos + 9 + _CHUNK_HEAD.size > self.size:
            raise ValueError('offset past the end of the file')
        opcode, length = _REC.unpack_from(buf, pos)
        if opcode != Opcode.CHUNK:
            raise ValueError(f'expected a chunk record, found opcode 0x{opcode:02x}')
        start, end, usize, _, clen = _CHUNK_HEAD.unpack_from(buf, pos + 9)
        head = 9 + _CHUNK_HEAD.size + clen + 8
        if pos + head > self.size or buf[pos + head - 8 - clen:pos + head - 8] not in _COMPRESSIONS:
            raise ValueError('unreadable chunk header')
        seg.data_size = struct.unpack_from('<Q', buf, pos + head - 8)[0]
        if head - 9 + seg.data_size != length or start > end or usize > _MAX_CHUNK:
            raise ValueError('chunk record length does not match its content')
        if pos + 9 + length > self.size:
            raise ValueError(f'cut off by the end of the file (truncated, {pos + 9 + length - self.size} bytes '
                             'missing)')
        seg.start, seg.end, seg.data_offset = start, end, pos + head

    def _scan(self, warn_no_summary):
        """Walk the data section record by record (no usable summary), resyncing over garbage."""
        buf, size, pos, last, saw_end = self.buf, self.size, 8, None, False
        while pos < size and not saw_end:
            if pos + 9 > size:
                self.warn(f'{self.path}: file ends inside a record header at offset {pos} (truncated)')
                break
            opcode, length = _REC.unpack_from(buf, pos)
            end = pos + 9 + length
            if opcode == 0 or 0x0F < opcode < 0x80 or (end > size and opcode != Opcode.CHUNK):
                if end > size and 0 < opcode <= 0x0F:
                    self.warn(f'{self.path}: last record (opcode 0x{opcode:02x}) at offset {pos} is cut off by the '
                              'end of the file (truncated); the messages before it are read')
                    break
                nxt = self._resync(pos + 1)
                self.warn(f'{self.path}: unreadable data at offsets {pos}..{nxt if nxt else size}; '
                          + ('skipped to the next chunk' if nxt else 'skipped to the end'))
                if nxt is None:
                    break
                pos, last = nxt, None
                continue
            body = buf[pos + 9:end]
            try:
                if opcode == Opcode.CHUNK:
                    last = _Segment(self, pos, 0, 0)
                    self._fill_chunk(last)
                    self.segments.append(last)
                elif opcode == Opcode.MESSAGE_INDEX and last is not None and last.loose is None:
                    cid, n = struct.unpack_from('<HI', body, 0)
                    last.counts = last.counts or {}
                    last.counts[cid] = n // 16
                elif opcode == Opcode.SCHEMA:
                    s = _read(Schema, body)
                    self.schemas.setdefault(s.id, s)
                elif opcode == Opcode.CHANNEL:
                    c = _read(Channel, body)
                    self.channels.setdefault(c.id, c)
                elif opcode == Opcode.MESSAGE:
                    cid, _, log_time = struct.unpack_from('<HIQ', body, 0)
                    if last is None or last.loose is None:
                        last = _Segment(self, pos, log_time, log_time, loose=[])
                        last.counts = {}
                        self.segments.append(last)
                    last.loose.append(pos)
                    last.start, last.end = min(last.start, log_time), max(last.end, log_time)
                    last.counts[cid] = last.counts.get(cid, 0) + 1
                elif opcode == Opcode.METADATA:
                    m = _read(Metadata, body)
                    self.metadata[m.name] = m.metadata
                saw_end = opcode == Opcode.DATA_END
            except ValueError as exc:
                if opcode == Opcode.CHUNK and end > size:
                    self.warn(f'{self.path}: last chunk at offset {pos} is {exc}; the messages before it are read')
                    break
                self.warn(f'{self.path}: damaged record (opcode 0x{opcode:02x}) at offset {pos}: {exc}; skipped')
            except Exception as exc:  # noqa: BLE001 - mcap's record parsers raise assorted errors on bad bytes
                self.warn(f'{self.path}: damaged record (opcode 0x{opcode:02x}) at offset {pos}: {exc}; skipped')
            pos = end
        if warn_no_summary:
            self.warn(f'{self.path}: no summary (recording was not closed cleanly); read sequentially. '
                      "Run 'loco-vib bag repair' to rewrite it with a summary")

    def _resync(self, pos):
        """Offset of the next bytes that parse as a whole Chunk record, or None."""
        while True:
            pos = self.buf.find(b'\x06', pos)
            if pos < 0 or pos + 9 + 40 > self.size:
                return None
            try:
                self._fill_chunk(_Segment(self, pos, 0, 0))
                return pos
            except (ValueError, struct.error):
                pos += 1

    def segment_messages(self, seg):
        """List of (log_time, channel_id, publish_time, data bytes) of a segment (file order);
        ValueError if it is damaged. Schemas and channels found inside chunks are learnt."""
        try:
            if seg.loose is not None:
                records = [_read(Message, self.buf[p + 9:p + 9 + _REC.unpack_from(self.buf, p)[1]],
                                 _REC.unpack_from(self.buf, p)[1]) for p in seg.loose]
            else:
                chunk = _read(Chunk, self.buf[seg.offset + 9:seg.data_offset + seg.data_size])
                records = breakup_chunk(chunk, validate_crc=True)
                if chunk.compression not in ('', 'zstd', 'lz4'):
                    raise ValueError(f'unknown chunk compression {chunk.compression!r}')
        except Exception as exc:  # noqa: BLE001 - CRC, zstd/lz4 and record errors all mean "damaged"
            raise ValueError(str(exc) or type(exc).__name__) from None
        out = []
        for r in records:
            if isinstance(r, Message):
                out.append((r.log_time, r.channel_id, r.publish_time, r.data))
            elif isinstance(r, Channel):
                self.channels.setdefault(r.id, r)
            elif isinstance(r, Schema):
                self.schemas.setdefault(r.id, r)
        return out

    chunk_messages = segment_messages


def _file_sort_key(path):
    match = re.search(r'_(\d+)\.mcap$', path)
    return (int(match.group(1)) if match else -1, path)


class Bag:
    """An opened bag; see the module docstring. Close with ``close()`` or use as a context manager."""

    def __init__(self, path, *, warn=None):
        self.path = os.path.abspath(os.fspath(path))
        self.warnings, self._warn_cb, self.metadata, self.verified = [], warn, None, False
        if not os.path.exists(self.path):
            raise BagError(f'{path}: no such bag (directory or .mcap file)')
        files = [self.path]
        if os.path.isdir(self.path):
            files = self._bag_files(path)
        self.files = []
        try:
            for p in files:
                self.files.append(_File(p, self._warn))
        except BagError:
            self.close()
            raise
        self._build_topics()

    def _bag_files(self, path):
        files = []
        meta_path = os.path.join(self.path, METADATA_FILE)
        if os.path.isfile(meta_path):
            self.metadata = read_metadata_yaml(meta_path)
            if self.metadata.get('storage_identifier', 'mcap') != 'mcap':
                raise BagError(f'{path}: storage {self.metadata.get("storage_identifier")!r} is not supported '
                               '(only mcap)')
            listed = self.metadata.get('relative_file_paths')
            for rel in listed if isinstance(listed, list) else []:
                full = os.path.join(self.path, str(rel))
                if os.path.isfile(full):
                    files.append(full)
                else:
                    self._warn(f'{full}: listed in metadata.yaml but missing; skipped')
        for p in sorted(glob.glob(os.path.join(self.path, '*.mcap')), key=_file_sort_key):
            if p not in files:  # files written after the last metadata.yaml update (killed recording)
                files.append(p)
        if not files:
            raise BagError(f'{path}: no .mcap files in the bag directory')
        return files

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

    def _segment_counts(self, f, seg, check=False):
        if seg.counts is None or check or not set(seg.counts) <= set(f.channels):
            try:
                msgs = f.segment_messages(seg)
            except ValueError as exc:
                self._warn(f'{f.path}: chunk at offset {seg.offset} (log time {seg.start}..{seg.end} ns) is damaged '
                           f'({exc}); its messages are skipped')
                msgs = []
            seg.counts = {}
            for _, cid, _, _ in msgs:
                seg.counts[cid] = seg.counts.get(cid, 0) + 1
        return seg.counts

    def _build_topics(self, check=False):
        """Topics and counts (summary Statistics, else message indexes, else decoded chunks)."""
        self.topics = {}
        entries = (self.metadata or {}).get('topics_with_message_count')
        meta_topics = {tm.get('name'): tm for tm in (e.get('topic_metadata') for e in
                       (entries if isinstance(entries, list) else []) if isinstance(e, dict)) if isinstance(tm, dict)}
        per_file = [(f, self._segment_counts(f, s, check)) for f in self.files for s in list(f.segments)
                    if check or not (f.complete and f.statistics)]
        for f in self.files:
            for c in f.channels.values():
                if c.topic in self.topics:
                    continue
                s = f.schemas.get(c.schema_id)
                tm = meta_topics.get(c.topic) or {}
                qos = c.metadata.get('offered_qos_profiles') or tm.get('offered_qos_profiles') or ''
                if not isinstance(qos, str):
                    try:
                        qos = dump_qos_profiles(parse_qos_profiles(qos))
                    except ValueError:
                        qos = ''
                self.topics[c.topic] = TopicInfo(
                    c.topic, s.name if s else str(tm.get('type', '')), qos,
                    c.metadata.get('topic_type_hash') or str(tm.get('type_description_hash', '')),
                    c.message_encoding or 'cdr', 0, s.encoding if s else '', s.data.decode('utf-8', 'replace') if s else '')
        counted = [(f, f.statistics.channel_message_counts) for f in self.files
                   if f.complete and f.statistics and not check] + per_file
        for f, counts in counted:
            for cid, n in counts.items():
                c = f.channels.get(cid)
                if c is not None and c.topic in self.topics:
                    self.topics[c.topic].message_count += n
        segs = [s for f in self.files for s in f.segments if not check or s.counts]
        self.start_time_ns = min((s.start for s in segs), default=0)
        self.end_time_ns = max((s.end for s in segs), default=0)

    def verify(self):
        """Read every chunk (decompress, CRC) and set the counts and times to what is readable.
        Returns the readable message count; damage is warned as usual."""
        self._build_topics(check=True)
        self.verified = True
        return self.message_count

    @property
    def message_count(self):
        return sum(t.message_count for t in self.topics.values())

    @property
    def duration_ns(self):
        return self.end_time_ns - self.start_time_ns

    def info(self, file_stats=None):
        """The ``rosbag2_bagfile_information`` dict of this bag (file_stats: [FileStats], default one
        entry per file from the current counts)."""
        if file_stats is None:
            file_stats = []
            for f in self.files:
                segs = [s for s in f.segments if s.counts is None or s.counts]
                n = sum(sum((s.counts or {}).values()) for s in segs)
                start = min((s.start for s in segs), default=0)
                file_stats.append(FileStats(os.path.basename(f.path), start,
                                            max((s.end for s in segs), default=start) - start, n))
        custom = (self.metadata or {}).get('custom_data')
        return bag_info_dict(list(self.topics.values()), file_stats, custom if isinstance(custom, dict) else None)

    def messages(self, topics=None, start_time_ns=None, end_time_ns=None, with_publish_time=False, files=None):
        """Yield (topic, msg_type, log_time_ns, raw bytes) in log-time order (ties: file order).

        topics: iterable of topic names (None = all); start_time_ns / end_time_ns: inclusive log-time
        window. with_publish_time: yield a 5th item, the publish time in ns. files: restrict to these
        MCAP file paths of the bag.
        """
        wanted = None if topics is None else set(topics)
        segs = []
        for f in self.files:
            if files is not None and f.path not in files:
                continue
            ids = None if wanted is None else {cid for cid, c in f.channels.items() if c.topic in wanted}
            segs += [s for s in f.segments
                     if not (start_time_ns is not None and s.end < start_time_ns)
                     and not (end_time_ns is not None and s.start > end_time_ns)
                     and not (ids is not None and s.channels is not None and not s.channels & ids)]
        segs.sort(key=lambda s: s.start)
        heap, seq, i = [], 0, 0
        while i < len(segs) or heap:
            while i < len(segs) and (not heap or segs[i].start <= heap[0][0]):
                s = segs[i]
                i += 1
                try:
                    msgs = s.file.segment_messages(s)
                except ValueError as exc:
                    self._warn(f'{s.file.path}: chunk at offset {s.offset} (log time {s.start}..{s.end} ns) is '
                               f'damaged ({exc}); its messages are skipped')
                    continue
                for log_time, cid, pub, data in msgs:
                    c = s.file.channels.get(cid)
                    if c is None or (wanted is not None and c.topic not in wanted) \
                            or (start_time_ns is not None and log_time < start_time_ns) \
                            or (end_time_ns is not None and log_time > end_time_ns):
                        continue
                    heapq.heappush(heap, (log_time, seq, c.topic, pub, data))
                    seq += 1
            if heap:
                log_time, _, topic, pub, data = heapq.heappop(heap)
                info = self.topics.get(topic)
                item = (topic, info.msg_type if info else '', log_time, data)
                yield item + (pub,) if with_publish_time else item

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
