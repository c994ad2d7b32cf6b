"""`loco-vib export`: windows of the committed sample bag checked against rosbags' decoding of it."""
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from loco_vib.dataset.windows import ExportError, bag_windows
from loco_vib.sim.settings import FAULT_SHAPE_SUFFIXES, FAULT_SPECS
from cli_process import CLI

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / 'bags' / 'sample'      # 4 s; outer race 0.1 mm on bearing_left from 2 s
FAULT = 'fault.bearing_left.outer_race_depth_mm'


@pytest.fixture(scope='module')
def reference():
    """Per point the concatenated (t_abs_ns, ax, ay, az) and the JointState speeds, decoded by rosbags."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    accel, speeds = {}, []
    with Reader(SAMPLE) as reader:
        for conn, _t, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic.startswith('/loco_vib/accel/'):
                data = np.frombuffer(msg.data.tobytes(), dtype='<f4').reshape(msg.width, 4)
                accel.setdefault(conn.topic.rsplit('/', 1)[1], []).append(data[:, 1:])
            elif conn.topic == '/loco_vib/shaft_speeds':
                stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
                speeds.append((stamp, dict(zip(msg.name, msg.velocity))))
    return {p: np.concatenate(v) for p, v in accel.items()}, speeds


def _export(out, *extra):
    res = subprocess.run([*CLI, 'export', str(SAMPLE), '--out', str(out), *extra], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    return res


def test_npz_windows_match_rosbags_and_carry_labels(tmp_path, reference):
    accel_ref, speeds = reference
    res = _export(tmp_path / 'w.npz', '--window-s', '0.5')
    assert '8 windows x 4 points x 10000 samples' in res.stdout
    w = np.load(tmp_path / 'w.npz')
    assert float(w['sample_rate_hz']) == 20000.0
    points = list(w['points'])
    for i, p in enumerate(points):
        assert np.array_equal(w['accel'][:, i].reshape(-1, 3), accel_ref[p][:80000])
    assert np.all(np.diff(w['t_start_ns']) == 500_000_000) and w['t_start_ns'][0] == 1700000000000000000
    j = list(w['fault_parameters']).index(FAULT)
    assert list(w['severity'][:, j]) == [0.0] * 4 + [0.1] * 4
    assert list(w['active_fraction'][:, j]) == [0.0] * 4 + [1.0] * 4
    assert set(w['fault_parameters']) == {s.name for s in FAULT_SPECS if not s.name.endswith(FAULT_SHAPE_SUFFIXES)}
    others = np.delete(w['severity'], j, axis=1)
    assert not others.any()
    assert list(w['fault_kind']) == ['none'] * 4 + ['outer_race'] * 4
    assert list(w['fault_location']) == [''] * 4 + ['bearing_left'] * 4
    k = list(w['shafts']).index('motor_shaft')
    for win in range(8):
        inside = [sp['motor_shaft'] for t, sp in speeds if w['t_start_ns'][win] <= t < w['t_end_ns'][win]]
        assert w['shaft_speed_rad_s'][win, k] == pytest.approx(np.mean(inside))
    assert w['shaft_speed_rad_s'][0, k] == pytest.approx(3200 * np.pi / 30)


def test_onset_inside_a_window_gives_the_fraction(tmp_path):
    w = bag_windows(SAMPLE, 0.8)       # windows [1.6, 2.4) s straddles the 2 s onset
    j = list(w['fault_parameters']).index(FAULT)
    assert w['active_fraction'][2, j] == pytest.approx(0.5)
    assert w['severity'][2, j] == 0.1 and w['fault_kind'][2] == 'outer_race'
    assert list(w['severity'][:, j]) == [0.0, 0.0, 0.1, 0.1, 0.1]


def test_parquet_holds_the_same_windows(tmp_path):
    _export(tmp_path / 'w.parquet')
    _export(tmp_path / 'w.npz')
    w = np.load(tmp_path / 'w.npz')
    table = pq.read_table(tmp_path / 'w.parquet')
    assert table.num_rows == 4 and table.schema.metadata[b'sample_rate_hz'] == b'20000.0'
    rows = table.to_pydict()
    for i, p in enumerate(w['points']):
        for a, axis in enumerate(('ax', 'ay', 'az')):
            assert np.array_equal(np.array(rows[f'accel.{p}.{axis}'], dtype=np.float32), w['accel'][:, i, :, a])
    j = list(w['fault_parameters']).index(FAULT)
    assert rows[FAULT] == list(w['severity'][:, j]) and rows['fault_kind'] == list(w['fault_kind'])


def test_bad_export_arguments_are_one_line(tmp_path):
    res = subprocess.run([*CLI, 'export', str(SAMPLE), '--window-s', '9', '--out', str(tmp_path / 'w.npz')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and res.stderr.count('\n') == 1 and 'window_s: 9' in res.stderr
    res = subprocess.run([*CLI, 'export', str(tmp_path / 'nothing'), '--out', str(tmp_path / 'w.npz')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and res.stderr.count('\n') == 1 and 'no such bag' in res.stderr
    with pytest.raises(ExportError, match='hop_s'):
        bag_windows(SAMPLE, 1.0, hop_s=0)


def test_window_and_hop_below_one_sample_are_refused():
    """A hop rounded to 0 samples crashed range() with a traceback; one sample (1/fs) is the limit."""
    with pytest.raises(ExportError, match=r"hop_s: must be >= 5e-05 s \(one sample at the bag's 20000 Hz\), got 1e-09"):
        bag_windows(SAMPLE, 1.0, hop_s=1e-9)
    with pytest.raises(ExportError, match=r'window_s: must be >= 5e-05 s'):
        bag_windows(SAMPLE, 1e-9)
    w = bag_windows(SAMPLE, 1.0 / 20000, hop_s=0.5)      # exactly one sample is allowed
    assert w['accel'].shape[2] == 1


def test_export_larger_than_the_size_limit_is_refused_before_it_is_built(tmp_path):
    """Every sample as a start of a 1 s window: W x 4 points x 20000 x 3 x 4 bytes, far past EXPORT_BYTES."""
    res = subprocess.run([*CLI, 'export', str(SAMPLE), '--hop-s', '5e-5', '--out', str(tmp_path / 'w.npz')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and res.stderr.count('\n') == 1, res.stderr
    windows = 80000 - 20000 + 1                       # the 4 s sample bag at 20 kHz, a start at every sample
    assert f'{windows} windows' in res.stderr
    assert f'{windows * 4 * 20000 * 12 / 1e9:.3g} GB' in res.stderr and '<= 4 GB' in res.stderr
    assert not (tmp_path / 'w.npz').exists()


def test_sensor_faults_below_or_at_zero_are_labelled(tmp_path):
    """A negative bias and a dead channel (gain 0) are faults: the windows from their onsets name them, and
    the severity is their value (signed), not the 0 of a healthy window. Both were labelled 'none'."""
    from truth_bags import write_truth_bag
    bag = write_truth_bag(tmp_path / 'neg', 4.0, faults=[('sensor.bearing_right.bias_m_s2', -5.0, 1.0, None),
                                                         ('sensor.bearing_left.gain', 0.0, 2.0, None)])
    w = bag_windows(bag, 1.0)
    params = list(w['fault_parameters'])
    bias, gain = params.index('sensor.bearing_right.bias_m_s2'), params.index('sensor.bearing_left.gain')
    assert list(w['fault_kind']) == ['none', 'bias', 'gain+bias', 'gain+bias']
    assert list(w['fault_location']) == ['', 'bearing_right', 'bearing_left+bearing_right',
                                         'bearing_left+bearing_right']
    assert list(w['severity'][:, bias]) == [0.0, -5.0, -5.0, -5.0]
    assert list(w['active_fraction'][:, bias]) == [0.0, 1.0, 1.0, 1.0]
    assert list(w['severity'][:, gain]) == [0.0] * 4 and list(w['active_fraction'][:, gain]) == [0.0, 0.0, 1.0, 1.0]
    w = bag_windows(bag, 0.8)          # [0.8, 1.6) straddles the bias onset at 1.0 s
    assert w['fault_kind'][1] == 'bias' and w['severity'][1, bias] == -5.0
    assert w['active_fraction'][1, bias] == pytest.approx(0.75)


def test_a_live_recording_window_before_the_onset_is_healthy(tmp_path):
    """A live node's origin comes from its realtime status: sim_time_s printed to the µs and read as a
    float of 1.8e9 s, here 210 ns before the first sample. Windows are cut from the samples' stamps, so the
    1 s window ending at the 2 s onset held 210 ns of the fault and was labelled outer_race
    (active_fraction 2.1e-7) without a faulty sample in it."""
    from truth_bags import write_truth_bag
    origin = 1797486216468276178
    bag = write_truth_bag(tmp_path / 'live', 4.0, faults=[(FAULT, 0.1, 2.0, None)], origin_ns=origin, live=True)
    w = bag_windows(bag, 1.0)
    j = list(w['fault_parameters']).index(FAULT)
    assert w['t_start_ns'][0] == origin
    assert list(w['fault_kind']) == ['none', 'none', 'outer_race', 'outer_race']
    assert list(w['active_fraction'][:, j]) == [0.0, 0.0, 1.0, 1.0]
    assert list(w['severity'][:, j]) == [0.0, 0.0, 0.1, 0.1]
