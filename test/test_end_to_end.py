"""End to end on a real ROS graph (domain 77): the finite-element simulator node and the monitor node.

The monitor learns a healthy baseline, stays quiet on the healthy bearings, and flags the outer-race
band once a spall is injected through the simulator's parameter service (the `make demo` scenario)."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from ros_harness import RELIABLE_QOS, RosGraph

BASELINE_WINDOWS = 14      # 7 s of healthy data at 0.5 s updates, as in `make demo`


def _latest(collector, point):
    for msg in reversed(collector.messages):
        for st in msg.status:
            if st.name == f'loco_vib_monitor: {point}':
                v = {kv.key: kv.value for kv in st.values}
                if 'window_end_s' in v:
                    return st, v
    return None, {}


@pytest.mark.ros
def test_healthy_then_injected_outer_race_fault_through_the_nodes():
    with RosGraph(domain_id=77) as g:
        mon = g.start(['monitor', '--ros-args', '-p', 'demod_band:=resonance', '-p', f'baseline_windows:={BASELINE_WINDOWS}',
                       '-p', 'points:=[bearing_left,bearing_right]'], name='monitor')
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=mon)
        diag = g.subscribe('/diagnostics', DiagnosticArray, qos=RELIABLE_QOS)
        sim = g.start(['simulator', '--ros-args', '-p', 'seed:=2'], name='simulator')
        g.wait_for_node('/loco_vib_simulator', timeout=60, process=sim)
        # healthy: wait until the baseline is learnt and a few windows were judged against it
        g.wait_until(lambda: float(_latest(diag, 'bearing_left')[1].get('window_end_s', 0) or 0) > 0, 60,
                     'first monitor window', process=mon)
        t_first = float(_latest(diag, 'bearing_left')[1]['window_end_s'])
        g.wait_until(lambda: float(_latest(diag, 'bearing_left')[1].get('window_end_s', 0))
                     >= t_first + BASELINE_WINDOWS * 0.5 + 4.0, 60, 'healthy windows after the baseline', process=mon)
        # the band the fault will excite is quiet on the healthy baseline (other bearing bands can warn now
        # and then on simulator data: 2xBSF harmonics fall within the slip tolerance of axle orders)
        for point in ('bearing_left', 'bearing_right'):
            st, v = _latest(diag, point)
            assert v['bearing_outer_race.state'] == 'ok', (point, st.message)
        # inject the fault through the parameter service; the stream keeps going
        res = g.set_parameters('/loco_vib_simulator', {'fault.bearing_left.outer_race_depth_mm': 0.1})
        assert res[0].successful, res[0].reason
        t_fault = float(_latest(diag, 'bearing_left')[1]['window_end_s'])

        def flagged():
            st, v = _latest(diag, 'bearing_left')
            return float(v.get('window_end_s', 0)) > t_fault + 1.0 and v['bearing_outer_race.state'] == 'alarm'
        g.wait_until(flagged, 30, 'bearing_outer_race alarm on bearing_left', process=mon)
        st, v = _latest(diag, 'bearing_left')
        assert st.level == b'\x02' and 'bearing_outer_race' in st.message
        faults = [s for m in diag.messages for s in m.status if s.name == 'loco_vib_simulator: faults']
        assert 'bearing_left.outer_race_depth_mm=0.1' in faults[-1].message      # ground truth published
        sim.stop()
        mon.stop()
