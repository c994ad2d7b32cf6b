"""`loco-vib score` on a verdicts bag recorded from a live replay (replay -> monitor -> recorder, real
processes on ROS domain 90): it scores the same as `--reference` on the same truth bag, detection by
detection within one update period of the monitor."""
import json
import time
from pathlib import Path

import pytest

from loco_vib.cli import main as cli_main
from ros_harness import RosGraph

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = str(ROOT / 'bags' / 'sample')      # 4 s, outer race 0.1 mm on bearing_left from 2.0 s
UPDATE_PERIOD_S = 0.5                       # the monitor's default, and the reference core's


def _score(argv, capsys):
    code = cli_main(['score', *argv, '--json'])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


@pytest.mark.ros
def test_live_replay_verdicts_score_as_the_reference(tmp_path, capsys):
    healthy = tmp_path / 'healthy'
    assert cli_main(['simulate', '--duration', '5', '--seed', '11', '--quiet', '--out', str(healthy)]) == 0
    baseline = tmp_path / 'baseline.json'
    assert cli_main(['analyze', str(healthy), '--demod-band', 'resonance', '--save-baseline', str(baseline)]) == 0
    capsys.readouterr()
    verdicts = tmp_path / 'verdicts'
    with RosGraph(domain_id=90) as g:
        mon = g.start(['monitor', '--ros-args', '-p', 'demod_band:=resonance', '-p', f'baseline_file:={baseline}'],
                      name='monitor')
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=mon)
        rec = g.start(['recorder', '--ros-args', '-p', f'output:={verdicts}', '-p', 'discovery_period_s:=0.1',
                       '-p', 'topics:=[/diagnostics,/loco_vib/accel/bearing_left]'], name='recorder')
        g.wait_for_node('/loco_vib_recorder', timeout=30, process=rec)
        from rosgraph_msgs.msg import Clock
        clock = g.subscribe('/clock', Clock)     # the one played topic nobody else takes: the wait ends at discovery
        rep = g.start(['replay', '--ros-args', '-p', f'bag:={SAMPLE}', '-p', 'wait_for_subscribers_s:=10.0'],
                      name='replay')
        g.wait_until(lambda: not rep.alive, 60, 'replay to finish')
        # the monitor publishes once a window is complete: let the last ones reach the recorder
        time.sleep(2.0)
        mon.stop()
        assert rec.stop() == 0, rec.stderr
        assert 'starting without subscribers' not in rep.stderr, rep.stderr
        clock.destroy()
    live = _score([SAMPLE, '--verdicts', str(verdicts)], capsys)
    ref = _score([SAMPLE, '--reference', '--baseline', str(baseline)], capsys)
    assert 'replayed messages' in live['verdicts']['alignment']
    assert live['verdicts']['points'] == ref['verdicts']['points'] == ['bearing_left', 'bearing_right', 'wheel_left',
                                                                       'wheel_right']
    key = lambda r: (r['point'], r['fault'])  # noqa: E731
    ref_rows = {key(r): r for r in ref['detections']}
    assert len(live['detections']) == len(ref_rows) == 4
    for r in live['detections']:
        q = ref_rows[key(r)]
        for level in ('warn', 'alarm'):
            assert r[level]['detected'] == q[level]['detected'], (key(r), level, r[level], q[level])
            if q[level]['detected']:
                print(f'{key(r)} {level}: live {r[level]["delay_s"]:.3f} s, reference {q[level]["delay_s"]:.3f} s')
                assert abs(r[level]['delay_s'] - q[level]['delay_s']) <= UPDATE_PERIOD_S, (key(r), level)
                assert r[level]['severity_at_detection'] == q[level]['severity_at_detection']
    assert ref_rows[('bearing_left', 'outer_race')]['alarm']['detected']
    ref_fa = {key(r): r for r in ref['false_alarms']}
    for r in live['false_alarms']:
        q = ref_fa[key(r)]
        assert r['count'] == q['count'], key(r)
        assert abs(r['wrong_state_s'] - q['wrong_state_s']) <= UPDATE_PERIOD_S * max(1, q['count']), key(r)
