"""Determinism of recording and replay: the monitor fed by the replay of a recording reaches the same
band states, window by window, as it did live (issue 6). Real processes on ROS domain 76."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from ros_harness import RELIABLE_QOS, RosGraph

BANDS = ('gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x', 'gear_sidebands', 'bearing_outer_race', 'bearing_inner_race',
         'bearing_roller', 'bearing_cage', 'bearing_resonance', 'wheel_flat')
MONITOR = ['monitor', '--ros-args', '-p', 'demod_band:=resonance', '-p', 'points:=[bearing_left,wheel_left]']
LIVE_S = 16.0
PERSISTENCE_N = 5          # the monitor's default k-of-n persistence length, windows
UPDATE_PERIOD_S = 0.5      # its default update period
LONG_RECORD_S = 8.0        # its default long_record.windows × window_s: the history of the long-record test


def _decisions(collector):
    """{(point, window end s): {band: (detected, state)}} from collected DiagnosticArrays."""
    out = {}
    for msg in collector.messages:
        for st in msg.status:
            if not st.name.startswith('loco_vib_monitor: '):
                continue
            v = {kv.key: kv.value for kv in st.values}
            if 'window_end_s' not in v:
                continue
            key = (st.name.split(': ', 1)[1], round(float(v['window_end_s']), 3))
            out[key] = {b: (v.get(f'{b}.detected'), v.get(f'{b}.state')) for b in BANDS}
    return out


@pytest.mark.ros
def test_replayed_recording_gives_the_live_band_states(tmp_path):
    bag = str(tmp_path / 'live')
    with RosGraph(domain_id=76) as g:
        mon = g.start(MONITOR, name='monitor_live')
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=mon)
        live = g.subscribe('/diagnostics', DiagnosticArray, qos=RELIABLE_QOS)
        rec = g.start(['recorder', '--ros-args', '-p', f'output:={bag}', '-p',
                       'topics:=[/loco_vib/accel/bearing_left,/loco_vib/accel/wheel_left,/loco_vib/shaft_speeds]'],
                      name='recorder')
        g.wait_for_node('/loco_vib_recorder', timeout=30, process=rec)
        sim = g.start(['simulator', '--ros-args', '-p', 'reliable_streams:=true', '-p', 'seed:=4',
                       '-p', 'fault.bearing_left.outer_race_depth_mm:=0.05'], name='simulator')
        g.wait_for_topic('/loco_vib/accel/bearing_left', timeout=60, process=sim)
        g.wait_until(lambda: len(_decisions(live)) > 0, 60, 'first live monitor decision', process=mon)
        time.sleep(LIVE_S)                         # the live run itself: data time, not a graph wait
        sim.stop()
        time.sleep(1.0)                            # let the last blocks reach monitor and recorder
        assert rec.stop() == 0, rec.stderr
        mon.stop()
        live_dec = _decisions(live)
        live.destroy()

        mon2 = g.start(MONITOR, name='monitor_replay')
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=mon2)
        replayed = g.subscribe('/diagnostics', DiagnosticArray, qos=RELIABLE_QOS)
        rep = g.start(['replay', '--ros-args', '-p', f'bag:={bag}', '-p', 'wait_for_subscribers_s:=10.0'],
                      name='replay')
        g.wait_until(lambda: not rep.alive, 60, 'replay to finish', process=None)
        time.sleep(1.0)
        mon2.stop()
        replay_dec = _decisions(replayed)

    # A monitor's state depends on its last PERSISTENCE_N windows (k-of-n persistence), and those on the
    # long-record evidence of up to LONG_RECORD_S before them (beside the flagged outer race), while the
    # live monitor and the recorder may start with different blocks (DDS matching): compare the windows
    # after both monitors have that much history.
    common = []
    for point in ('bearing_left', 'wheel_left'):
        first = max(min(k[1] for k in d if k[0] == point) for d in (live_dec, replay_dec))
        start = first + LONG_RECORD_S + PERSISTENCE_N * UPDATE_PERIOD_S
        common += sorted(k for k in set(live_dec) & set(replay_dec) if k[0] == point and k[1] >= start - 1e-6)
    assert len(common) >= 8, (len(live_dec), len(replay_dec))
    differing = [(k, {b: (live_dec[k][b], replay_dec[k][b]) for b in BANDS if live_dec[k][b] != replay_dec[k][b]})
                 for k in common if live_dec[k] != replay_dec[k]]
    assert not differing, differing[:3]
    # the run is not trivially uniform: the injected spall is flagged on the left box
    assert any(live_dec[k]['bearing_outer_race'][1] in ('warn', 'alarm') for k in common if k[0] == 'bearing_left')
