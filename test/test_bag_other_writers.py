"""Bags loco_vib did not write: rosbag2's compression modes and storage, a recording without messages
(written by rosbags), a finished MCAP file without a summary section and split files without
metadata.yaml (written by the mcap library). The reference is the other tool's own reader."""
import os
import subprocess

import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import IndexType
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
try:
    from rosbags.rosbag2.writer import CompressionFormat, CompressionMode
except ImportError:   # rosbags < 0.11 nests them in the Writer
    CompressionFormat, CompressionMode = RosbagsWriter.CompressionFormat, RosbagsWriter.CompressionMode

from cli_process import CLI
from loco_vib.bag import BagError, open_bag, repair_bag
from loco_vib.dataset.windows import ExportError, bag_windows
from loco_vib.monitor.bag_analysis import analyze_bag
from test_bag import TS, _stream, mcap_write_stream


def _rosbags_bag(out, stream, mode=None, storage=StoragePlugin.MCAP):
    writer = RosbagsWriter(out, version=9, storage_plugin=storage)
    if mode is not None:
        writer.set_compression(mode, CompressionFormat.ZSTD)
    with writer as w:
        conns = {}
        for topic, msg_type, raw, t in stream:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg_type, typestore=TS)
            w.write(conns[topic], t, raw)


def _rosbags_messages(path):
    with RosbagsReader(path) as r:
        return [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]


def _ours(path, **kw):
    with open_bag(path, **kw) as bag:
        return [(tp, t, bytes(raw)) for tp, _, t, raw in bag.messages()], bag.message_count, bag.warnings


@pytest.mark.parametrize('mode', [CompressionMode.FILE, CompressionMode.MESSAGE], ids=['file', 'message'])
def test_rosbag2_compressed_bags_read_as_rosbags_reads_them(tmp_path, mode):
    """rosbag2's --compression-mode file (<name>.mcap.zstd files) and message (each message a zstd frame):
    loco_vib yields the CDR rosbags' reader yields, repair keeps the bag readable by rosbags, and the
    monitor finds no malformed block."""
    stream = _stream(n_blocks=12)
    bag = tmp_path / 'b'
    _rosbags_bag(bag, stream, mode)
    expected = _rosbags_messages(bag)
    assert len(expected) == len(stream)
    got, count, warned = _ours(bag)
    assert got == expected and count == len(stream) and warned == []
    bare = next(p for p in bag.iterdir() if p.name != 'metadata.yaml')   # the file alone, no metadata.yaml
    assert _ours(bare)[0] == expected
    result = analyze_bag(bag, speed_rpm=3000.0)
    assert {p: r['malformed'] for p, r in result.items()} == {'axlebox_left': 0, 'axlebox_right': 0}

    report = repair_bag(bag, force=True)
    assert report['message_count'] == len(stream)
    assert _rosbags_messages(bag) == expected     # metadata.yaml's compression keys tell the truth
    assert _ours(bag)[0] == expected


def test_repair_of_a_killed_file_compressed_bag_stays_file_compressed(tmp_path):
    """A .mcap.zstd file cut short: repair writes the readable messages back as .mcap.zstd."""
    stream = _stream(n_blocks=100)   # rosbags closes a chunk past 1 MiB: 2 whole chunks before the cut
    bag = tmp_path / 'b'
    _rosbags_bag(bag, stream, CompressionMode.FILE)
    expected = _rosbags_messages(bag)
    (zst,) = bag.glob('*.mcap.zstd')
    import zstandard
    plain = zstandard.ZstdDecompressor().decompressobj().decompress(zst.read_bytes())
    zst.write_bytes(zstandard.ZstdCompressor().compress(plain[:len(plain) * 3 // 4]))   # no summary
    got, _, warned = _ours(bag, warn=lambda _t: None)
    assert 0 < len(got) < len(expected) and set(got) <= set(expected) and warned
    report = repair_bag(bag)
    assert report['files_rewritten'] == [str(zst)] and os.path.exists(f'{zst}.orig')
    assert _rosbags_messages(bag) == got
    with open_bag(bag) as repaired:
        assert repaired.complete and repaired.warnings == []


def test_sqlite3_bag_is_refused_naming_its_storage(tmp_path):
    _rosbags_bag(tmp_path / 'db', _stream(n_blocks=2), storage=StoragePlugin.SQLITE3)
    with pytest.raises(BagError, match=r"storage_identifier 'sqlite3'.*MCAP") as exc:
        open_bag(tmp_path / 'db')
    assert '\n' not in str(exc.value)
    meta = tmp_path / 'db' / 'metadata.yaml'
    os.remove(meta)   # without metadata.yaml, the .db3 file tells
    with pytest.raises(BagError, match=r'\.db3.*MCAP'):
        open_bag(tmp_path / 'db')


def test_compression_loco_vib_cannot_undo_is_one_line(tmp_path):
    _rosbags_bag(tmp_path / 'b', _stream(n_blocks=2), CompressionMode.MESSAGE)
    meta = tmp_path / 'b' / 'metadata.yaml'
    data = yaml.safe_load(meta.read_text())
    data['rosbag2_bagfile_information']['compression_format'] = 'lz4'
    meta.write_text(yaml.safe_dump(data))
    with pytest.raises(BagError, match=r"compression_format 'lz4'.*zstd"):
        open_bag(tmp_path / 'b')


def test_a_finished_mcap_without_summary_section_is_complete(tmp_path):
    """A writer may close a file with an empty summary section (mcap: no indexes, statistics or repeated
    records): it ends in DataEnd, Footer and magic, so it is complete, not a killed recording."""
    stream = _stream(n_blocks=12)
    path = tmp_path / 'b' / 'b_0.mcap'
    path.parent.mkdir()
    with open(path, 'wb') as f:
        w = McapWriter(f, chunk_size=40_000, index_types=IndexType.NONE, repeat_channels=False,
                       repeat_schemas=False, use_statistics=False, use_summary_offsets=False)
        mcap_write_stream(w, stream)
        w.finish()
    with open(path, 'rb') as f:
        expected = sorted((ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages())
    got, count, warned = _ours(path.parent)
    assert sorted(got) == expected and count == len(stream) and warned == []
    res = subprocess.run([*CLI, 'bag', 'info', str(path.parent)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and 'incomplete' not in res.stdout and res.stderr == '', res.stdout + res.stderr
    assert repair_bag(path.parent)['files_rewritten'] == []


def test_accel_topics_without_messages_are_one_line(tmp_path):
    """A recording stopped before its first block (rosbags' writer: connections, no messages): analyze
    printed only the bag's name (exit 0) and export blamed 'single-sample blocks'."""
    bag = tmp_path / 'b'
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for point in ('axlebox_left', 'axlebox_right'):
            w.add_connection(f'/loco_vib/accel/{point}', 'sensor_msgs/msg/PointCloud2', typestore=TS)
    res = subprocess.run([*CLI, 'analyze', str(bag)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert 'no acceleration messages' in res.stderr and '/loco_vib/accel/axlebox_left' in res.stderr
    with pytest.raises(ExportError, match=r'no acceleration messages \(/loco_vib/accel/axlebox_left, '):
        bag_windows(bag)   # export's reader: the same one-line error


def test_a_decompressed_copy_beside_its_mcap_zstd_is_read_once(tmp_path):
    """`zstd -d` run in a file-compressed bag leaves x.mcap beside x.mcap.zstd: one recording, not two."""
    import zstandard
    stream = _stream(n_blocks=6)
    bag = tmp_path / 'b'
    _rosbags_bag(bag, stream, CompressionMode.FILE)
    expected = _rosbags_messages(bag)
    (zst,) = bag.glob('*.mcap.zstd')
    plain = zst.with_suffix('')
    plain.write_bytes(zstandard.ZstdDecompressor().decompressobj().decompress(zst.read_bytes()))
    got, count, warned = _ours(bag, warn=lambda _t: None)
    assert got == expected and count == len(stream)
    assert warned == [f'{plain}: the same recording as {zst.name}; skipped']   # metadata.yaml lists the .zstd


def test_a_split_file_missing_without_metadata_yaml_is_warned(tmp_path):
    """Split files copied without metadata.yaml and without the middle one: the gap is said, not silent."""
    stream = _stream(n_blocks=9)
    bag = tmp_path / 'b'
    bag.mkdir()
    for i in (0, 2):   # b_1.mcap was not copied
        with open(bag / f'b_{i}.mcap', 'wb') as f:
            w = McapWriter(f)
            mcap_write_stream(w, stream[i * len(stream) // 3:(i + 1) * len(stream) // 3])
            w.finish()
    got, _, warned = _ours(bag, warn=lambda _t: None)
    assert warned == [f'{bag / "b_1.mcap"}: missing between b_0.mcap and b_2.mcap; its messages are not in the bag']
    assert 0 < len(got) < len(stream)
