"""The bag writer's zstd level 1 is its own: any other mcap Writer in the process (a user's, next to
loco_vib.bag) writes the chunks mcap 1.6 writes, ``zstandard.compress(chunk)`` at the default level,
in every thread, also while a bag writer of another thread is closing a chunk."""
import io
import os
import threading

import numpy as np
import pytest
import zstandard
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

import loco_vib.bag  # noqa: F401 - installs the bag writer's compressor shim into mcap.writer
from loco_vib.bag import BagWriter
from loco_vib.bag import writer as bag_writer
from loco_vib.topics import cdr

T0 = 1_765_000_000_000_000_000
LEVEL1 = zstandard.ZstdCompressor(level=1)


def _blocks(n=24, block=1000, rate_hz=20000.0):
    """(topic, raw, log_time) accelerometer blocks: a sine plus rounded noise, as the simulator streams."""
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        t = T0 + k * int(block / rate_hz * 1e9)
        acc = np.round(np.sin(np.arange(block)[:, None] * 0.02 + np.arange(3)) * 8 + rng.normal(size=(block, 3)), 2)
        out.append(('/loco_vib/accel/axlebox_left', cdr.encode_accel_block('axlebox_left', t, rate_hz, acc), t))
    return out


def _chunks(data):
    """[(compressed bytes, uncompressed bytes)] of every zstd Chunk record of an MCAP file."""
    out = []
    for r in StreamReader(io.BytesIO(data), emit_chunks=True).records:
        if isinstance(r, Chunk):
            assert r.compression == 'zstd'
            raw = zstandard.ZstdDecompressor().decompress(r.data, max_output_size=r.uncompressed_size)
            assert len(raw) == r.uncompressed_size
            out.append((r.data, raw))
    return out


def _plain_mcap(blocks):
    """An MCAP file by mcap's own Writer with its defaults (zstd chunks), 64 kB chunks."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=64_000)
    w.start(profile='ros2', library='a user writer')
    cid = w.register_channel('/loco_vib/accel/axlebox_left', 'cdr', w.register_schema('x', 'ros2msg', b''))
    for _, raw, t in blocks:
        w.add_message(cid, log_time=t, data=raw, publish_time=t)
    w.finish()
    return buf.getvalue()


def _assert_mcap_default_level(chunks):
    assert len(chunks) >= 3
    for compressed, raw in chunks:
        assert compressed == zstandard.compress(raw)          # what mcap 1.6 calls, at its default level
        assert compressed != LEVEL1.compress(raw)              # (the two levels differ on this data)


def test_plain_mcap_writer_keeps_the_default_level_after_a_bag_was_written(tmp_path):
    blocks = _blocks()
    with BagWriter(tmp_path / 'bag', chunk_size=64_000) as w:
        for topic, raw, t in blocks:
            w.add_topic(topic, 'sensor_msgs/msg/PointCloud2')
            w.write(topic, raw, t)
    _assert_mcap_default_level(_chunks(_plain_mcap(blocks)))

    bag_file, = [f for f in os.listdir(tmp_path / 'bag') if f.endswith('.mcap')]
    with open(tmp_path / 'bag' / bag_file, 'rb') as f:
        chunks = _chunks(f.read())
    assert len(chunks) >= 3
    for compressed, raw in chunks:
        assert compressed == LEVEL1.compress(raw)
        assert compressed != zstandard.compress(raw)
    assert b''.join(r for _, r in chunks).count(blocks[5][1]) == 1    # the payload, decompressed


def test_plain_writer_in_another_thread_while_a_bag_closes_a_chunk():
    """The level-1 scope is per thread: a chunk closed by another thread meanwhile keeps mcap's level."""
    inside, done, result = threading.Event(), threading.Event(), {}

    def bag_thread():
        with bag_writer._level1_chunks():
            inside.set()
            done.wait(60)

    def user_thread():
        inside.wait(60)
        try:
            result['mcap'] = _plain_mcap(_blocks())
        finally:
            done.set()

    threads = [threading.Thread(target=bag_thread), threading.Thread(target=user_thread)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    _assert_mcap_default_level(_chunks(result['mcap']))


def test_shim_passes_everything_else_to_zstandard():
    import mcap.writer
    shim = mcap.writer.zstandard
    assert shim is not zstandard and shim.ZstdCompressor is zstandard.ZstdCompressor
    data = _blocks(2)[0][1]
    assert shim.compress(data) == zstandard.compress(data)
    assert shim.compress(data, 9) == zstandard.compress(data, 9)
    with bag_writer._level1_chunks():
        assert shim.compress(data) == LEVEL1.compress(data)
        assert shim.compress(data, 9) == zstandard.compress(data, 9)    # an explicit level is kept
    assert shim.compress(data) == zstandard.compress(data)
    with pytest.raises(ZeroDivisionError), bag_writer._level1_chunks():
        1 / 0
    assert shim.compress(data) == zstandard.compress(data)                 # the scope ends on errors too
