"""Minimal MCAP (v0) file writer and record parsing, written for speed and crash robustness.

Layout written by ``McapFileWriter``: magic, Header, then Schema and Channel records directly in
the data section (never inside chunks, so one damaged chunk cannot hide a channel), Chunks each
followed by their MessageIndex records (the file is flushed after every chunk, so a hard kill
loses at most the chunk being filled), Metadata records, DataEnd, then the summary (Schemas,
Channels, Statistics, ChunkIndexes, MetadataIndexes), SummaryOffsets, Footer, magic.
Spec: https://mcap.dev/spec.
"""
import struct
import zlib

MAGIC = b'\x89MCAP0\r\n'

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

KNOWN_COMPRESSIONS = ('', 'zstd', 'lz4')

_REC = struct.Struct('<BQ')
_MSG_HEAD = struct.Struct('<BQHIQQ')     # opcode, length, channel_id, sequence, log_time, publish_time
_MSG_BODY = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')     # message_start_time, message_end_time, uncompressed_size, crc
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')


def _string(s):
    b = s.encode('utf-8')
    return _U32.pack(len(b)) + b


def _bytes(b):
    return _U32.pack(len(b)) + bytes(b)


def _str_map(d):
    body = b''.join(_string(k) + _string(v) for k, v in d.items())
    return _U32.pack(len(body)) + body


def record(opcode, body):
    return _REC.pack(opcode, len(body)) + body


def header_record(profile, library):
    return record(OP_HEADER, _string(profile) + _string(library))


def schema_record(schema_id, name, encoding, data):
    return record(OP_SCHEMA, _U16.pack(schema_id) + _string(name) + _string(encoding) + _bytes(data))


def channel_record(channel_id, schema_id, topic, message_encoding, metadata):
    return record(OP_CHANNEL, _U16.pack(channel_id) + _U16.pack(schema_id) + _string(topic)
                  + _string(message_encoding) + _str_map(metadata))


def metadata_record(name, metadata):
    return record(OP_METADATA, _string(name) + _str_map(metadata))


class Compressor:
    """Chunk compression: 'zstd' (zstandard or backports.zstd) or '' (none)."""

    def __init__(self, compression, level=1):
        self.name = compression
        if compression == 'zstd':
            try:
                import zstandard
                c = zstandard.ZstdCompressor(level=level)
                self.compress = c.compress
            except ImportError:  # pragma: no cover - fallback for Python with backports.zstd only
                from backports import zstd
                self.compress = lambda data: zstd.compress(data, level)
        elif compression in ('', None, 'none'):
            self.name = ''
            self.compress = bytes
        else:
            raise ValueError(f'compression: {compression!r} is not one of zstd|none')


def decompress(compression, data, uncompressed_size):
    """Decompress a chunk's records; raises ValueError on unknown compression or bad data."""
    if compression == '':
        return bytes(data)
    if compression == 'zstd':
        try:
            import zstandard
            try:
                return zstandard.ZstdDecompressor().decompress(data, max_output_size=uncompressed_size)
            except zstandard.ZstdError as exc:
                raise ValueError(f'zstd: {exc}') from None
        except ImportError:  # pragma: no cover
            from backports import zstd
            try:
                return zstd.decompress(bytes(data))
            except zstd.ZstdError as exc:
                raise ValueError(f'zstd: {exc}') from None
    if compression == 'lz4':
        try:
            import lz4.frame
        except ImportError:
            raise ValueError('lz4-compressed chunk, but the lz4 module is not installed') from None
        try:
            return lz4.frame.decompress(bytes(data))
        except RuntimeError as exc:
            raise ValueError(f'lz4: {exc}') from None
    raise ValueError(f'unknown chunk compression {compression!r}')


class McapFileWriter:
    """Write one MCAP file. Not thread-safe; call ``finish()`` to write the summary.

    chunk_size: uncompressed bytes of message records after which a chunk is written.
    chunk_max_duration_ns: a chunk is also written once its messages span this log time (bounds
    what a hard kill can lose); None = size only.
    """

    def __init__(self, path, *, profile='ros2', library='loco_vib', chunk_size=768 * 1024,
                 compression='zstd', chunk_max_duration_ns=None, compression_level=1):
        self.path = str(path)
        self._f = open(self.path, 'xb')
        self._compressor = Compressor(compression, compression_level)
        self.chunk_size = int(chunk_size)
        self.chunk_max_duration_ns = chunk_max_duration_ns
        self._pos = 0
        self._schemas = {}       # id -> record bytes
        self._channels = {}      # id -> record bytes
        self._chunk_indexes = []
        self._metadata_indexes = []
        self._channel_counts = {}
        self.message_count = 0
        self.message_start_time = None
        self.message_end_time = None
        self._chunk_reset()
        self._write(MAGIC + header_record(profile, library))
        self.finished = False

    @property
    def bytes_written(self):
        """Bytes in the file so far (the chunk being filled is not included)."""
        return self._pos

    @property
    def pending_bytes(self):
        """Uncompressed bytes of messages waiting in the current chunk."""
        return self._chunk_len

    def _write(self, data):
        self._f.write(data)
        self._pos += len(data)

    def _chunk_reset(self):
        self._chunk_parts = []
        self._chunk_len = 0
        self._chunk_index = {}
        self._chunk_start = None
        self._chunk_end = None

    def add_schema(self, schema_id, name, encoding, data):
        rec = schema_record(schema_id, name, encoding, data)
        self._schemas[schema_id] = rec
        self._write(rec)

    def add_channel(self, channel_id, schema_id, topic, message_encoding, metadata):
        rec = channel_record(channel_id, schema_id, topic, message_encoding, metadata)
        self._channels[channel_id] = rec
        self._channel_counts.setdefault(channel_id, 0)
        self._write(rec)

    def add_message(self, channel_id, log_time, data, publish_time, sequence=0):
        head = _MSG_HEAD.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        idx = self._chunk_index.get(channel_id)
        if idx is None:
            idx = self._chunk_index[channel_id] = []
        idx.append((log_time, self._chunk_len))
        self._chunk_parts.append(head)
        self._chunk_parts.append(data)
        self._chunk_len += 31 + len(data)
        if self._chunk_start is None:
            self._chunk_start = self._chunk_end = log_time
        else:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            if log_time > self._chunk_end:
                self._chunk_end = log_time
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        self.message_count += 1
        if self.message_start_time is None or log_time < self.message_start_time:
            self.message_start_time = log_time
        if self.message_end_time is None or log_time > self.message_end_time:
            self.message_end_time = log_time
        if self._chunk_len >= self.chunk_size or (
                self.chunk_max_duration_ns is not None
                and self._chunk_end - self._chunk_start >= self.chunk_max_duration_ns):
            self.flush()

    def flush(self):
        """Write the chunk being filled (if any) and flush the file to the OS."""
        if self._chunk_parts:
            self._write_chunk()
        self._f.flush()

    def _write_chunk(self):
        records = b''.join(self._chunk_parts)
        compressed = self._compressor.compress(records)
        comp = self._compressor.name
        if comp and len(compressed) >= len(records):  # incompressible: store as is
            compressed, comp = records, ''
        body_head = (_CHUNK_HEAD.pack(self._chunk_start, self._chunk_end, len(records), zlib.crc32(records))
                     + _string(comp) + _U64.pack(len(compressed)))
        chunk_start_offset = self._pos
        self._write(_REC.pack(OP_CHUNK, len(body_head) + len(compressed)) + body_head)
        self._write(compressed)
        chunk_length = self._pos - chunk_start_offset
        index_offsets = {}
        index_start = self._pos
        for channel_id, entries in self._chunk_index.items():
            flat = [v for e in entries for v in e]
            body = _U16.pack(channel_id) + _U32.pack(16 * len(entries)) + struct.pack(f'<{len(flat)}Q', *flat)
            index_offsets[channel_id] = self._pos
            self._write(record(OP_MESSAGE_INDEX, body))
        offsets_body = b''.join(_U16.pack(k) + _U64.pack(v) for k, v in index_offsets.items())
        self._chunk_indexes.append(record(OP_CHUNK_INDEX, _U64.pack(self._chunk_start) + _U64.pack(self._chunk_end)
                                          + _U64.pack(chunk_start_offset) + _U64.pack(chunk_length)
                                          + _U32.pack(len(offsets_body)) + offsets_body
                                          + _U64.pack(self._pos - index_start) + _string(comp)
                                          + _U64.pack(len(compressed)) + _U64.pack(len(records))))
        self._chunk_reset()

    def add_metadata(self, name, metadata):
        self.flush()
        offset = self._pos
        rec = metadata_record(name, metadata)
        self._write(rec)
        self._metadata_indexes.append(
            record(OP_METADATA_INDEX, _U64.pack(offset) + _U64.pack(len(rec)) + _string(name)))

    def finish(self):
        """Write the last chunk, DataEnd, summary, summary offsets and footer; close the file."""
        if self.finished:
            return
        if self._chunk_parts:
            self._write_chunk()
        self._write(record(OP_DATA_END, _U32.pack(0)))
        summary_start = self._pos
        groups = []
        counts_body = b''.join(_U16.pack(k) + _U64.pack(v) for k, v in sorted(self._channel_counts.items()))
        stats = record(OP_STATISTICS, _U64.pack(self.message_count) + _U16.pack(len(self._schemas))
                       + _U32.pack(len(self._channels)) + _U32.pack(0) + _U32.pack(len(self._metadata_indexes))
                       + _U32.pack(len(self._chunk_indexes)) + _U64.pack(self.message_start_time or 0)
                       + _U64.pack(self.message_end_time or 0) + _U32.pack(len(counts_body)) + counts_body)
        for opcode, recs in ((OP_SCHEMA, list(self._schemas.values())), (OP_CHANNEL, list(self._channels.values())),
                             (OP_STATISTICS, [stats]), (OP_CHUNK_INDEX, self._chunk_indexes),
                             (OP_METADATA_INDEX, self._metadata_indexes)):
            if recs:
                data = b''.join(recs)
                groups.append((opcode, summary_start + sum(len(g) for _, _, g in groups), data))
        summary = b''.join(g for _, _, g in groups)
        summary_offset_start = summary_start + len(summary)
        offsets = b''.join(record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, start, len(g))) for op, start, g in groups)
        footer_head = _REC.pack(OP_FOOTER, 20) + _U64.pack(summary_start) + _U64.pack(summary_offset_start)
        crc = zlib.crc32(summary + offsets + footer_head)
        self._write(summary + offsets + footer_head + _U32.pack(crc) + MAGIC)
        self._f.flush()
        self._f.close()
        self.finished = True

    def abort(self):
        """Close without a summary (what a crash leaves behind); for tests and error paths."""
        if not self.finished:
            self._f.flush()
            self._f.close()
            self.finished = True


def parse_string(buf, pos):
    n = _U32.unpack_from(buf, pos)[0]
    pos += 4
    if pos + n > len(buf):
        raise ValueError('string runs past the end of its record')
    return bytes(buf[pos:pos + n]).decode('utf-8'), pos + n


def parse_str_map(buf, pos):
    n = _U32.unpack_from(buf, pos)[0]
    pos += 4
    end = pos + n
    if end > len(buf):
        raise ValueError('map runs past the end of its record')
    out = {}
    while pos < end:
        k, pos = parse_string(buf, pos)
        v, pos = parse_string(buf, pos)
        out[k] = v
    return out, end


def parse_schema(body):
    """Schema body -> (id, name, encoding, data bytes)."""
    schema_id = _U16.unpack_from(body, 0)[0]
    name, pos = parse_string(body, 2)
    encoding, pos = parse_string(body, pos)
    n = _U32.unpack_from(body, pos)[0]
    data = bytes(body[pos + 4:pos + 4 + n])
    return schema_id, name, encoding, data


def parse_channel(body):
    """Channel body -> (id, schema_id, topic, message_encoding, metadata dict)."""
    channel_id, schema_id = struct.unpack_from('<HH', body, 0)
    topic, pos = parse_string(body, 4)
    encoding, pos = parse_string(body, pos)
    metadata, pos = parse_str_map(body, pos)
    return channel_id, schema_id, topic, encoding, metadata


def parse_metadata(body):
    name, pos = parse_string(body, 0)
    metadata, _ = parse_str_map(body, pos)
    return name, metadata


def parse_chunk_header(body_prefix):
    """First bytes of a Chunk body -> (start, end, uncompressed_size, crc, compression, records_size, header_len)."""
    start, end, usize, crc = _CHUNK_HEAD.unpack_from(body_prefix, 0)
    compression, pos = parse_string(body_prefix, 28)
    records_size = _U64.unpack_from(body_prefix, pos)[0]
    return start, end, usize, crc, compression, records_size, pos + 8


def parse_chunk_index(body):
    """ChunkIndex body -> dict(start, end, offset, length, channels, message_index_length, compression,
    compressed_size, uncompressed_size)."""
    start, end, offset, length = struct.unpack_from('<QQQQ', body, 0)
    n = _U32.unpack_from(body, 32)[0]
    pos = 36
    channels = {}
    for p in range(pos, pos + n, 10):
        cid, off = struct.unpack_from('<HQ', body, p)
        channels[cid] = off
    pos += n
    index_length = _U64.unpack_from(body, pos)[0]
    compression, pos = parse_string(body, pos + 8)
    csize, usize = struct.unpack_from('<QQ', body, pos)
    return {'start': start, 'end': end, 'offset': offset, 'length': length, 'channels': channels,
            'message_index_length': index_length, 'compression': compression,
            'compressed_size': csize, 'uncompressed_size': usize}


def parse_statistics(body):
    (message_count, schema_count, channel_count, attachment_count, metadata_count, chunk_count,
     start, end) = struct.unpack_from('<QHIIIIQQ', body, 0)
    n = _U32.unpack_from(body, 42)[0]
    counts = {}
    for p in range(46, 46 + n, 10):
        cid, c = struct.unpack_from('<HQ', body, p)
        counts[cid] = c
    return {'message_count': message_count, 'chunk_count': chunk_count, 'start': start, 'end': end,
            'channel_message_counts': counts}


def iter_chunk_messages(records):
    """Records of a decompressed chunk -> yields (opcode, body memoryview) for every record.

    Raises ValueError when a record runs past the end (corrupt chunk content).
    """
    buf = memoryview(records)
    pos = 0
    end = len(buf)
    unpack = _REC.unpack_from
    while pos < end:
        if pos + 9 > end:
            raise ValueError('chunk ends inside a record header')
        opcode, length = unpack(buf, pos)
        body_start = pos + 9
        pos = body_start + length
        if pos > end:
            raise ValueError(f'record (opcode 0x{opcode:02x}) runs past the end of its chunk')
        yield opcode, buf[body_start:pos]


def parse_message(body):
    """Message body -> (channel_id, sequence, log_time, publish_time, data memoryview)."""
    channel_id, sequence, log_time, publish_time = _MSG_BODY.unpack_from(body, 0)
    return channel_id, sequence, log_time, publish_time, body[22:]
