"""Faults around bags: full disks, corrupted chunks in `bag info`, and fuzzed (corrupted / truncated)
files for the reader and `bag repair` (issue 12, items 5-7 and the fuzz tests)."""
import errno
import os
import random
import re
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader as RosbagsReader

from loco_vib.bag import BagError, BagWriter, open_bag, repair_bag
from loco_vib.topics import cdr
from loco_vib.bag import writer as writer_module
import cli_process

CLI = [*cli_process.CLI, 'bag']
T0 = 1_765_000_000_000_000_000


def _bag(path, n_blocks=30, chunk_size=40_000, finish=True):
    """Accel (compressible), clock and diagnostics; returns the (topic, log_time, raw) written."""
    rng = np.random.default_rng(3)
    out = []
    w = BagWriter(path, chunk_size=chunk_size)
    w.add_topic('/loco_vib/accel/p', 'sensor_msgs/msg/PointCloud2')
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    for k in range(n_blocks):
        t = T0 + k * 10_000_000
        acc = np.round(np.sin(np.arange(200)[:, None] * 0.05 + np.arange(3)) * 4 + rng.normal(size=(200, 3)), 1)
        for topic, raw in (('/loco_vib/accel/p', cdr.encode_accel_block('p', t, 20000.0, acc)),
                           ('/clock', cdr.encode_clock(t)),
                           ('/diagnostics', cdr.encode_diagnostic_array(t, [{'level': k % 4, 'name': f'k{k}'}]))):
            w.write(topic, raw, t)
            out.append((topic, t, raw))
    if finish:
        w.close()
    else:
        w._file.abort()
    return out


def _run(args, **kw):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, timeout=120, **kw)


# --- item 5: `bag repair` on a full disk ------------------------------------------------------

def _limited(nbytes):
    """preexec_fn: files of this process cannot grow past nbytes (writes fail as on a full disk)."""
    import resource
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))


def test_repair_on_a_full_disk_one_line_error_no_tmp_left(tmp_path):
    _bag(tmp_path / 'k', finish=False)
    mcap_path = tmp_path / 'k' / 'k_0.mcap'
    before = mcap_path.read_bytes()
    res = _run(['repair', tmp_path / 'k'], preexec_fn=_limited(30_000))
    assert res.returncode == 2, res.stderr
    errors = [ln for ln in res.stderr.splitlines() if not ln.startswith('warning: ')]  # the damage found
    assert len(errors) == 1 and 'cannot write the repaired file' in errors[0]
    assert 'original is unchanged' in res.stderr and 'Traceback' not in res.stderr
    assert sorted(os.listdir(tmp_path / 'k')) == ['k_0.mcap']      # no *.repair_tmp, nothing else
    assert mcap_path.read_bytes() == before
    # with space again the same command succeeds and rosbags reads the result
    res = _run(['repair', tmp_path / 'k'])
    assert res.returncode == 0, res.stderr
    with RosbagsReader(tmp_path / 'k') as r:
        assert r.message_count > 0


def test_repair_enospc_from_the_file_object(tmp_path, monkeypatch):
    """The same with ENOSPC itself, from a file object whose writes fail after 20 kB."""
    _bag(tmp_path / 'k', finish=False)
    real_open = open

    class FullDisk:
        def __init__(self, path, mode):
            self._f, self._n = real_open(path, mode), 0

        def write(self, data):
            self._n += len(data)
            if self._n > 20_000:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self._f.write(data)

        def __getattr__(self, name):
            return getattr(self._f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._f.close()

    monkeypatch.setattr(writer_module, 'open', FullDisk, raising=False)  # repair writes through the bag writer
    with pytest.raises(BagError, match=r'k_0.mcap: cannot write the repaired file \(No space left on device\)'):
        repair_bag(tmp_path / 'k')
    assert sorted(os.listdir(tmp_path / 'k')) == ['k_0.mcap']


# --- item 6: `bag info` on a corrupted chunk ------------------------------------------------

def _corrupt_middle_chunk(mcap_path):
    """Overwrite part of the middle chunk's payload; returns how many messages that chunk held
    (counted by the mcap library on the intact file)."""
    with open(mcap_path, 'rb') as f:
        summary = make_reader(f).get_summary()
    ci = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[len(summary.chunk_indexes) // 2]
    with open(mcap_path, 'rb') as f:
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk
        from mcap.stream_reader import breakup_chunk
        f.seek(ci.chunk_start_offset + 9)
        n = sum(1 for r in breakup_chunk(Chunk.read(ReadDataStream(f))) if type(r).__name__ == 'Message')
    with open(mcap_path, 'r+b') as f:
        f.seek(ci.chunk_start_offset + ci.chunk_length - ci.compressed_size // 2)
        f.write(b'\xde\xad\xbe\xef' * 16)
    return n


def test_info_checks_crcs_or_says_it_did_not(tmp_path):
    written = _bag(tmp_path / 'b')
    lost = _corrupt_middle_chunk(tmp_path / 'b' / 'b_0.mcap')
    assert 0 < lost < len(written)
    res = _run(['info', tmp_path / 'b'])
    assert res.returncode == 0, res.stderr
    assert re.search(rf'Messages:\s+{len(written) - lost}\s+readable of {len(written)} indexed', res.stdout), res.stdout
    assert 'damaged' in res.stderr and 'CRC' in res.stderr or 'crc' in res.stderr
    res = _run(['info', '--no-check', tmp_path / 'b'])
    assert re.search(rf'Messages:\s+{len(written)}\s+\(as indexed; chunks not read, CRCs not checked\)', res.stdout)
    ok = _bag(tmp_path / 'ok')
    res = _run(['info', tmp_path / 'ok'])
    assert re.search(rf'Messages:\s+{len(ok)}\s+\(every chunk read, CRCs checked\)', res.stdout) and not res.stderr


# --- item 7 (writer side): a write failing mid-recording --------------------------------------

def test_writer_after_enospc_keeps_what_is_on_disk(tmp_path, monkeypatch):
    real_open = open

    class FullDisk:  # the bag file: writes fail once it would pass 60 kB
        def __init__(self, path, mode):
            self._f = real_open(path, mode)

        def write(self, data):
            if self._f.tell() + len(data) > 60_000:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self._f.write(data)

        def __getattr__(self, name):
            return getattr(self._f, name)

    monkeypatch.setattr(writer_module, 'open', FullDisk, raising=False)
    w = BagWriter(tmp_path / 'full', chunk_size=20_000)
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.add_topic('/loco_vib/accel/p', 'sensor_msgs/msg/PointCloud2')
    with pytest.raises(OSError, match='No space left'):
        for k in range(1000):
            w.write('/loco_vib/accel/p', cdr.encode_accel_block('p', k, 1000.0, np.full((100, 3), k % 7)), T0 + k)
            w.write('/clock', cdr.encode_clock(k), T0 + k)
    accepted = w.message_count
    count = w.close_after_error()
    assert 0 < count == w.messages_on_disk < accepted           # only the chunks on disk count
    monkeypatch.undo()
    import yaml
    info = yaml.safe_load((tmp_path / 'full' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == count
    report = repair_bag(tmp_path / 'full')
    assert report['message_count'] == count
    with RosbagsReader(tmp_path / 'full') as r:
        assert r.message_count == count


def test_a_damaged_channel_record_outside_the_chunks_does_not_rename_a_topic(tmp_path):
    # Found by the fuzz test below: the Channel records repeated outside the chunks carry no CRC. A
    # killed recording (no summary) whose copy has a zeroed topic name must still read every message
    # under its real topic, from the CRC-checked definition inside the first chunk.
    written = _bag(tmp_path / 'kill', finish=False)
    path = tmp_path / 'kill' / 'kill_0.mcap'
    data = bytearray(path.read_bytes())
    at = data.index(b'/loco_vib/accel/p')              # the uncompressed copy outside the chunks
    data[at + 12:at + 17] = bytes(5)
    path.write_bytes(bytes(data))
    warned = []
    with open_bag(path, warn=warned.append) as bag:
        got = [(tp, t, bytes(raw)) for tp, _, t, raw in bag.messages()]
        assert set(bag.topics) == {'/loco_vib/accel/p', '/clock', '/diagnostics'}
    assert len(got) >= 30 and got == [(tp, t, bytes(raw)) for tp, t, raw in written][:len(got)]   # the open chunk is lost


# --- fuzz: the reader and repair on corrupted and truncated files ---------------------------

@pytest.fixture(scope='module')
def pristine(tmp_path_factory):
    base = tmp_path_factory.mktemp('fuzz')
    finished, killed = base / 'fin', base / 'kill'
    return {'finished': (finished, _bag(finished)), 'killed': (killed, _bag(killed, finish=False))}


def _damage(data, rng, kind):
    data = bytearray(data)
    if kind == 'truncate':
        return bytes(data[:rng.randrange(0, len(data))])
    for _ in range(rng.randrange(1, 6)):
        pos = rng.randrange(0, len(data))
        n = rng.randrange(1, 64)
        if kind == 'flip':
            for i in range(pos, min(pos + n, len(data))):
                data[i] ^= 1 << rng.randrange(8)
        elif kind == 'zero':
            data[pos:pos + n] = bytes(min(n, len(data) - pos))
        else:  # splice: cut a piece out of the middle
            del data[pos:pos + n * 100]
    return bytes(data)


def _check_damaged_bag(path, written):
    """No exception escapes; what is read is a subset of what was written, in log-time order;
    `bag repair` then leaves a bag rosbags reads with the same messages."""
    valid = {(topic, t, bytes(raw)) for topic, t, raw in written}
    try:
        with open_bag(path, warn=lambda _m: None) as bag:
            got = [(tp, t, bytes(raw)) for tp, _, t, raw in bag.messages()]
            bag.verify()
    except BagError as exc:
        assert '\n' not in str(exc)
        return
    assert set(got) <= valid and [g[1] for g in got] == sorted(g[1] for g in got)
    try:
        report = repair_bag(path, warn=lambda _m: None)
    except BagError as exc:
        assert '\n' not in str(exc)
        return
    assert report['message_count'] == len(got)
    with open_bag(path, warn=lambda _m: None) as bag:
        assert bag.complete and [(tp, t, bytes(r)) for tp, _, t, r in bag.messages()] == got
        assert bag.message_count == len(got)


@settings(max_examples=int(os.environ.get("LOCO_VIB_FUZZ_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), which=st.sampled_from(['finished', 'killed']),
       kind=st.sampled_from(['truncate', 'flip', 'zero', 'splice']))
def test_fuzz_reader_and_repair_on_damaged_files(pristine, tmp_path_factory, seed, which, kind):
    src, written = pristine[which]
    rng = random.Random(seed)
    dst = tmp_path_factory.mktemp('case') / 'bag'
    dst.mkdir()
    name = f'{src.name}_0.mcap'
    (dst / name).write_bytes(_damage((src / name).read_bytes(), rng, kind))
    _check_damaged_bag(dst / name, written)       # bare .mcap
    # valid input after bad input: a pristine copy reads completely
    good = dst.parent / 'good'
    shutil.copytree(src, good)
    with open_bag(good, warn=lambda _m: None) as bag:
        n = len(list(bag.messages()))
    assert n == len(written) or which == 'killed'


@settings(max_examples=int(os.environ.get("LOCO_VIB_FUZZ_EXAMPLES", "60")), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), value=st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=8))
def test_fuzz_metadata_yaml(pristine, tmp_path_factory, seed, value):
    """A metadata.yaml with a random value in a random place, or random bytes: a one-line BagError
    or a bag whose messages all read (the .mcap files are intact); repair rewrites it."""
    import yaml
    src, written = pristine['finished']
    dst = tmp_path_factory.mktemp('meta') / 'bag'
    shutil.copytree(src, dst)
    rng = random.Random(seed)
    meta = dst / 'metadata.yaml'
    if rng.random() < 0.2:
        data = bytearray(meta.read_bytes())
        for _ in range(rng.randrange(1, 8)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        meta.write_bytes(bytes(data))
    else:
        doc = yaml.safe_load(meta.read_text())
        node = doc['rosbag2_bagfile_information']
        key = rng.choice(sorted(node))
        if isinstance(node[key], list) and node[key] and isinstance(node[key][0], dict) and rng.random() < 0.5:
            inner = node[key][0]
            inner[rng.choice(sorted(inner))] = value
        else:
            node[key] = value
        meta.write_text(yaml.safe_dump(doc))
    try:
        with open_bag(dst, warn=lambda _m: None) as bag:
            got = list(bag.messages())
    except BagError as exc:
        assert '\n' not in str(exc)
        return
    assert len(got) == len(written)
    report = repair_bag(dst, warn=lambda _m: None, force=True)
    assert report['message_count'] == len(written)
