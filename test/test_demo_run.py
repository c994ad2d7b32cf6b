"""`loco-vib demo` end to end, as `make demo` runs it: its schedule is simulation time, not wall time.

The demo used to inject the fault --fault-at seconds of wall time after the simulator's parameter
service came up. On a fresh clone the simulator then still compiles its kernel, so the fault landed
inside the monitor's baseline, which learnt the spall as healthy and never flagged it. The bag's
ground truth (the simulator's own onset time, counted from its first sample) is the independent
record of when the fault really started."""
import re

from ros_harness import RosGraph

from loco_vib.score.truth import read_truth

FAULT_AT_S, DURATION_S = 5.0, 9.0


def _injection_time(stdout):
    lines = [ln for ln in stdout.splitlines() if '>>> set fault.bearing_left.outer_race_depth_mm = 0.1' in ln]
    assert len(lines) == 1, stdout
    assert lines[0].endswith('accepted'), lines[0]
    return float(re.match(r't=\s*([0-9.]+)s', lines[0]).group(1))


def test_the_fault_starts_at_its_simulation_time_after_the_baseline(tmp_path):
    out = tmp_path / 'bags' / 'demo'
    with RosGraph(domain_id=68) as g:
        demo = g.start(['loco-vib', 'demo', '--duration', str(DURATION_S), '--fault-at', str(FAULT_AT_S),
                        '--out', str(out), '--domain-id', str(g.domain_id)], name='demo')
        try:
            code = demo.popen.wait(timeout=300)
        finally:
            demo.stop()
        stdout, stderr = demo.stdout, demo.stderr      # the harness removes its log directory on exit
    assert code == 0, stdout + stderr
    assert '(t: simulation time)' in stdout.splitlines()[0]
    t_printed = _injection_time(stdout)
    assert FAULT_AT_S <= t_printed < FAULT_AT_S + 1.0
    # before the fault every point had its baseline and reported OK
    before = stdout.split('>>> set')[0]
    assert re.search(r'bearing_left:OK .*wheel_right:OK ', before), before

    (episode,) = read_truth(out).episodes_of('outer_race')
    assert episode.location == 'bearing_left'
    assert FAULT_AT_S <= episode.onset_s < FAULT_AT_S + 1.0, episode.onset_s
    assert abs(episode.onset_s - t_printed) < 0.6

    final = stdout.split('final monitor states:')[1]
    left = next(ln for ln in final.splitlines() if ln.strip().startswith('bearing_left'))
    assert 'bearing_outer_race alarm' in left, final
