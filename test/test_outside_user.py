"""What a first outside user ran into (n41): each through the real command line, each failing before
its fix.

- `export` of a bag with a lost block (a live recording, `sensor.<point>.block_loss_probability`)
  was refused ("expected one rate over all accel blocks, found [17241.379, 20000.0] Hz"): the rate
  came from the stamps' span, which a gap lowers. Checked against rosbags' decoding of the bag.
- An output path that cannot be written (`export --out`, `analyze --plot`, `score --plot`,
  `simulate --out`, `dataset --out`) was a traceback; now one line naming the option, exit 2, and
  no half-written file.
- `simulate --fault ...@ONSET` outside the run, `--seed -1`, `--start-time-ns` beyond int32 seconds:
  tracebacks; now one line naming the option and the limit. So were `sim --axles N --namespace` with an
  invalid name, and a `--seed` whose last axle's seed (SEED + N - 1) is out of range named no option.
- A bag writer split below one chunk wrote one file per message (a recorder so configured could not
  stop for minutes); now every file holds at least one chunk. Read back with rosbags.
- `loco-vib param get NODE UNDECLARED` was a KeyError traceback; `param set NODE X 1e2` sent the
  string '1e2'. `loco-vib diag` on SIGTERM was a traceback, and with `--name` it never timed out while
  other nodes published.
- `loco-vib record` (and the demo's recorder) outside make died without AMENT_PREFIX_PATH.
- `loco-vib demo --out DIR` removed DIR whatever it held.
"""
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

import cli_process
from cli_process import one_line
from loco_vib.bag import BagWriter

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / 'bags' / 'sample'      # 4 s at 20 kHz, 1000-sample blocks
LOST = 10                              # the bearing_left block lost: samples 10000..10999 (0.50-0.55 s)


def _copy_without_block(out):
    """The sample bag as one bare .mcap (written by the mcap library itself), bearing_left's block LOST left out."""
    with open(SAMPLE / 'sample_0.mcap', 'rb') as src, open(out, 'wb') as dst:
        w = Writer(dst)
        w.start(profile='ros2', library='test')
        schemas, channels, seen = {}, {}, 0
        for schema, channel, message in make_reader(src).iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[schema.id], channel.metadata)
            if channel.topic == '/loco_vib/accel/bearing_left':
                seen += 1
                if seen == LOST + 1:
                    continue
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()
    return out


def _rosbags_accel(path):
    """{point: (stamp ns of each block, (n, 3) samples of each block)}, decoded by rosbags."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(path) as reader:
        for conn, _t, raw in reader.messages():
            if conn.topic.startswith('/loco_vib/accel/'):
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
                data = np.frombuffer(msg.data.tobytes(), dtype='<f4').reshape(msg.width, 4)[:, 1:]
                out.setdefault(conn.topic.rsplit('/', 1)[1], []).append((stamp, data))
    return out


def test_export_of_a_bag_with_a_lost_block_leaves_out_only_the_windows_across_it(tmp_path):
    bag = _copy_without_block(tmp_path / 'lossy.mcap')
    out = tmp_path / 'w.npz'
    r = cli_process.run_cli('export', bag, '--window-s', '0.25', '--out', out, timeout=300)
    assert r.returncode == 0, r.stderr
    w = np.load(out)
    assert float(w['sample_rate_hz']) == 20000.0
    t0 = 1_700_000_000_000_000_000                        # the sample bag's first stamp
    starts = list((w['t_start_ns'] - t0) // 1_000_000)    # ms: 16 windows of 0.25 s but [0.5, 0.75)
    assert starts == [i * 250 for i in range(16) if i != 2]
    reference = _rosbags_accel(SAMPLE)                     # the full bag: the kept windows are its samples
    for i, point in enumerate(w['points']):
        samples = np.concatenate([a for _, a in reference[point]])
        for k, ms in enumerate(starts):
            n0 = ms * 20
            assert np.array_equal(w['accel'][k, i], samples[n0:n0 + 5000]), (point, ms)


def test_unwritable_outputs_are_one_line(tmp_path):
    a_file = tmp_path / 'a_file'
    a_file.write_text('not a directory')
    line = one_line(cli_process.run_cli('export', SAMPLE, '--out', a_file / 'w.npz', timeout=300), 'export')
    assert line == f'loco-vib export: --out {a_file}/w.npz: cannot write: Not a directory'
    line = one_line(cli_process.run_cli('export', SAMPLE, '--out', a_file / 'w.parquet', timeout=300), 'export')
    assert line.startswith(f'loco-vib export: --out {a_file}/w.parquet: cannot write: ')
    start = time.monotonic()
    line = one_line(cli_process.run_cli('analyze', SAMPLE, '--plot', a_file, timeout=300), 'analyze')
    assert line == f'loco-vib analyze: --plot {a_file}: cannot write: File exists'
    line = one_line(cli_process.run_cli('simulate', '--duration', '0.1', '--out', a_file, timeout=300), 'simulate')
    assert line == f'loco-vib simulate: --out {a_file}: exists and is a file or a bag directory that is not empty'
    spec = tmp_path / 'spec.yaml'
    spec.write_text('base: {duration_s: 0.1}\nseeds: 1\noutputs: [bag]\n')
    line = one_line(cli_process.run_cli('dataset', spec, '--out', a_file, '--workers', '1', timeout=300), 'dataset')
    assert line == f'loco-vib dataset: --out {a_file}/runs: cannot write: Not a directory'
    assert sorted(os.listdir(tmp_path)) == ['a_file', 'spec.yaml']      # nothing half-written left behind
    assert time.monotonic() - start < 240


def test_score_plot_that_cannot_be_written_is_one_line_after_the_table(tmp_path):
    baseline = tmp_path / 'b.json'
    r = cli_process.run_cli('analyze', SAMPLE, '--demod-band', 'resonance', '--save-baseline', baseline, timeout=300)
    assert r.returncode == 0, r.stderr
    a_file = tmp_path / 'a_file'
    a_file.write_text('')
    r = cli_process.run_cli('score', SAMPLE, '--reference', '--baseline', baseline, '--plot', a_file / 'x.png',
                            timeout=300)
    assert one_line(r, 'score') == f'loco-vib score: --plot {a_file}/x.png: cannot write: Not a directory'
    assert 'detections' in r.stdout


@pytest.mark.parametrize('argv, message', [
    (['--fault', 'outer_race@bearing_left:0.1@-1'],
     'fault.bearing_left.outer_race_depth_mm: onset: must be >= 0 s (within the run), got -1'),
    (['--fault', 'outer_race@bearing_left:0.1@5'],
     'fault.bearing_left.outer_race_depth_mm: onset: must be <= 0.2 s (within the run), got 5'),
    (['--set', 'sensor.bearing_left.gain=2@nan'],
     'sensor.bearing_left.gain: onset: must be finite, >= 0 s and <= 0.2 s (within the run), got nan'),
    (['--seed', '-1'], '--seed: must be >= 0 (random seed), got -1'),
    (['--seed', str(2 ** 31)], '--seed: must be <= 2147483647 (random seed), got 2147483648'),
    (['--start-time-ns', str(2 ** 31 * 10 ** 9)], '--start-time-ns: must be <= 2.14748e+18 ns'),
])
def test_simulate_onsets_seed_and_start_stamp_out_of_range_are_one_line(tmp_path, argv, message):
    r = cli_process.run_cli('simulate', '--duration', '0.2', '--quiet', '--out', tmp_path / 'bag', *argv, timeout=300)
    assert message in one_line(r, 'simulate')
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('argv, message', [
    (['--namespace', 'bad//ns'], "--namespace 'bad//ns': Invalid namespace: namespace must not contain repeated '/'"),
    (['--seed', str(2 ** 31 - 1)], '--seed 2147483647: must be 0..2147483646 with 2 axles'),
])
def test_sim_axles_namespace_and_seed_are_one_line(argv, message):
    r = cli_process.run_cli('sim', '--axles', '2', *argv, timeout=120)
    assert message in one_line(r, 'sim')


def test_a_split_below_one_chunk_still_writes_whole_chunks(tmp_path):
    payload = bytes(16_000)                                 # a 1000-sample block's size
    with BagWriter(tmp_path / 'b', split_max_bytes=10, chunk_size=64 * 1024) as w:
        w.add_topic('/x', 'std_msgs/msg/Float32MultiArray')
        for i in range(40):
            w.write('/x', payload, 1_000_000_000 + i * 50_000_000)
    files = sorted((tmp_path / 'b').glob('*.mcap'))
    assert 2 <= len(files) <= 40 * 16_000 // (64 * 1024) + 1       # one chunk (4-5 messages) a file, not 40 files
    with Reader(tmp_path / 'b') as reader:
        assert sum(1 for _ in reader.messages()) == 40


# --- against a running (fake) simulator -------------------------------------------------------------

@pytest.fixture(scope='module')
def graph():
    from ros_harness import RosGraph
    with RosGraph(domain_id=57) as g:
        sim = g.start(['simulator'], env={'LOCO_VIB_FAKE_SIM': '1'})
        g.wait_for_node('/loco_vib_simulator', timeout=60, process=sim)
        g.wait_for_service('/loco_vib_simulator/set_parameters', timeout=30, process=sim)
        g.sim = sim
        yield g


def test_param_get_of_an_undeclared_name_and_a_number_in_e_notation(graph):
    r = graph.run(['loco-vib', 'param', 'get', '/loco_vib_simulator', 'no_such_parameter'], timeout=60)
    assert r.returncode == 1 and 'Traceback' not in r.stderr, r.stderr
    assert r.stderr.strip() == 'parameter not declared on /loco_vib_simulator: no_such_parameter'
    r = graph.run(['loco-vib', 'param', 'set', '/loco_vib_simulator', 'torque_nm', '1.5e3'], timeout=60)
    assert r.returncode == 0, r.stderr
    r = graph.run(['loco-vib', 'param', 'set', '/loco_vib_simulator', 'speed_rpm', '2e3'], timeout=60)
    assert r.returncode == 0, r.stderr
    assert graph.get_parameters('/loco_vib_simulator', ['speed_rpm', 'torque_nm']) == \
        {'speed_rpm': 2000.0, 'torque_nm': 1500.0}
    assert graph.sim.alive


def test_diag_stops_cleanly_on_sigterm_and_times_out_on_an_unmatched_name(graph):
    proc = subprocess.Popen([*cli_process.CLI, 'diag', '--name', 'realtime'], env=graph.env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        first = proc.stdout.readline()              # a status came: the watch is running
        assert 'loco_vib_simulator: realtime' in first and time.monotonic() < deadline
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and 'Traceback' not in err, err
    r = graph.run(['loco-vib', 'diag', '--name', 'no_such_node', '--timeout', '3'], timeout=60)
    assert r.returncode == 2 and r.stdout == '', r.stdout
    assert r.stderr.strip().startswith("loco-vib diag: no /diagnostics status matching 'no_such_node' within 3 s")


def test_monitor_keeps_a_burst_of_blocks(graph):
    """A burst of 30 blocks (1.5 s) arriving at once, as after a stall of the monitor's executor on a
    busy machine: with the stream's depth of 5 the monitor lost 25 and reported a gap (and so withheld
    every band, as `make demo` did at the fault); it queues 40 blocks now."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2
    from ros_harness import SENSOR_QOS
    from loco_vib.ros.messages import accel_block_to_pointcloud2
    mon = graph.start(['monitor', '--ros-args', '-r', '__ns:=/burst', '-p', 'points:=[bearing_left]',
                       '-p', 'speed_rpm:=3000.0'])
    graph.wait_for_node('/burst/loco_vib_monitor', timeout=60, process=mon)
    pub = graph.node.create_publisher(PointCloud2, '/burst/loco_vib/accel/bearing_left', SENSOR_QOS)
    graph.wait_until(lambda: pub.get_subscription_count() > 0, 30, 'the monitor subscribes', process=mon)
    diag = graph.subscribe('/diagnostics', DiagnosticArray)
    rng = np.random.default_rng(1)
    t0 = 1_700_000_000_000_000_000

    def send(k):
        pub.publish(accel_block_to_pointcloud2('bearing_left', t0 + k * 50_000_000, 20000.0,
                                               rng.normal(size=(1000, 3)).astype(np.float32)))
    k = 0
    for _ in range(40):                 # 2 s at the stream's pace
        send(k)
        k += 1
        time.sleep(0.05)
    for _ in range(30):                 # the burst
        send(k)
        k += 1
    for _ in range(40):
        send(k)
        k += 1
        time.sleep(0.05)

    def last_status():
        for msg in reversed(diag.messages):
            for st in msg.status:
                if st.name == 'loco_vib_monitor: bearing_left':        # the only monitor on this domain
                    v = {kv.key: kv.value for kv in st.values}
                    if float(v.get('window_end_s') or 0) >= (t0 * 1e-9 + (k - 2) * 0.05 - 1.0):
                        return v
        return None
    graph.wait_until(lambda: last_status() is not None, 30, 'a status after the burst', process=mon)
    assert last_status()['gaps'] == '0', last_status()
    assert mon.alive


def test_record_needs_no_ament_prefix_path(graph, tmp_path):
    """`loco-vib record` in a plain shell (the venv's console script, nothing sourced: AMENT_PREFIX_PATH
    is set only by the Makefile and the test harness) died in ament_index_python with a traceback, and
    so did the recorder of `loco-vib demo` run outside make."""
    out = tmp_path / 'rec'
    r = graph.run(['loco-vib', 'record', '--out', str(out), '--duration', '3',
                   '--topics', '/loco_vib/accel/bearing_left'], env={'AMENT_PREFIX_PATH': ''}, timeout=120)
    assert r.returncode == 0 and 'Traceback' not in r.stderr, r.stderr
    with Reader(out) as reader:
        assert [c.topic for c in reader.connections] == ['/loco_vib/accel/bearing_left']
        assert reader.message_count > 0


def test_demo_out_never_removes_a_directory_that_is_not_a_bag(tmp_path):
    """`loco-vib demo --out DIR` re-creates the bag directory: it removed DIR whatever it held
    (`--out .` took the working directory with it), and `--out FILE` was a traceback."""
    keep = tmp_path / 'work'
    keep.mkdir()
    (keep / 'thesis.txt').write_text('precious')
    domain = str(58 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0')))   # were it to start at all
    line = one_line(cli_process.run_cli('demo', '--domain-id', domain, '--out', keep, timeout=120), 'demo')
    assert line == f'loco-vib demo: --out {keep}: not a bag directory (holds thesis.txt): not removed'
    assert (keep / 'thesis.txt').read_text() == 'precious'
    a_file = tmp_path / 'a_file'
    a_file.write_text('x')
    line = one_line(cli_process.run_cli('demo', '--domain-id', domain, '--out', a_file, timeout=120), 'demo')
    assert line == f'loco-vib demo: --out {a_file}: exists and is not a bag directory: not removed'
    from loco_vib.bag.writer import remove_bag_directory
    with BagWriter(tmp_path / 'old_demo') as w:          # a bag, and a repair backup beside it: removed
        w.add_topic('/x', 'std_msgs/msg/Float32MultiArray')
        w.write('/x', bytes(8), 1)
    (tmp_path / 'old_demo' / 'old_demo_0.mcap.orig').write_bytes(b'')
    remove_bag_directory(tmp_path / 'old_demo')
    assert not (tmp_path / 'old_demo').exists()
