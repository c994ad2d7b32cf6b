"""Sensor faults injected live through the simulator's parameter service (the closed-form double
behind the real sensor chain), seen by a subscriber, by the ground truth and by the monitor node's
sensor check on the right point only. ROS domain 67."""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from ros_harness import RELIABLE_QOS, SENSOR_QOS, RosGraph  # noqa: E402

from loco_vib.ros.messages import diagnostic_level, diagnostic_values  # noqa: E402

FAKE_ENV = {'LOCO_VIB_FAKE_SIM': '1'}
POINTS = ('bearing_left', 'bearing_right', 'wheel_left', 'wheel_right')
SIM = '/loco_vib_simulator'


def _latest(diag_msgs, name):
    for m in reversed(diag_msgs):
        for s in m.status:
            if s.name == name:
                return s
    return None


def test_live_sensor_faults_reach_topics_ground_truth_and_the_monitor():
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2
    with RosGraph(domain_id=67) as g:
        sim = g.start(['simulator', '--ros-args', '-p', 'seed:=4'], env=FAKE_ENV, name='sim')
        mon = g.start(['monitor', '--ros-args', '-p', 'stale_timeout_s:=30.0', '-p', 'publish_spectra:=false'],
                      name='mon')
        accel = {p: g.subscribe(f'/loco_vib/accel/{p}', PointCloud2, SENSOR_QOS) for p in POINTS}
        diag = g.subscribe('/diagnostics', DiagnosticArray, RELIABLE_QOS)
        try:
            g.wait_for_topic('/loco_vib/accel/wheel_left', timeout=60, process=sim)
            g.wait_for_node('/loco_vib_monitor', timeout=60, process=mon)
            accel['wheel_left'].wait_for(5, timeout=30, process=sim)
            g.wait_until(lambda: all(g.node.count_subscribers(f'/loco_vib/accel/{p}') >= 2 for p in POINTS), 30,
                         'monitor subscriptions', process=mon)
            # a bad value is refused with the limit, a good one accepted; the stream goes on
            res = g.set_parameters(SIM, {'sensor.bearing_left.gain': -1.0})
            assert not res[0].successful and 'sensor.bearing_left.gain' in res[0].reason and '0' in res[0].reason
            r = g.run(['loco-vib', 'param', 'set', SIM, 'sensor.bearing_left.gain', '-1'])
            assert r.returncode == 1 and 'Max: 10.0' in r.stderr and 'Traceback' not in r.stderr, r.stderr
            res = g.set_parameters(SIM, {'sensor.wheel_left.dropout': True,
                                         'sensor.bearing_right.spike_rate_hz': 30.0,
                                         'sensor.bearing_right.spike_amplitude_m_s2': 100.0})
            assert all(r.successful for r in res), [r.reason for r in res]
            time.sleep(1.0)                           # blocks computed before the change drain
            before = {p: accel[p].count for p in POINTS}
            time.sleep(3.0)
            grown = {p: accel[p].count - before[p] for p in POINTS}
            assert grown['wheel_left'] == 0, grown
            assert all(grown[p] >= 20 for p in POINTS if p != 'wheel_left'), grown
            truth = _latest(diag.messages, 'loco_vib_simulator: faults')
            assert 'sensor.wheel_left.dropout=True' in truth.message
            assert 'sensor.bearing_right.spike_rate_hz=30 Hz' in truth.message
            values = diagnostic_values(truth)
            assert values['sensor.wheel_left.dropout'] == 'True' or values['sensor.wheel_left.dropout'] == 'true'
            assert 'sensor.bearing_right.spike_rate_hz.onset_s' in values

            def monitor_says():
                out = {}
                for p in POINTS:
                    s = _latest(diag.messages, f'loco_vib_monitor: {p}')
                    if s is not None:
                        out[p] = (diagnostic_level(s), diagnostic_values(s).get('sensor.fault'), s.message)
                return out
            g.wait_until(lambda: monitor_says().get('bearing_right', (0, ''))[1] == 'spikes'
                         and monitor_says().get('wheel_left', (0, ''))[1] == 'dropout', 30,
                         'the monitor names the sensor faults', process=mon)
            seen = monitor_says()
            # level: at least the sensor's warn (the double's signal is no model of a real bearing, so its
            # band states are not under test here)
            assert seen['bearing_right'][0] >= 1, seen
            assert 'sensor warn: spikes' in seen['bearing_right'][2] and 'bands withheld' in seen['bearing_right'][2], seen
            # ERROR from the sensor check (silence against the other points), or STALE if the monitor
            # never saw the point before it went silent; both say dropout
            assert seen['wheel_left'][0] in (2, 3), seen
            assert seen['bearing_left'][1] == 'none' and seen['wheel_right'][1] == 'none', seen
        finally:
            assert mon.stop() == 0, mon.stderr
            assert sim.stop() == 0, sim.stderr
