"""Bags written by `loco-vib simulate` are rosbag2 bags an independent reader (rosbags) decodes fully."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[1]
TOPICS = {'/loco_vib/accel/bearing_left', '/loco_vib/accel/bearing_right', '/loco_vib/accel/wheel_left',
          '/loco_vib/accel/wheel_right', '/loco_vib/shaft_speeds', '/clock', '/diagnostics'}


def _decode_all(path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype), conn))
    return out


@pytest.fixture(scope='module')
def simulated_run(tmp_path_factory):
    """(bag path, stdout) of `loco-vib simulate`, run in a fresh directory with a relative --out as the README does."""
    cwd = tmp_path_factory.mktemp('sim')
    cmd = [sys.executable, '-c', 'import sys; from loco_vib.cli import main; sys.exit(main(sys.argv[1:]))',
           'simulate', '--duration', '1.5', '--seed', '1', '--fault', 'inner_race@bearing_right:0.05@0.25',
           '--start-time-ns', '1700000000000000000', '--quiet', '--out', 'bags/run']
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd)
    assert res.returncode == 0, res.stderr
    return cwd / 'bags' / 'run', res.stdout


@pytest.fixture(scope='module')
def simulated(simulated_run):
    return simulated_run[0]


def test_simulate_prints_the_files_under_the_out_path_it_was_given(simulated_run):
    """The summary names the bag's files as the user named the bag (README: `bags/readme_run/readme_run_0.mcap`),
    not as absolute paths, and each named file is the bag's only MCAP file."""
    path, stdout = simulated_run
    lines = stdout.splitlines()
    assert lines[0].startswith('wrote bags/run: 1.50 s simulated, ')
    assert lines[1:] == ['  bags/run/run_0.mcap']
    assert sorted(p.name for p in path.glob('*.mcap')) == ['run_0.mcap']


def test_simulated_bag_decodes_with_rosbags(simulated):
    msgs = _decode_all(simulated)
    assert set(msgs) == TOPICS
    accel = msgs['/loco_vib/accel/bearing_left']
    assert len(accel) == 30                                    # 1.5 s of 50 ms blocks
    stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for _, m, _ in accel]
    assert np.all(np.diff(stamps) == 50_000_000) and stamps[0] == 1700000000000000000
    m = accel[0][1]
    assert (m.height, m.width, m.point_step, m.is_bigendian) == (1, 1000, 16, False)
    assert [f.name for f in m.fields] == ['t', 'ax', 'ay', 'az']
    data = np.frombuffer(m.data.tobytes(), dtype='<f4').reshape(1000, 4)
    assert np.allclose(data[:, 0], np.arange(1000) / 20000.0)
    assert np.all(np.isfinite(data)) and np.abs(data[:, 1:]).max() > 0
    js = msgs['/loco_vib/shaft_speeds'][0][1]
    assert list(js.name) == ['motor_shaft', 'axle']
    assert js.velocity[0] == pytest.approx(3200 * np.pi / 30) and js.velocity[1] == pytest.approx(-3200 * np.pi / 30 * 14 / 63)
    faults = [s for _, d, _ in msgs['/diagnostics'] for s in d.status if s.name.endswith(': faults')]
    assert 'no faults' in faults[0].message
    assert 'bearing_right.inner_race_depth_mm=0.05' in faults[-1].message
    # sensor streams are offered best-effort (the sensor-data profile), /clock reliable + transient-local
    for topic in TOPICS:
        (qos,) = msgs[topic][0][2].ext.offered_qos_profiles
        want = QosReliability.RELIABLE if topic in ('/clock', '/diagnostics') else QosReliability.BEST_EFFORT
        assert qos.reliability == want, (topic, qos.reliability)
    (clock_qos,) = msgs['/clock'][0][2].ext.offered_qos_profiles
    assert clock_qos.durability == QosDurability.TRANSIENT_LOCAL


def test_committed_sample_bag_decodes_with_rosbags():
    msgs = _decode_all(ROOT / 'bags' / 'sample')
    assert set(msgs) == TOPICS
    assert len(msgs['/loco_vib/accel/bearing_left']) == 80    # 4 s
    truth = [s.message for _, d, _ in msgs['/diagnostics'] for s in d.status if s.name.endswith(': faults')]
    assert truth[0] == 'no faults' and 'bearing_left.outer_race_depth_mm=0.1' in truth[-1]
