"""Read rosbag2 MCAP bags (directory with or without metadata.yaml, or a bare .mcap) on the mcap library.

rosbag2's compression is undone as rosbags' reader undoes it: a ``<name>.mcap.zstd`` file (compression
mode file) is decompressed into an anonymous temporary file, and a message that is a zstd frame
(compression mode message) is yielded decompressed. Other storage (sqlite3 ``.db3``) is a BagError.

``open_bag(path)`` -> ``Bag``: ``topics`` ({name: TopicInfo}), ``message_count``, ``start_time_ns`` /
``end_time_ns`` / ``duration_ns`` (log time, ns), ``messages()`` yielding ``(topic, msg_type,
log_time_ns, raw_cdr_bytes)`` in log-time order across files, ``verify()`` (read every chunk).

mcap reads the summary (SeekingReader), walks a file without one (StreamReader) and decodes chunks
(``breakup_chunk``, CRC checked). Kept here because mcap stops at the first damage: after unreadable
bytes the walk goes on from the next whole chunk, and a truncated or corrupt chunk is skipped with a
``BagWarning`` (also in ``bag.warnings``). mcap does not check the summary CRC; that is done here too.
Unusable paths raise ``BagError`` with a one-line message.
"""
import collections
import contextlib
import dataclasses
import glob
import heapq
import io
import itertools
import mmap
import os
import re
import struct
import tempfile
import warnings
import zlib

import zstandard

from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, ChunkIndex, DataEnd, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .metadata import (METADATA_FILE, BagError, BagWarning, FileStats, TopicInfo, bag_info_dict,
                       read_metadata_yaml, time_span)

MAGIC = b'\x89MCAP0\r\n'
ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'   # a zstd frame; a CDR message starts with its encapsulation, 00 0x 00 00
ZSTD_SUFFIX = '.zstd'             # rosbag2's file compression: <name>.mcap.zstd
_ROS_NAME = re.compile(r'[A-Za-z0-9_/~{}]+')   # what a ROS 2 topic name may hold
_MCAP_ONLY = 'loco_vib reads MCAP bags only (ros2 bag convert rewrites it as MCAP)'   # said of a sqlite3 bag
_COMPRESSIONS, _MAX_CHUNK = ('', 'zstd', 'lz4'), 1 << 31   # larger uncompressed chunks are taken for damage


class _File:
    """One MCAP file: schemas, channels, ``chunks`` (mcap ChunkIndex records, from the summary or from
    walking the file) and ``loose`` Message records outside chunks."""

    def __init__(self, path, warn):
        self.path, self.warn = path, warn
        self.schemas, self.channels, self.chunks, self.loose = {}, {}, [], []
        self.statistics, self.damaged = None, set()    # damaged: offsets of the chunks warned as damaged
        self.zstd_messages = 0   # messages that were zstd frames (rosbag2's compression mode message)
        self._zstd = zstandard.ZstdDecompressor()   # one per file (not thread-safe), a decompressobj per frame
        self._fh = _open_file(path)
        self.size = os.fstat(self._fh.fileno()).st_size
        if self._fh.read(8) != MAGIC:
            self._fh.close()
            raise BagError(f'{path}: not an MCAP file (bad magic)')
        self.complete = self._read_summary()
        if not self.chunks:
            self._walk(8)
            if not self.complete:
                self.warn(f'{path}: no summary (recording was not closed cleanly); read sequentially. '
                          "Run 'loco-vib bag repair' to rewrite it with a summary")

    def close(self):
        self._fh.close()

    def _read(self, offset, n):  # thread-safe (no seek): the replay reads in its own thread
        return os.pread(self._fh.fileno(), n, offset)

    def _read_summary(self):
        """Schemas, channels, statistics and chunk indexes from the summary; False if there is none usable."""
        tail = self._read(max(self.size - 37, 0), 37).rjust(37, b'\0')   # Footer record and magic
        summary_start, _, crc = struct.unpack_from('<QQI', tail, 9)
        if tail[-8:] != MAGIC or tail[0] != Opcode.FOOTER:
            return False
        if summary_start == 0:
            return True   # closed with an empty summary section (valid MCAP): the data section is walked
        if not 8 < summary_start <= self.size - 37:
            return False
        if crc and zlib.crc32(self._read(summary_start, self.size - 12 - summary_start)) != crc:
            self.warn(f'{self.path}: summary CRC mismatch; scanning the file instead')
            return False
        try:
            self._fh.seek(0)
            summary = SeekingReader(self._fh).get_summary()
        except Exception as exc:  # noqa: BLE001 - any damage in the summary: fall back to walking the file
            self.warn(f'{self.path}: unreadable summary ({exc}); scanning the file instead')
            return False
        self.schemas, self.channels = dict(summary.schemas), dict(summary.channels)
        self.chunks = sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
        self.statistics = summary.statistics
        return True

    def _walk(self, pos):
        """Read the data section with mcap's StreamReader from ``pos``; after unreadable bytes, go on from
        the next offset that holds a whole Chunk record; stop at a record cut off by the end of the file."""
        while pos is not None:
            self._fh.seek(pos)
            try:
                for record in StreamReader(self._fh, skip_magic=True, emit_chunks=True,
                                           record_size_limit=self.size - pos).records:
                    end = self._fh.tell()
                    self._learn(record, pos, end)
                    pos = end
                    if isinstance(record, DataEnd):
                        return
                return
            except Exception as exc:  # noqa: BLE001 - mcap raises assorted errors on bad bytes
                if pos >= self.size:
                    return   # the file ends after a whole record: a recording stopped between chunks
                nxt = self._next_chunk(pos + 1)
                _, length = struct.unpack('<BQ', self._read(pos, 9).ljust(9, b'\xff'))
                if nxt is None and pos + 9 + length > self.size:
                    self.warn(f'{self.path}: the record at offset {pos} is cut off by the end of the file '
                              '(truncated); the messages before it are read')
                    return
                self.warn(f'{self.path}: unreadable data at offsets {pos}..{nxt or self.size} ({exc}); '
                          + ('skipped to the next chunk' if nxt else 'skipped to the end'))
                pos = nxt

    def _learn(self, record, start=0, end=0, verified=False):
        """Keep a record. The Schema/Channel copies outside the chunks (all read before any chunk) carry
        no CRC: one read inside a CRC-checked chunk (verified) replaces them, and an unchecked Channel
        whose topic is no ROS name is dropped."""
        if isinstance(record, Chunk):
            self.chunks.append(ChunkIndex(end - start, start, record.compression, len(record.data),
                                          record.message_end_time, 0, {}, record.message_start_time,
                                          record.uncompressed_size))
        elif isinstance(record, Message):
            self.loose.append(record)
        elif isinstance(record, (Schema, Channel)):
            table = self.schemas if isinstance(record, Schema) else self.channels
            if verified:
                table[record.id] = record
            elif isinstance(record, Channel) and not _ROS_NAME.fullmatch(record.topic):
                self.warn(f'{self.path}: channel {record.id} has a damaged topic name {record.topic!r}; '
                          'ignored')
            else:
                table.setdefault(record.id, record)

    def _next_chunk(self, pos):
        """Offset of the next Chunk record that reads whole with a matching CRC, or None."""
        with mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
            while (pos := data.find(bytes([Opcode.CHUNK]), pos)) >= 0:
                try:
                    self._fh.seek(pos)
                    _chunk_records(self._fh, self.size - pos)
                    return pos
                except Exception:  # noqa: BLE001 - not a chunk here
                    pos += 1
        return None

    def segments(self):
        """(first, last log time, ChunkIndex) per chunk in file order, then (..., None): loose messages."""
        out = [(ci.message_start_time, ci.message_end_time, ci) for ci in self.chunks]
        if self.loose:
            out.append((min(m.log_time for m in self.loose), max(m.log_time for m in self.loose), None))
        return out

    def chunk_messages(self, ci):
        """Message records of one chunk (ci None: the loose messages) in file order; [] with a warning
        (once) if the chunk is damaged. Schemas and channels inside it are learnt as CRC-checked."""
        if ci is None or ci.chunk_start_offset in self.damaged:
            return self._plain(self.loose) if ci is None else []
        raw = self._read(ci.chunk_start_offset, ci.chunk_length)
        try:
            records = _chunk_records(io.BytesIO(raw), ci.chunk_length)
        except Exception as exc:  # noqa: BLE001 - CRC, zstd/lz4 and record errors all mean "damaged"
            self.damaged.add(ci.chunk_start_offset)
            self.warn(f'{self.path}: chunk at offset {ci.chunk_start_offset} (log time '
                      f'{ci.message_start_time}..{ci.message_end_time} ns) is damaged '
                      f'({str(exc) or type(exc).__name__}); its messages are skipped')
            return []
        for r in records:
            if not isinstance(r, Message):
                self._learn(r, verified=True)
        return self._plain([r for r in records if isinstance(r, Message)])

    def _plain(self, messages):
        """The messages with each zstd frame on a CDR channel decompressed (rosbag2's compression mode
        message); a frame that does not decompress whole is warned and left out."""
        out = []
        for m in messages:
            if m.data[:4] == ZSTD_MAGIC and (c := self.channels.get(m.channel_id)) is not None \
                    and (c.message_encoding or 'cdr') == 'cdr':
                obj = self._zstd.decompressobj()
                try:
                    data = obj.decompress(m.data)
                    if not obj.eof:
                        raise zstandard.ZstdError('the frame is cut off')
                except zstandard.ZstdError as exc:
                    self.warn(f'{self.path}: message on {c.topic} logged at {m.log_time} ns is a damaged zstd '
                              f'frame ({exc}); skipped')
                    continue
                self.zstd_messages += 1
                m = dataclasses.replace(m, data=data)
            out.append(m)
        return out

    def count(self, check):
        """(FileStats, {channel id: messages}): from the Statistics, else (no summary, or check) from
        every chunk read."""
        if self.complete and (st := self.statistics) and not check:
            counts, first, last = dict(st.channel_message_counts), st.message_start_time, st.message_end_time
        else:
            counts, times = collections.Counter(), []
            for _, _, ci in self.segments():
                msgs = self.chunk_messages(ci)
                counts.update(m.channel_id for m in msgs)
                times += [min(m.log_time for m in msgs), max(m.log_time for m in msgs)] if msgs else []
            first, last = min(times, default=0), max(times, default=0)
        return FileStats(os.path.basename(self.path), sum(counts.values()), first, last), counts


def _chunk_records(stream, limit):
    """The records inside the Chunk record that mcap reads from ``stream`` (at most ``limit`` bytes),
    decompressed and CRC-checked; raises if there is none or it is damaged."""
    record = next(StreamReader(stream, skip_magic=True, emit_chunks=True, record_size_limit=limit).records)
    if not isinstance(record, Chunk) or record.compression not in _COMPRESSIONS \
            or record.uncompressed_size > _MAX_CHUNK:
        raise ValueError(f'no chunk record here (found {type(record).__name__})')
    return breakup_chunk(record, validate_crc=True)


def _open_file(path):
    """The file at ``path`` open for reading; a ``.mcap.zstd`` one decompressed into an anonymous temporary
    file (removed when closed). BagError (one line) if it cannot be opened or decompressed."""
    try:
        fh = open(path, 'rb')
    except OSError as exc:
        raise BagError(f'{path}: cannot open ({exc.strerror})') from None
    if not path.endswith(ZSTD_SUFFIX):
        return fh
    with fh:
        out = tempfile.TemporaryFile()
        try:
            zstandard.ZstdDecompressor().copy_stream(fh, out)   # a cut-off file gives what it holds
        except (zstandard.ZstdError, OSError) as exc:
            out.close()
            raise BagError(f'{path}: cannot decompress this zstd file ({exc})') from None
    out.seek(0)
    return out


_SPLIT_NAME = re.compile(r'(.*)_(\d+)(\.mcap(?:\.zstd)?)$')   # rosbag2's split files: <name>_<index>.mcap


def _file_sort_key(path):
    match = _SPLIT_NAME.search(path)
    return (int(match.group(2)) if match else -1, path)


class Bag(contextlib.AbstractContextManager):
    """A bag directory (with or without metadata.yaml) or a bare .mcap file, opened (see the module
    docstring); ``open_bag`` is this class. warn: callable(str) receiving damage warnings, default
    ``warnings.warn(..., BagWarning)``. Raises BagError (one line) when the path is missing or not a
    readable bag. Close with ``close()`` or use as a context manager."""

    def __init__(self, path, *, warn=None):
        self.path = os.path.abspath(os.fspath(path))
        self.warnings, self.metadata, self.files = [], None, []
        self._warn_cb = warn or (lambda text: warnings.warn(text, BagWarning, stacklevel=4))
        if not os.path.exists(self.path):
            raise BagError(f'{path}: no such bag (directory or .mcap file)')
        try:
            for p in self._bag_files(path) if os.path.isdir(self.path) else [self.path]:
                self.files.append(_File(p, self._warn))
        except BagError:
            self.close()
            raise
        self.complete = all(f.complete for f in self.files)   # every file has its summary (closed cleanly)
        self.verify(check=False)

    def _bag_files(self, path):
        """The .mcap (and .mcap.zstd) files by index (also a killed recording's later ones); listed but
        missing: warned. A storage or compression this reader cannot read is a BagError."""
        files = sorted(glob.glob(os.path.join(self.path, '*.mcap'))
                       + glob.glob(os.path.join(self.path, '*.mcap' + ZSTD_SUFFIX)), key=_file_sort_key)
        if os.path.isfile(meta_path := os.path.join(self.path, METADATA_FILE)):
            self.metadata = read_metadata_yaml(meta_path)
            _check_storage(meta_path, self.metadata)
            listed = self.metadata.get('relative_file_paths')
            listed = [str(rel) for rel in listed] if isinstance(listed, list) else []
            for rel in listed:
                if not os.path.isfile(full := os.path.join(self.path, rel)):
                    self._warn(f'{full}: listed in metadata.yaml but missing; skipped')
        else:
            listed = []
        self._warn_index_gaps(files, listed)
        for packed in [f for f in files if f.endswith(ZSTD_SUFFIX)]:
            # x.mcap beside x.mcap.zstd (decompressed by hand) is one file twice: read the listed one
            if (plain := packed[:-len(ZSTD_SUFFIX)]) in files:
                keep, drop = ((packed, plain) if os.path.basename(packed) in listed
                              and os.path.basename(plain) not in listed else (plain, packed))
                files.remove(drop)
                self._warn(f'{drop}: the same recording as {os.path.basename(keep)}; skipped')
        if not files:
            if db3 := sorted(glob.glob(os.path.join(self.path, '*.db3'))):
                raise BagError(f'{path}: holds {os.path.basename(db3[0])} (rosbag2 sqlite3 storage) and no .mcap '
                               f'file: {_MCAP_ONLY}')
            raise BagError(f'{path}: no .mcap files in the bag directory')
        return files

    def _warn_index_gaps(self, files, listed):
        """Warn of each split file missing between two present ones of the same name (<name>_<i>.mcap),
        unless metadata.yaml lists it (warned as missing already)."""
        present = collections.defaultdict(set)
        for path in files:
            if match := _SPLIT_NAME.fullmatch(os.path.basename(path)):
                present[match.group(1), match.group(3)].add(int(match.group(2)))
        for (name, ext), indexes in present.items():
            for i in sorted(set(range(min(indexes), max(indexes))) - indexes):
                if (gap := f'{name}_{i}{ext}') not in listed:
                    self._warn(f'{os.path.join(self.path, gap)}: missing between {name}_{min(indexes)}{ext} and '
                               f'{name}_{max(indexes)}{ext}; its messages are not in the bag')

    @property
    def message_compressed(self):
        """True if the bag's messages are zstd frames (rosbag2's compression mode message)."""
        mode = str((self.metadata or {}).get('compression_mode') or '').lower()
        return mode == 'message' or any(f.zstd_messages for f in self.files)

    def _warn(self, text):
        self.warnings.append(text)
        self._warn_cb(text)

    def verify(self, check=True):
        """Set the topics, message_count and the log times (ns). check (and a file without summary): read
        every chunk (decompress, CRC) and count what is readable, damage warned as usual; else from the
        summary's Statistics. Returns the message count."""
        counted = [f.count(check) for f in self.files]   # reading a chunk learns the channels inside
        self.topics, self.file_stats = {}, [stats for stats, _ in counted]
        for f in self.files:
            for c in f.channels.values():
                s = f.schemas.get(c.schema_id)
                self.topics.setdefault(c.topic, TopicInfo(
                    c.topic, s.name if s else '', c.metadata.get('offered_qos_profiles', ''),
                    c.metadata.get('topic_type_hash', ''), c.message_encoding or 'cdr'))
        for f, (_, counts) in zip(self.files, counted):
            for cid, n in counts.items():
                if cid in f.channels:
                    self.topics[f.channels[cid].topic].message_count += n
        self.start_time_ns, self.end_time_ns = time_span(self.file_stats)
        self.duration_ns = self.end_time_ns - self.start_time_ns
        self.message_count = sum(t.message_count for t in self.topics.values())
        return self.message_count

    def info(self):
        """The ``rosbag2_bagfile_information`` dict of this bag, from the current counts; its compression keys
        say how repair writes the files: zstd file compression where the files are .mcap.zstd, messages
        uncompressed."""
        file_mode = any(f.path.endswith(ZSTD_SUFFIX) for f in self.files)
        return bag_info_dict(self.topics.values(), self.file_stats, (self.metadata or {}).get('custom_data'),
                             compression=('zstd', 'FILE') if file_mode else ('', ''))

    def messages(self, topics=None, start_time_ns=None, end_time_ns=None, with_publish_time=False):
        """Yield (topic, msg_type, log_time_ns, raw bytes) in log-time order (ties: file order).

        topics: iterable of topic names (None = all); start_time_ns / end_time_ns: inclusive log-time
        window. with_publish_time: yield a 5th item, the publish time in ns. A chunk is read once every
        message before its first log time has been yielded.
        """
        wanted = None if topics is None else set(topics)
        lo = -1 if start_time_ns is None else start_time_ns
        hi = 1 << 64 if end_time_ns is None else end_time_ns
        segs = sorted((start, i, k, f, ci) for i, f in enumerate(self.files)   # (start, i, k) are unique
                      for k, (start, end, ci) in enumerate(f.segments()) if end >= lo and start <= hi)
        heap, seq = [], itertools.count()
        for start, _, _, f, ci in segs:
            while heap and heap[0][0] < start:
                yield heapq.heappop(heap)[2]
            for m in f.chunk_messages(ci):
                c = f.channels.get(m.channel_id)
                if c is not None and lo <= m.log_time <= hi and (wanted is None or c.topic in wanted):
                    info = self.topics.get(c.topic)
                    item = (c.topic, info.msg_type if info else '', m.log_time, m.data) + (
                        (m.publish_time,) if with_publish_time else ())
                    heapq.heappush(heap, (m.log_time, next(seq), item))
        while heap:
            yield heapq.heappop(heap)[2]

    def close(self):
        for f in self.files:
            f.close()
        self.files = []

    def __exit__(self, *exc):
        self.close()


open_bag = Bag


def _check_storage(meta_path, meta):
    """BagError (one line) for a metadata.yaml whose storage or compression this reader cannot read."""
    storage = meta.get('storage_identifier')
    if storage not in (None, '', 'mcap'):
        raise BagError(f'{meta_path}: storage_identifier {storage!r}: {_MCAP_ONLY}')
    mode = str(meta.get('compression_mode') or '').lower()
    fmt = str(meta.get('compression_format') or '').lower()
    if mode not in ('', 'none') and fmt != 'zstd':
        raise BagError(f'{meta_path}: compression_format {fmt!r} (compression_mode {mode!r}): loco_vib '
                       'decompresses zstd only')
