"""Simulator node on a real ROS graph (separate processes) plus the message conversions it relies on.

The shared instance uses the real integrator when loco_vib.sim.integrator is importable, otherwise
(or with LOCO_VIB_TEST_FAKE_SIM=1) the closed-form double in test/fake_sim.py. The instances that
test only plumbing (namespaces, params files, CLI) and the fault-injection instance (divergence,
overload, reset) always use the double, which has hooks for these and a closed-form shaft angle.
ROS domains 80-89 belong to this file.
"""
import importlib.util
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import serialize_message

from loco_vib.ros import messages
from loco_vib.sim.settings import SETTING_SPECS

sys.path.insert(0, str(Path(__file__).parent))
from ros_harness import RELIABLE_QOS, SENSOR_QOS, RosGraph  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DOMAIN = 80
NODE = '/loco_vib_simulator'
FAULTY = '/faulty/loco_vib_simulator'
POINTS = ('bearing_left', 'bearing_right', 'wheel_left', 'wheel_right')
RPM_TO_RAD_S = 2 * math.pi / 60


def _real_sim_available():
    if os.environ.get('LOCO_VIB_TEST_FAKE_SIM') == '1':
        return False
    return importlib.util.find_spec('loco_vib.sim.integrator') is not None


USE_REAL = _real_sim_available()
SIM_ENV = {} if USE_REAL else {'LOCO_VIB_FAKE_SIM': '1'}   # the shared instance
FAKE_ENV = {'LOCO_VIB_FAKE_SIM': '1'}   # plumbing-only instances: the real core costs ~0.8 core each


def pinion_teeth():
    """z1 from the model config (real core) or from the double's closed form."""
    if not USE_REAL:
        spec = importlib.util.spec_from_file_location('fake_sim', Path(__file__).parent / 'fake_sim.py')
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod.PINION_TEETH
    cfg = yaml.safe_load((REPO / 'config' / 'crh_default.yaml').read_text())
    for shaft in cfg['shafts']:
        if shaft['name'] == 'motor_shaft':
            return next(c['teeth'] for c in shaft['components'] if c['type'] == 'gear')
    raise AssertionError('no pinion in config')


# --- message conversions (no ROS graph) ------------------------------------------------------
def test_pointcloud2_roundtrip_and_layout_checked_by_rosbags():
    from rosbags.typesys import Stores, get_typestore
    rng = np.random.default_rng(1)
    accel = rng.standard_normal((1000, 3)) * 30
    stamp = 1_765_000_000_123_456_789
    msg = messages.accel_block_to_pointcloud2('wheel_left', stamp, 20000.0, accel)
    # independent decoder: CDR bytes -> rosbags -> numpy structured dtype from the message's own fields
    ts = get_typestore(Stores.ROS2_JAZZY)
    dec = ts.deserialize_cdr(bytes(serialize_message(msg)), 'sensor_msgs/msg/PointCloud2')
    assert (dec.height, dec.width, dec.point_step, dec.row_step) == (1, 1000, 16, 16000)
    assert dec.is_bigendian is False and dec.is_dense is True and dec.header.frame_id == 'wheel_left'
    assert dec.header.stamp.sec * 10**9 + dec.header.stamp.nanosec == stamp
    assert [(f.name, f.offset, f.datatype, f.count) for f in dec.fields] == [
        ('t', 0, 7, 1), ('ax', 4, 7, 1), ('ay', 8, 7, 1), ('az', 12, 7, 1)]
    dtype = np.dtype({'names': [f.name for f in dec.fields], 'formats': ['<f4'] * 4,
                      'offsets': [f.offset for f in dec.fields], 'itemsize': dec.point_step})
    rec = np.frombuffer(dec.data.tobytes(), dtype=dtype)
    np.testing.assert_allclose(rec['t'], np.arange(1000) / 20000.0, rtol=1e-7, atol=0)
    np.testing.assert_allclose(np.stack([rec['ax'], rec['ay'], rec['az']], 1), accel, rtol=1e-6, atol=1e-5)
    # our decoder gives the same
    stamp2, t_rel, accel2 = messages.pointcloud2_to_accel(msg)
    assert stamp2 == stamp
    np.testing.assert_array_equal(t_rel, rec['t'].astype(float))
    np.testing.assert_array_equal(accel2, accel.astype(np.float32).astype(float))


@pytest.mark.parametrize('breakage, needle', [
    (lambda m: setattr(m, 'point_step', 12), 'point_step'),
    (lambda m: setattr(m, 'is_bigendian', True), 'is_bigendian'),
    (lambda m: setattr(m, 'fields', list(reversed(m.fields))), 'fields'),
    (lambda m: setattr(m, 'width', 999), 'row_step'),
    (lambda m: (setattr(m, 'height', 2)), 'height'),
    (lambda m: m.data.pop(), 'bytes'),
])
def test_pointcloud2_malformed_is_refused_naming_the_field(breakage, needle):
    msg = messages.accel_block_to_pointcloud2('bearing_left', 5, 20000.0, np.zeros((10, 3)))
    breakage(msg)
    with pytest.raises(ValueError, match=needle):
        messages.pointcloud2_to_accel(msg)


def test_jointstate_diagnostics_and_time_helpers():
    js = messages.shaft_state_to_jointstate(3_000_000_001, ['motor_shaft', 'axle'], [1.0, 2.0], [335.1, -74.5],
                                            [2000.0, -9000.0])
    assert list(js.name) == ['motor_shaft', 'axle'] and list(js.effort) == [2000.0, -9000.0]
    assert messages.jointstate_to_speeds(js) == (3_000_000_001, {'motor_shaft': 335.1, 'axle': -74.5})
    with pytest.raises(ValueError, match='speed'):
        messages.shaft_state_to_jointstate(0, ['a', 'b'], [0, 0], [1.0], [0, 0])
    st = messages.diagnostic_status('x: realtime', messages.WARN, 'slow', 'hw', {'rtf': 0.5, 'n': 3, 'ok': True})
    assert st.level == b'\x01' and messages.diagnostic_level(st) == 1
    assert messages.diagnostic_values(st) == {'rtf': '0.5', 'n': '3', 'ok': 'true'}
    arr = messages.diagnostic_array(10**9 + 7, [st])
    assert (arr.header.stamp.sec, arr.header.stamp.nanosec) == (1, 7)
    big = 2**62 + 123
    assert messages.ns_from_time(messages.time_from_ns(big)) == big


def test_param_value_parsing_like_ros2_param():
    from rcl_interfaces.msg import ParameterType
    from loco_vib.ros.param_client import coerce_to_type, parse_value
    assert parse_value('3000') == 3000 and isinstance(parse_value('3000'), int)
    assert parse_value('2.5') == 2.5 and parse_value('true') is True and parse_value('german_low') == 'german_low'
    assert parse_value('[1, 2]') == [1, 2] and parse_value('a: b: c') == 'a: b: c'
    assert coerce_to_type(3000, ParameterType.PARAMETER_DOUBLE) == 3000.0
    assert coerce_to_type(True, ParameterType.PARAMETER_DOUBLE) is True   # bools are not numbers here


# --- ROS graph -------------------------------------------------------------------------------
def stamps_of(msgs):
    return np.array([messages.ns_from_time(m.header.stamp) for m in msgs], dtype=np.int64)


def assert_contiguous(msgs, block_ns):
    s = stamps_of(msgs)
    gaps = np.diff(s)
    bad = np.flatnonzero(gaps != block_ns)
    assert bad.size == 0, f'non-contiguous stamps at {bad[:5]}: gaps {gaps[bad[:5]]} ns, expected {block_ns}'


@pytest.fixture(scope='module')
def graph():
    with RosGraph(DOMAIN) as g:
        yield g


@pytest.fixture(scope='module')
def sim(graph):
    """The shared instance (reliable streams, /clock) plus collectors created before it starts."""
    proc = graph.start(['simulator', '--ros-args', '-p', 'publish_clock:=true', '-p', 'reliable_streams:=true',
                        '-p', 'seed:=7'], env=SIM_ENV, name='sim_shared')
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState, PointCloud2
    cols = {p: graph.subscribe(f'/loco_vib/accel/{p}', PointCloud2, RELIABLE_QOS) for p in POINTS}
    cols['speeds'] = graph.subscribe('/loco_vib/shaft_speeds', JointState, RELIABLE_QOS)
    cols['clock'] = graph.subscribe('/clock', Clock, RELIABLE_QOS)
    graph.wait_for_topic('/loco_vib/accel/bearing_left', timeout=120, process=proc)
    cols['proc'] = proc
    yield cols
    assert proc.stop() == 0, proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr


@pytest.fixture(scope='module')
def faulty(graph):
    """Always the double: diverges at its 3rd block, then is too slow for real time (80 ms per 50 ms block)."""
    from diagnostic_msgs.msg import DiagnosticArray
    diag = graph.subscribe('/diagnostics', DiagnosticArray, RELIABLE_QOS)
    from sensor_msgs.msg import PointCloud2
    proc = graph.start(['simulator', '--ros-args', '-r', '__ns:=/faulty', '-p', 'reliable_streams:=true'],
                       env={'LOCO_VIB_FAKE_SIM': '1', 'LOCO_VIB_FAKE_DIVERGE_AT_BLOCK': '2',
                            'LOCO_VIB_FAKE_BLOCK_COST_S': '0.08'}, name='sim_faulty')
    from sensor_msgs.msg import JointState
    accel = graph.subscribe('/faulty/loco_vib/accel/bearing_left', PointCloud2, RELIABLE_QOS)
    speeds = graph.subscribe('/faulty/loco_vib/shaft_speeds', JointState, RELIABLE_QOS)
    yield {'proc': proc, 'diag': diag, 'accel': accel, 'speeds': speeds}
    assert proc.stop() == 0, proc.stderr


def block_ns_of(graph, node=NODE):
    p = graph.get_parameters(node, ['sample_rate_hz', 'block_size'])
    return p['sample_rate_hz'], p['block_size'], round(p['block_size'] * 1e9 / p['sample_rate_hz'])


def test_stream_sample_count_per_second_and_contiguity(graph, sim, faulty):
    fs, n, block_ns = block_ns_of(graph)
    assert (fs, n) == (20000.0, 1000)
    msgs = sim['bearing_left'].wait_for(25, timeout=90, process=sim['proc'])
    assert_contiguous(msgs, block_ns)
    decoded = [messages.pointcloud2_to_accel(m) for m in msgs]
    assert all(len(t) == n for _, t, _ in decoded)
    # absolute sample times, in ns: stamp + t (t is float32 seconds; rounding to 1 µs is exact here)
    t_abs = np.concatenate([s + np.round(t * 1e6).astype(np.int64) * 1000 for s, t, _ in decoded])
    s0 = t_abs[0]
    assert t_abs[-1] >= s0 + 10**9
    assert np.count_nonzero((t_abs >= s0) & (t_abs < s0 + 10**9)) == 20000
    assert np.all(np.diff(t_abs) == 50_000)
    # simulation time starts from the node clock (wall time here), not from zero
    assert abs(s0 / 1e9 - time.time()) < 120
    # every point carries the same block stamps
    for p in POINTS[1:]:
        other = sim[p].wait_for(len(msgs), timeout=10)
        common = set(stamps_of(other)) & set(stamps_of(msgs))
        assert len(common) >= len(msgs) - 2
        assert all(m.header.frame_id == p for m in other)


def test_stream_qos_reliable_when_switched(graph, sim):
    infos = graph.node.get_publishers_info_by_topic('/loco_vib/accel/bearing_left')
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.RELIABLE]


def test_clock_monotonic_and_at_block_ends(graph, sim):
    _, _, block_ns = block_ns_of(graph)
    clocks = sim['clock'].wait_for(20, timeout=20, process=sim['proc'])
    c = np.array([messages.ns_from_time(m.clock) for m in clocks], dtype=np.int64)
    assert np.all(np.diff(c) > 0)
    assert np.all(np.diff(c[1:]) == block_ns)   # first may be the transient-local sample
    block_ends = set((stamps_of(sim['bearing_left'].messages) + block_ns).tolist())
    assert set(c[1:10].tolist()) <= block_ends


def _wait_speed(graph, sim, rpm, timeout=20):
    target = rpm * RPM_TO_RAD_S

    def reached():
        msgs = sim['speeds'].messages[-3:]
        return bool(msgs) and all(abs(messages.jointstate_to_speeds(m)[1]['motor_shaft'] - target) < 1e-3 * target
                                  for m in msgs) and msgs[-1]
    return graph.wait_until(reached, timeout, f'motor speed {rpm} rpm', sim['proc'])


def _spectrum_after(col, after_stamp, fs, blocks=8, timeout=60, proc=None):
    """|FFT| (Hann) of the vertical acceleration of ``blocks`` blocks stamped after ``after_stamp``."""
    def later():
        msgs = [m for m in col.messages if messages.ns_from_time(m.header.stamp) > after_stamp]
        return msgs[:blocks] if len(msgs) >= blocks else None
    msgs = col._graph.wait_until(later, timeout, f'{blocks} accel blocks after the speed change', proc)
    az = np.concatenate([messages.pointcloud2_to_accel(m)[2][:, 2] for m in msgs])
    az = (az - az.mean()) * np.hanning(az.size)
    return np.fft.rfftfreq(az.size, 1 / fs), np.abs(np.fft.rfft(az))


def _harmonic_share(freqs, spec, f_mesh, harmonics=4, bins=2):
    """Sum of |FFT| within ±bins of h*f_mesh, h = 1..harmonics."""
    df = freqs[1]
    return sum(spec[np.abs(freqs - h * f_mesh) <= bins * df].sum() for h in range(1, harmonics + 1))


def _assert_mesh_dominates(freqs, spec, f_now, f_other):
    """The largest line in 100 Hz-3 kHz is a gear-mesh harmonic of the current speed, and the current
    mesh harmonics carry several times the amplitude of the other speed's."""
    df = freqs[1]
    band = (freqs > 100) & (freqs < 3000)
    peak = freqs[band][np.argmax(spec[band])]
    h = round(peak / f_now)
    assert 1 <= h <= 4 and abs(peak - h * f_now) <= 2 * df, f'peak {peak} Hz is no harmonic of {f_now:.1f} Hz'
    assert _harmonic_share(freqs, spec, f_now) > 3 * _harmonic_share(freqs, spec, f_other)


def test_speed_change_through_parameter_service_moves_gear_mesh_peak(graph, sim):
    fs, _, _ = block_ns_of(graph)
    z1 = pinion_teeth()
    f_3200, f_2000 = z1 * 3200 / 60, z1 * 2000 / 60   # gear-mesh frequency z1 * n / 60, Hz
    col = sim['bearing_left']
    start = _wait_speed(graph, sim, 3200.0)
    freqs, spec = _spectrum_after(col, messages.ns_from_time(start.header.stamp), fs, proc=sim['proc'])
    _assert_mesh_dominates(freqs, spec, f_3200, f_2000)
    try:
        res = graph.set_parameters(NODE, {'speed_ramp_rpm_per_s': 20000.0, 'speed_rpm': 2000.0})
        assert all(r.successful for r in res), [r.reason for r in res]
        reached = _wait_speed(graph, sim, 2000.0, timeout=60)
        freqs, spec = _spectrum_after(col, messages.ns_from_time(reached.header.stamp), fs, proc=sim['proc'])
        _assert_mesh_dominates(freqs, spec, f_2000, f_3200)
        assert graph.get_parameters(NODE, ['speed_rpm']) == {'speed_rpm': 2000.0}
    finally:
        graph.set_parameters(NODE, {'speed_rpm': 3200.0})   # later tests only read the parameter


def test_refused_values_name_the_limit_and_keep_the_stream_intact(graph, sim):
    _, _, block_ns = block_ns_of(graph)
    col = sim['wheel_right']
    before = col.count
    res = graph.set_parameters(NODE, {'speed_rpm': 5000.0})
    assert not res[0].successful and '4500' in res[0].reason
    res = graph.set_parameters(NODE, {'excitation.track_irregularity': 'bumpy'})
    assert not res[0].successful and 'none|german_low|german_high' in res[0].reason
    res = graph.set_parameters(NODE, {'fault.gear.tooth_crack_loss': 0.95})
    assert not res[0].successful and '0.9' in res[0].reason
    res = graph.set_parameters(NODE, {'torque_nm': 'a lot'})
    assert not res[0].successful and 'type' in res[0].reason.lower()
    res = graph.set_parameters(NODE, {'sample_rate_hz': 10000.0})
    assert not res[0].successful and 'read-only' in res[0].reason
    values = graph.get_parameters(NODE, ['speed_rpm', 'excitation.track_irregularity', 'sample_rate_hz'])
    assert values == {'speed_rpm': 3200.0, 'excitation.track_irregularity': 'none', 'sample_rate_hz': 20000.0}
    msgs = col.wait_for(before + 10, timeout=20, process=sim['proc'])
    assert_contiguous(msgs, block_ns)


def test_pause_and_resume_keep_stamps_contiguous(graph, sim):
    from std_srvs.srv import SetBool
    _, _, block_ns = block_ns_of(graph)
    col = sim['bearing_right']
    col.wait_for(col.count + 2, timeout=10)
    r = graph.call(NODE + '/pause', SetBool, SetBool.Request(data=True))
    assert r.success and r.message == 'paused'
    at_pause = col.count
    time.sleep(1.0)  # the stimulus: one second of wall time in which a running node sends 20 blocks
    during = col.count - at_pause
    assert during <= 2, f'{during} blocks arrived while paused (a running node sends 20 per second)'
    r = graph.call(NODE + '/pause', SetBool, SetBool.Request(data=False))
    assert r.success and r.message == 'resumed'
    msgs = col.wait_for(col.count + 5, timeout=10, process=sim['proc'])
    assert_contiguous(msgs, block_ns)


def test_reset_returns_to_the_static_state_and_keeps_stamps(graph, faulty):
    """On the double, whose reset() restarts the shaft angles at 0 (the real core keeps them running)."""
    from std_srvs.srv import Trigger
    _, _, block_ns = block_ns_of(graph, FAULTY)
    speeds = faulty['speeds']
    graph.wait_until(lambda: speeds.messages and speeds.messages[-1].position[0] > 50.0, 30,
                     'motor shaft turned 50 rad', faulty['proc'])
    speeds.wait_for(speeds.count + 2, timeout=10)
    n_before = speeds.count
    angle_before = speeds.messages[-1].position[0]
    assert angle_before > 50.0   # rad: the motor shaft has turned a lot since start-up
    r = graph.call(FAULTY + '/reset', Trigger, Trigger.Request())
    assert r.success

    def restarted():
        for m in speeds.messages[n_before:]:
            if m.position[0] < 1.0:
                return m
        return None
    m = graph.wait_until(restarted, 10, 'shaft angle back to the static state', faulty['proc'])
    assert messages.jointstate_to_speeds(m)[1]['motor_shaft'] == pytest.approx(3200 * RPM_TO_RAD_S, rel=1e-3)
    assert_contiguous(speeds.wait_for(speeds.count + 2, timeout=10), block_ns)


def test_two_namespaced_instances_params_file_and_param_cli(graph, sim, tmp_path):
    from sensor_msgs.msg import JointState
    params = tmp_path / 'axle2.yaml'
    params.write_text('/axle2/loco_vib_simulator:\n  ros__parameters:\n    speed_rpm: 2500.0\n'
                      '    torque_nm: 1234.0\n    excitation:\n      track_irregularity: german_low\n')
    a1 = graph.start(['simulator', '--ros-args', '-r', '__ns:=/axle1', '--params-file',
                      str(REPO / 'config' / 'simulator.yaml'), '-p', 'speed_rpm:=1500.0'], env=FAKE_ENV, name='axle1')
    a2 = graph.start(['python', '-m', 'loco_vib.cli', 'sim', '--ros-args', '-r', '__ns:=/axle2', '--params-file',
                      str(params)], env=FAKE_ENV, name='axle2')
    s1 = graph.subscribe('/axle1/loco_vib/shaft_speeds', JointState, SENSOR_QOS)
    s2 = graph.subscribe('/axle2/loco_vib/shaft_speeds', JointState, SENSOR_QOS)
    try:
        for ns, proc in (('/axle1', a1), ('/axle2', a2)):
            graph.wait_for_node(f'{ns}/loco_vib_simulator', timeout=60, process=proc)
            for p in POINTS:
                graph.wait_for_topic(f'{ns}/loco_vib/accel/{p}', timeout=20, process=proc)
        # default stream QoS is sensor data (best effort)
        infos = graph.node.get_publishers_info_by_topic('/axle1/loco_vib/accel/wheel_left')
        assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT]
        # config/simulator.yaml holds exactly the settings table's defaults
        got = graph.get_parameters('/axle1/loco_vib_simulator', [s.name for s in SETTING_SPECS])
        expected = {s.name: s.default for s in SETTING_SPECS}
        expected['speed_rpm'] = 1500.0   # -p after the file wins
        assert got == expected
        got2 = graph.get_parameters('/axle2/loco_vib_simulator',
                                    ['speed_rpm', 'torque_nm', 'excitation.track_irregularity', 'speed_ramp_rpm_per_s'])
        assert got2 == {'speed_rpm': 2500.0, 'torque_nm': 1234.0, 'excitation.track_irregularity': 'german_low',
                        'speed_ramp_rpm_per_s': 500.0}
        m1, m2 = s1.wait_for(2, timeout=20, process=a1)[-1], s2.wait_for(2, timeout=20, process=a2)[-1]
        assert messages.jointstate_to_speeds(m1)[1]['motor_shaft'] == pytest.approx(1500 * RPM_TO_RAD_S, rel=1e-3)
        assert messages.jointstate_to_speeds(m2)[1]['motor_shaft'] == pytest.approx(2500 * RPM_TO_RAD_S, rel=1e-3)
        assert list(m2.effort)[0] == pytest.approx(1234.0)
        # the shared instance was not touched
        assert graph.get_parameters(NODE, ['speed_rpm']) == {'speed_rpm': 3200.0}
        # loco-vib param: int typed for a double is accepted, refusals exit non-zero with the reason
        r = graph.run(['loco-vib', 'param', 'set', '/axle1/loco_vib_simulator', 'speed_rpm', '1800'])
        assert r.returncode == 0, r.stderr
        r = graph.run(['loco-vib', 'param', 'get', '/axle1/loco_vib_simulator', 'speed_rpm'])
        assert (r.returncode, r.stdout.strip()) == (0, '1800.0'), r.stderr
        r = graph.run(['loco-vib', 'param', 'set', '/axle1/loco_vib_simulator', 'speed_rpm', '4600'])
        assert r.returncode == 1 and '4500' in r.stderr and 'Traceback' not in r.stderr
        r = graph.run(['loco-vib', 'param', 'describe', '/axle1/loco_vib_simulator', 'fault.gear.tooth_crack_loss'])
        assert r.returncode == 0 and 'Range: 0 to 0.9' in r.stdout and 'double' in r.stdout
        # loco-vib diag: the statuses of one namespaced instance, told apart by the hardware id
        r = graph.run(['loco-vib', 'diag', '--name', '/axle1/', '--count', '2', '--timeout', '20'], timeout=60)
        lines = r.stdout.strip().splitlines()
        assert r.returncode == 0 and len(lines) == 2, r.stderr
        assert all(line.endswith('[/axle1/loco_vib_simulator]') for line in lines), lines
        assert {line.split(': ')[1] for line in lines} <= {'realtime', 'faults'}
        assert any(line.startswith('OK    loco_vib_simulator: realtime') and 'achieved_real_time_factor=' in line
                   for line in lines) or any('faults: no faults' in line for line in lines), lines
    finally:
        assert a1.stop() == 0, a1.stderr
        assert a2.stop() == 0, a2.stderr


def test_diag_without_any_node_says_so_in_one_line(graph):
    r = graph.run(['loco-vib', 'diag', '--timeout', '1'], env={'ROS_DOMAIN_ID': '98'}, timeout=60)
    assert r.returncode == 2 and 'no /diagnostics within 1 s' in r.stderr and 'ROS_DOMAIN_ID=98' in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr


@pytest.mark.parametrize('override, needle', [('speed_rpm:=9000.0', '4500'),
                                              ('excitation.track_irregularity:=bumpy', 'german_low'),
                                              ('speed_rpm:=fast', 'DOUBLE')])
def test_refused_startup_override_is_one_line_error(graph, override, needle):
    r = graph.run(['simulator', '--ros-args', '-p', override], env={'LOCO_VIB_FAKE_SIM': '1'}, timeout=60)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr


def _realtime_statuses(diag, hardware_id):
    out = []
    for arr in list(diag.messages):
        for st in arr.status:
            if st.hardware_id == hardware_id and st.name.endswith(': realtime'):
                out.append(st)
    return out


def test_divergence_resets_reports_error_and_keeps_running(graph, faulty):
    def error_seen():
        return [s for s in _realtime_statuses(faulty['diag'], FAULTY) if messages.diagnostic_level(s) == 2]
    err = graph.wait_until(error_seen, 20, 'ERROR diagnostic', faulty['proc'])[0]
    assert 'diverged' in err.message and messages.diagnostic_values(err)['divergences'] == '1'
    _, _, block_ns = block_ns_of(graph, FAULTY)
    msgs = faulty['accel'].wait_for(6, timeout=20, process=faulty['proc'])
    assert_contiguous(msgs, block_ns)


def test_falling_behind_slows_sim_time_and_warns(graph, faulty):
    def warn_seen():
        return [s for s in _realtime_statuses(faulty['diag'], FAULTY) if messages.diagnostic_level(s) == 1]
    warn = graph.wait_until(warn_seen, 30, 'WARN diagnostic', faulty['proc'])[-1]
    v = messages.diagnostic_values(warn)
    # 80 ms of computation per 50 ms block: at most 50/80 of real time, never skipped samples
    assert float(v['achieved_real_time_factor']) < 0.7
    assert int(v['overruns']) > 0 and 'cannot keep' in warn.message
    _, _, block_ns = block_ns_of(graph, FAULTY)
    assert_contiguous(faulty['accel'].messages, block_ns)
