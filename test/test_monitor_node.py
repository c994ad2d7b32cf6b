"""The monitor node end to end on a private ROS domain: synthetic blocks published by the test's
probe node (the loco_vib block layout), /diagnostics checked per point: the faulty bearing flagged
at its band, the healthy one OK, a malformed block counted with WARN and no crash, a stopped stream
STALE, spectra published. ROS domains 60-69 belong to the monitor's test files."""
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float32MultiArray

from loco_vib.monitor import BAND_NAMES
from loco_vib.monitor.synthetic import Fault, synthesize
from loco_vib.ros.messages import (accel_block_to_pointcloud2, diagnostic_level, diagnostic_values,
                                   shaft_state_to_jointstate)

pytestmark = pytest.mark.ros

import ros_harness  # noqa: E402  (the local ROS harness: a missing one fails)
FS = 20000.0
BLOCK = 1000
T0_NS = 1_765_000_000_000_000_000
POINTS = ['bearing_left', 'bearing_right', 'wheel_left', 'wheel_right']


@pytest.fixture(scope='module')
def run():
    with ros_harness.RosGraph(domain_id=63) as g:
        node = g.start(['monitor', '--ros-args', '-p', f'points:={POINTS!r}'.replace("'", ''),
                        '-p', 'stale_timeout_s:=2.0'])
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=node)
        diag = g.subscribe('/diagnostics', DiagnosticArray)
        spec = g.subscribe('/loco_vib/monitor/bearing_left/spectrum', Float32MultiArray)
        env = g.subscribe('/loco_vib/monitor/bearing_left/envelope_spectrum', Float32MultiArray)
        pubs = {p: g.node.create_publisher(PointCloud2, f'/loco_vib/accel/{p}', qos_profile_sensor_data)
                for p in POINTS}
        speed_pub = g.node.create_publisher(JointState, '/loco_vib/shaft_speeds', qos_profile_sensor_data)
        g.wait_until(lambda: all(g.node.count_subscribers(f'/loco_vib/accel/{p}') >= 1 for p in POINTS), 20,
                     'monitor subscriptions', process=node)
        faulty = synthesize(5.0, FS, 3200, faults=[Fault('outer_race', 0.3)], snr_db=-6, seed=31)
        healthy = synthesize(5.0, FS, 3200, seed=32)
        n_blocks = faulty.t.size // BLOCK
        t_start = time.monotonic()
        for k in range(n_blocks):
            sl = slice(k * BLOCK, (k + 1) * BLOCK)
            stamp = T0_NS + int(round(k * BLOCK / FS * 1e9))
            w_m = faulty.speeds['motor_shaft'][0]
            w_a = faulty.speeds['axle'][0]
            # the axle turns opposite to the pinion in the machine config: negative speed and angle
            speed_pub.publish(shaft_state_to_jointstate(stamp, ['motor_shaft', 'axle'],
                                                        [w_m * k * BLOCK / FS, -w_a * k * BLOCK / FS],
                                                        [w_m, -w_a], [0.0, 0.0]))
            pubs['bearing_left'].publish(accel_block_to_pointcloud2('bearing_left', stamp, FS, faulty.accel[sl]))
            pubs['bearing_right'].publish(accel_block_to_pointcloud2('bearing_right', stamp, FS, healthy.accel[sl]))
            if k < 30:
                msg = accel_block_to_pointcloud2('wheel_left', stamp, FS, healthy.accel[sl])
                if k == 25:
                    msg.point_step = 12                     # malformed: wrong layout
                pubs['wheel_left'].publish(msg)
            # pace at about real time (the node's stale detection runs on wall time)
            lag = (k + 1) * BLOCK / FS - (time.monotonic() - t_start)
            if lag > 0:
                time.sleep(lag)
        time.sleep(1.0)
        statuses_at_end = list(diag.messages)
        # wait for wheel_left to go STALE (stream stopped at block 30)
        g.wait_until(lambda: _last(diag.messages, 'wheel_left') is not None
                     and diagnostic_level(_last(diag.messages, 'wheel_left')) == 3, 10, 'wheel_left STALE',
                     process=node)
        yield {'graph': g, 'node': node, 'diag': list(diag.messages), 'at_end': statuses_at_end,
               'spec': list(spec.messages), 'env': list(env.messages)}


def _statuses(msgs, point):
    out = []
    for m in msgs:
        for s in m.status:
            if s.hardware_id == point:
                out.append(s)
    return out


def _last(msgs, point):
    s = _statuses(msgs, point)
    return s[-1] if s else None


def test_faulty_bearing_flagged_at_its_band(run):
    s = _last(run['at_end'], 'bearing_left')
    assert s.name == 'loco_vib_monitor: bearing_left'
    v = diagnostic_values(s)
    assert diagnostic_level(s) in (1, 2)
    assert 'bearing_outer_race' in s.message
    assert v['bearing_outer_race.detected'] == 'true'
    assert v['bearing_outer_race.state'] in ('warn', 'alarm')
    assert float(v['bearing_outer_race.freq_hz']) == pytest.approx(85.47, rel=0.02)
    assert float(v['speed_rpm']) == pytest.approx(3200, rel=1e-3)
    for key in ('speed_rpm', 'rms', 'peak', 'crest_factor', 'kurtosis'):
        assert key in v
    for b in BAND_NAMES:
        for f in ('freq_hz', 'level', 'snr_db', 'detected', 'state'):
            assert f'{b}.{f}' in v


def test_healthy_bearing_ok(run):
    s = _last(run['at_end'], 'bearing_right')
    v = diagnostic_values(s)
    assert diagnostic_level(s) == 0, s.message
    assert v['gear_mesh.detected'] == 'true' and v['gear_mesh.state'] == 'ok'
    assert all(v[f'{b}.state'] == 'ok' for b in BAND_NAMES)
    assert float(v['rms']) == pytest.approx(float(np.std(synthesize(1.0, FS, 3200, seed=32).accel[:, 2])), rel=0.2)


def test_malformed_block_warns_and_node_survives(run):
    states = _statuses(run['diag'], 'wheel_left')
    warned = [s for s in states if 'malformed' in s.message]
    assert warned and all(diagnostic_level(s) >= 1 for s in warned)
    assert diagnostic_values(states[-1]).get('malformed_blocks') == '1'
    assert run['node'].alive


def test_stopped_and_silent_streams_are_stale(run):
    assert diagnostic_level(_last(run['diag'], 'wheel_left')) == 3
    s = _last(run['diag'], 'wheel_right')
    assert diagnostic_level(s) == 3 and 'no data' in s.message


def test_spectra_published(run):
    assert run['spec'] and run['env']
    m = run['spec'][-1]
    assert [d.label for d in m.layout.dim] == ['freq_hz|amplitude', 'bin']
    n = m.layout.dim[1].size
    data = np.asarray(m.data)
    assert data.size == 2 * n
    freq, amp = data[:n], data[n:]
    assert freq[np.argmax(amp)] == pytest.approx(14 * 3200 / 60, abs=10)      # the mesh line dominates


def test_with_the_simulator_node():
    """Plumbing with the real simulator node (closed-form test double of the FE core, mesh tone of
    5.0·(1 + 0.1·i) m/s² at 23 × the motor rate on point i): the monitor reads its streams and speeds."""
    with ros_harness.RosGraph(domain_id=64) as g:
        sim = g.start(['simulator'], env={'LOCO_VIB_FAKE_SIM': '1'}, name='sim')
        mon = g.start(['monitor', '--ros-args', '-p', 'gear.pinion_teeth:=23', '-p', 'gear.gear_teeth:=107'],
                      name='mon')
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=mon)
        diag = g.subscribe('/diagnostics', DiagnosticArray)

        def all_reported():
            return all(_last(diag.messages, p) is not None and 'gear_mesh.level' in diagnostic_values(
                _last(diag.messages, p)) for p in POINTS)
        g.wait_until(all_reported, 40, 'monitor statuses for every point', process=mon)
        sim.check_alive()
        for i, p in enumerate(POINTS):
            s = _last(diag.messages, p)
            v = diagnostic_values(s)
            assert s.name == f'loco_vib_monitor: {p}'
            assert float(v['speed_rpm']) == pytest.approx(3200, rel=1e-3)
            assert float(v['gear_mesh.freq_hz']) == pytest.approx(23 * 3200 / 60, rel=1e-3)
            assert float(v['gear_mesh.level']) == pytest.approx(5.0 * (1 + 0.1 * i), rel=0.03)
            assert v['gear_mesh.state'] == 'ok'
        assert mon.alive


def test_a_point_the_machine_does_not_measure_is_refused():
    """points:=[nope] used to start a monitor that waited on a topic nobody publishes, with the
    catalogue of the axle's first bearing: it is refused at start-up, naming the config's points."""
    with ros_harness.RosGraph(domain_id=62) as g:
        r = g.run(['monitor', '--ros-args', '-p', 'points:=[bearing_left,nope]'], timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        'monitor: points: nope not a measurement point of the machine config (package default) '
        '(it has ' + ', '.join(POINTS) + ')']


def test_a_demod_band_past_the_nyquist_frequency_is_refused_not_cut():
    """demod_band:=9000,30000 on 20 kHz streams used to be cut at 10 kHz without a word. With
    sample_rate_hz set it is refused at start-up; with the rate taken from the stream, the node stays
    up and reports each point ERROR 'not monitored', naming the limit."""
    expected = ('demod_band: 9000-30000 Hz: the top must be <= the Nyquist frequency, 10000 Hz for a 20000 Hz '
                'stream')
    with ros_harness.RosGraph(domain_id=62) as g:
        r = g.run(['monitor', '--ros-args', '-p', 'demod_band:=9000,30000', '-p', 'sample_rate_hz:=20000.0'],
                  timeout=60)
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().splitlines() == [f'monitor: {expected}']
        sim = g.start(['simulator'], env={'LOCO_VIB_FAKE_SIM': '1'}, name='sim')
        mon = g.start(['monitor', '--ros-args', '-p', 'demod_band:=9000,30000'], name='mon')
        diag = g.subscribe('/diagnostics', DiagnosticArray)
        g.wait_until(lambda: all(_last(diag.messages, p) is not None and _last(diag.messages, p).message
                                 == f'not monitored: {expected}' for p in POINTS), 40,
                     'every point reported not monitored', process=mon)
        assert all(diagnostic_level(_last(diag.messages, p)) == 2 for p in POINTS)
        sim.check_alive()
        assert mon.alive and f'bearing_left: not monitored: {expected}' in mon.stderr
