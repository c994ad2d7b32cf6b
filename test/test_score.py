"""`loco-vib score`: ground truth read from the simulator's faults statuses, verdicts through a mapping
file, detections and false alarms. Expected numbers are worked out by hand from the bags the tests
write (stamps, onsets, the states' switching times), not captured from the scorer."""
import json
import os
from pathlib import Path

import pytest

from loco_vib.bag import BagWriter
from loco_vib.topics import cdr
from loco_vib.cli import main as cli_main
from cli_process import run_cli

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = str(ROOT / 'bags' / 'sample')          # 4 s, outer race 0.1 mm on bearing_left from 2.0 s
ORIGIN_NS = 1_700_000_000_000_000_000          # its --start-time-ns
S = 1_000_000_000
POINTS = ('bearing_left', 'bearing_right')


def _write_statuses(path, arrays):
    """A bag with one /diagnostics topic; arrays: [(log_ns, stamp_ns, [status dicts])]."""
    with BagWriter(path) as bag:
        bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        for log_ns, stamp_ns, statuses in arrays:
            bag.write('/diagnostics', cdr.encode_diagnostic_array(stamp_ns, statuses), log_ns, log_ns)
    return str(path)


def _pipeline_arrays(state_of_t, name='my_pipe: {point}', key='bpfo.state', t0=0.5, t1=4.0, period=0.5,
                     shift_ns=0):
    """Statuses of a made-up pipeline every `period` s of the sample bag's time (+ shift_ns on the clock)."""
    out = []
    n = int(round((t1 - t0) / period)) + 1
    for i in range(n):
        t = t0 + i * period
        ns = ORIGIN_NS + int(round(t * S)) + shift_ns
        sts = [{'level': 0, 'name': name.format(point=p), 'hardware_id': p, 'values': {key: state_of_t(t)}}
               for p in POINTS]
        out.append((ns, ns, sts))
    return out


def _score(argv, capsys):
    code = cli_main(['score', *argv, '--json'])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def _row(rows, point, fault):
    (r,) = [r for r in rows if r['point'] == point and r['fault'] == fault]
    return r


MAPPING = """status_name: "my_pipe: {point}"
faults:
  outer_race: {key: bpfo.state, warn: [warn], alarm: [alarm]}
  inner_race: {key: bpfi.state, warn: [warn], alarm: [alarm]}
"""


@pytest.fixture()
def mapping(tmp_path):
    p = tmp_path / 'map.yaml'
    p.write_text(MAPPING)
    return str(p)


def test_fault_kinds_come_from_the_settings_table():
    from loco_vib.commands.simulate import FAULT_KINDS
    from loco_vib.score.mapping import known_fault_kinds
    from loco_vib.sim.settings import fault_kind
    assert FAULT_KINDS == {'outer_race': 'outer_race_depth_mm', 'inner_race': 'inner_race_depth_mm',
                           'roller': 'roller_depth_mm', 'tooth_crack': 'tooth_crack_loss', 'flat': 'flat_length_mm',
                           'polygon': 'polygon_amplitude_mm'}
    assert set(FAULT_KINDS) <= set(known_fault_kinds())
    assert fault_kind('sensor.bearing_left.dropout') == 'dropout'      # a name without a measure is its own kind
    # a polygon's order shapes the fault, it is no kind of its own; a sensor's spike amplitude keeps its name
    assert 'polygon_order' not in known_fault_kinds()
    assert fault_kind('sensor.bearing_left.spike_amplitude_m_s2') == 'spike_amplitude_m_s2'


def test_truth_of_the_sample_bag():
    from loco_vib.score import read_truth
    t = read_truth(SAMPLE)
    assert t.origin_ns == ORIGIN_NS and t.start_s == 0.0 and t.end_s == pytest.approx(4.0)
    (ep,) = t.episodes
    assert (ep.location, ep.kind, ep.unit, ep.onset_s, ep.end_s) == ('bearing_left', 'outer_race', 'mm', 2.0, None)
    assert ep.severity_at(1.9) != ep.severity_at(1.9)          # NaN before the onset
    assert ep.severity_at(2.0) == ep.severity_at(3.7) == 0.1


def test_always_alarm_pipeline_detects_at_once_and_false_alarms_before(tmp_path, mapping, capsys):
    verdicts = _write_statuses(tmp_path / 'always', _pipeline_arrays(lambda t: 'alarm'))
    doc = _score([SAMPLE, '--verdicts', verdicts, '--pipeline', mapping], capsys)
    for p in POINTS:
        d = _row(doc['detections'], p, 'outer_race')
        assert d['detected'] and d['delay_s'] == 0.0 and d['alarm']['delay_s'] == 0.0
        assert d['severity_at_detection'] == 0.1 and d['onset_s'] == 2.0
        assert d['at_location'] == (p == 'bearing_left')
        fa = _row(doc['false_alarms'], p, 'outer_race')
        # verdicts from 0.5 s, healthy until the onset at 2.0 s: 1.5 s in alarm, one false alarm
        assert fa['healthy_s'] == pytest.approx(1.5) and fa['wrong_state_s'] == pytest.approx(1.5)
        assert fa['count'] == fa['alarm_count'] == 1 and fa['per_hour'] == pytest.approx(3600 / 1.5)
    assert 'assumed the clock' in doc['verdicts']['alignment']
    assert not any(r['fault'] == 'inner_race' for r in doc['false_alarms'])   # no bpfi key: no inner-race verdicts


def test_never_alarm_pipeline_misses(tmp_path, mapping, capsys):
    verdicts = _write_statuses(tmp_path / 'never', _pipeline_arrays(lambda t: 'ok'))
    doc = _score([SAMPLE, '--verdicts', verdicts, '--pipeline', mapping], capsys)
    d = _row(doc['detections'], 'bearing_left', 'outer_race')
    assert d['detected'] is False and d['delay_s'] is None and d['alarm']['detected'] is False
    fa = _row(doc['false_alarms'], 'bearing_left', 'outer_race')
    assert fa['count'] == 0 and fa['wrong_state_s'] == 0.0 and fa['per_hour'] == 0.0
    code = cli_main(['score', SAMPLE, '--verdicts', verdicts, '--pipeline', mapping])
    assert code == 0 and 'missed' in capsys.readouterr().out


def test_warnings_go_to_stderr_and_the_table_stays_on_stdout(tmp_path, mapping, capsys):
    """A verdict bag cut off at the end is scored up to the cut with a warning; the warning used to
    be printed into the table on stdout, while analyze prints its own on stderr."""
    verdicts = _write_statuses(tmp_path / 'cut', _pipeline_arrays(lambda t: 'ok'))
    mcap = tmp_path / 'cut' / 'cut_0.mcap'
    os.truncate(mcap, os.path.getsize(mcap) * 2 // 3)      # no summary, the last chunk cut
    code = cli_main(['score', SAMPLE, '--verdicts', verdicts, '--pipeline', mapping])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert 'missed' in out.out and 'warning: ' not in out.out
    assert 'warning: ' in out.err and 'no summary' in out.err


def test_other_status_names_through_a_mapping_on_a_replay_clock(tmp_path, capsys):
    """Status names, keys and values of another pipeline; its bag was recorded 1000 s later while the
    truth bag was replayed, so it also holds the replayed faults statuses (original header stamps)."""
    m = tmp_path / 'acme.yaml'
    m.write_text('status_name: "acme/{point}/health"\n'
                 'faults:\n'
                 '  outer_race: {key: outer, warn: [suspect], alarm: [Confirmed, critical]}\n'
                 '  inner_race: {key: level, alarm: [error]}\n')
    shift = 1000 * S
    states = lambda t: 'ok' if t < 2.6 else ('suspect' if t < 3.1 else 'CONFIRMED')  # noqa: E731
    arrays = _pipeline_arrays(states, name='acme/{point}/health', key='outer', shift_ns=shift)
    from loco_vib.bag import open_bag
    with open_bag(SAMPLE) as bag:          # the replayed truth, received 1000 s + 3 ms after it was logged
        for _topic, _type, log_ns, raw in bag.messages(topics=['/diagnostics']):
            stamp, sts = cdr.decode_diagnostic_array(raw)
            arrays.append((log_ns + shift + 3_000_000, stamp, sts))
    verdicts = _write_statuses(tmp_path / 'acme', sorted(arrays, key=lambda a: a[0]))
    doc = _score([SAMPLE, '--verdicts', verdicts, '--pipeline', str(m)], capsys)
    d = _row(doc['detections'], 'bearing_left', 'outer_race')
    # 'suspect' from 3.0 s (log 3.0 s + 1000 s, aligned back by 1000.003 s), 'CONFIRMED' from 3.5 s
    assert d['warn']['delay_s'] == pytest.approx(1.0 - 0.003, abs=1e-6)
    assert d['alarm']['delay_s'] == pytest.approx(1.5 - 0.003, abs=1e-6)
    assert 'replayed messages' in doc['verdicts']['alignment']
    # the level key: every status is OK (level 0), so the inner race is read and never alarmed
    fa = _row(doc['false_alarms'], 'bearing_right', 'inner_race')
    assert fa['count'] == 0 and fa['healthy_s'] == pytest.approx(4.0 - 0.5 + 0.003, abs=1e-6)


def test_growing_fault_severity_at_detection(tmp_path, mapping, capsys):
    """A truth bag written by hand: an outer-race spall from 1 s, growing 0.02 mm per status second."""
    truth = []
    for k in range(1, 9):              # statuses at 1..8 s
        values = {'fault.bearing_left.outer_race_depth_mm': '0', 'speed_rpm': '3200'}
        if k >= 2:
            values['fault.bearing_left.outer_race_depth_mm'] = f'{0.02 * (k - 1):.9g}'
            values['bearing_left.outer_race_depth_mm.onset_s'] = '1.5'
        st = {'level': 0, 'name': 'loco_vib_simulator: faults', 'hardware_id': '/loco_vib_simulator',
              'message': 'active: bearing_left.outer_race_depth_mm=... mm', 'values': values}
        # a live node's realtime status: end stamp of the last published 50 ms block and the count so far
        # (at 4 s the count lags the stamp by a block, as the node's counters can; the origin must not move)
        published = 20 * k - (1 if k == 4 else 0)
        rt = {'level': 0, 'name': 'loco_vib_simulator: realtime', 'hardware_id': '/loco_vib_simulator',
              'message': '', 'values': {'sim_time_s': f'{(ORIGIN_NS + k * S) / S:.6f}',
                                        'blocks_published': str(published), 'block_size': '1000',
                                        'sample_rate_hz': '20000'}}
        truth.append((ORIGIN_NS + k * S, ORIGIN_NS + k * S, [rt, st]))
    state = lambda t: 'ok' if t < 4.25 else 'warn' if t < 6.0 else 'alarm'  # noqa: E731
    arrays = truth + _pipeline_arrays(state, t0=0.25, t1=8.0, period=0.25)
    bag = _write_statuses(tmp_path / 'grow', sorted(arrays, key=lambda a: a[0]))
    doc = _score([bag, '--pipeline', mapping], capsys)        # verdicts in the truth bag itself
    d = _row(doc['detections'], 'bearing_left', 'outer_race')
    assert d['onset_s'] == 1.5 and d['warn']['delay_s'] == pytest.approx(2.75)
    # severity samples: 0.02 from the onset to 2 s, then +0.02 per s: 0.02 + 0.02*(4.25 - 2) at 4.25 s
    assert d['severity_at_detection'] == pytest.approx(0.065)
    assert d['alarm']['severity_at_detection'] == pytest.approx(0.02 + 0.02 * 4.0)
    fa = _row(doc['false_alarms'], 'bearing_left', 'outer_race')
    assert fa['healthy_s'] == pytest.approx(1.5 - 1.0)      # the truth bag's data start at its first message (1 s)


def test_one_line_errors(tmp_path, mapping):
    no_truth = _write_statuses(tmp_path / 'no_truth', _pipeline_arrays(lambda t: 'ok'))
    other = _write_statuses(tmp_path / 'other', _pipeline_arrays(lambda t: 'ok', name='someone: {point}'))
    broken = tmp_path / 'broken.yaml'
    broken.write_text('status_name: "x: {point}"\nfaults:\n  spall: {key: a}\n')
    nokey = tmp_path / 'nokey.yaml'
    nokey.write_text('status_name: "x: {point}"\nfaults:\n  roller: {warn: [w]}\n')
    not_yaml = tmp_path / 'not_yaml.yaml'
    not_yaml.write_text('foo: [1\n')
    cases = [([no_truth], 'no ground truth'),
             ([SAMPLE, '--verdicts', other, '--pipeline', mapping], "no status named 'my_pipe: {point}'"),
             ([SAMPLE], "no status named 'loco_vib_monitor: {point}'"),
             ([SAMPLE, '--pipeline', str(broken)], 'faults.spall: unknown fault kind'),
             ([SAMPLE, '--pipeline', str(nokey)], 'faults.roller.key: missing'),
             ([str(tmp_path / 'nowhere')], 'no such bag'),
             ([SAMPLE, '--reference', '--healthy', SAMPLE, '--config', str(not_yaml)],
              f'--config config {not_yaml}: {not_yaml}: not valid YAML')]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for argv, text in cases:
        r = run_cli('score', *argv, env=env, timeout=120)
        assert r.returncode == 2, (argv, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('loco-vib score: ') and text in lines[0], (argv, r.stderr)


@pytest.fixture(scope='module')
def healthy_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('healthy') / 'healthy'
    assert cli_main(['simulate', '--duration', '5', '--seed', '11', '--quiet', '--out', str(out)]) == 0
    return str(out)


def test_reference_monitor_scores_the_sample_fault(healthy_bag, tmp_path, capsys):
    png = tmp_path / 'timeline.png'
    doc = _score([SAMPLE, '--reference', '--healthy', healthy_bag, '--plot', str(png)], capsys)
    d = _row(doc['detections'], 'bearing_left', 'outer_race')
    assert d['detected'] and d['alarm']['detected']
    # windows of 1 s on a 0.5 s grid: the first window with any fault data ends at 2.5 s (a window's
    # time is that of its last sample), and the bag ends at 4.0 s
    assert 0.5 - 1e-3 <= d['alarm']['delay_s'] <= 2.0
    assert d['alarm']['severity_at_detection'] == 0.1
    fa = _row(doc['false_alarms'], 'bearing_left', 'outer_race')
    assert fa['healthy_s'] == pytest.approx(1.0, abs=1e-3)   # first window ends at 1.0 s, the fault starts at 2.0 s
    assert fa['count'] == 0
    assert png.stat().st_size > 10_000


def test_healthy_twins_one_per_speed_bin():
    from loco_vib.score.reference import twin_operating_points
    ops = [{'speed_rpm': 0.0}, {'speed_rpm': 3200.0, 'torque_nm': 2000.0}, {'speed_rpm': 3100.0, 'torque_nm': 900.0},
           {'speed_rpm': 2400.0, 'torque_nm': 2000.0}]
    # bins round(ln(rpm)/ln(1.05)): 3200 rpm -> 165.42, 3100 rpm -> 164.77 share bin 165, the first seen
    # stands for it; 2400 rpm -> 159.52 is bin 160
    assert twin_operating_points(ops) == [ops[3], ops[1]]
    ramp = [{'speed_rpm': float(r)} for r in range(1000, 4500, 10)]       # 31 bins
    picked = twin_operating_points(ramp)
    assert len(picked) == 8 and picked[0]['speed_rpm'] == 1000.0 and picked[-1]['speed_rpm'] >= 4300.0


def test_healthy_twin_is_a_healthy_run_at_the_truths_operating_point(tmp_path):
    # the default baseline of --reference: a bag simulated at the operating point read from the truth
    # (speed, torque, excitation), without its faults; its own ground truth must say so
    from loco_vib.score import read_truth
    from loco_vib.score.reference import simulate_healthy_twin
    op = read_truth(SAMPLE).operating_points()[0]
    op = dict(op, speed_rpm=2800.0, torque_nm=1500.0)
    (path,) = simulate_healthy_twin([op], str(tmp_path), duration_s=1.0)
    twin = read_truth(path)
    assert twin.episodes == []
    assert twin.operating_points() == [op]


def test_a_time_offset_on_the_first_point_leaves_the_clock_alone(tmp_path, mapping, capsys):
    """A 300 ms time_offset fault on bearing_left (the first accel topic by name) from 1 s shifts only
    that point's stamps. The clock used to follow them: the bag 'ended' at 4.3 s and a verdict received
    at 2.5 s was read at 2.8 s (delay 0.8 s). By hand: 4 s of data, warn 0.5 s after the 2 s onset."""
    from truth_bags import ORIGIN_NS as T0, write_truth_bag
    state = lambda t: 'warn' if t >= 2.5 else 'ok'  # noqa: E731
    pipe = [(0.5 * k, [{'level': 0, 'name': f'my_pipe: {p}', 'hardware_id': p, 'values': {'bpfo.state': state(0.5 * k)}}
                       for p in POINTS]) for k in range(1, 9)]
    faults = [('sensor.bearing_left.time_offset_ms', 300.0, 1.0, None),
              ('fault.bearing_left.outer_race_depth_mm', 0.1, 2.0, None)]
    bag = write_truth_bag(tmp_path / 'skew', 4.0, faults=faults, stamp_shift_ms={'bearing_left': (300.0, 1.0)},
                          statuses=pipe)
    doc = _score([bag, '--pipeline', mapping], capsys)          # verdicts in the truth bag itself
    assert doc['truth']['start_s'] == 0.0 and doc['truth']['end_s'] == pytest.approx(4.0)
    d = _row(doc['detections'], 'bearing_left', 'outer_race')
    assert d['onset_s'] == 2.0 and d['warn']['delay_s'] == pytest.approx(0.5)
    fa = _row(doc['false_alarms'], 'bearing_left', 'outer_race')
    assert fa['healthy_s'] == pytest.approx(1.5)                # verdicts from 0.5 s to the onset
    # the same statuses recorded 1000 s later while the truth bag was replayed: aligned on a true clock
    from loco_vib.bag import open_bag
    verdicts = str(tmp_path / 'replayed')
    with open_bag(bag) as b, BagWriter(verdicts) as out:
        for topic in b.topics:
            out.add_topic(topic, b.topics[topic].msg_type)
        for topic, _type, log_ns, raw in b.messages():       # the replayed blocks and faults statuses, as recorded
            out.write(topic, raw, log_ns + 1000 * S, log_ns + 1000 * S)
    doc = _score([bag, '--verdicts', verdicts, '--pipeline', mapping], capsys)
    assert 'replayed messages' in doc['verdicts']['alignment']
    assert _row(doc['detections'], 'bearing_left', 'outer_race')['warn']['delay_s'] == pytest.approx(0.5)
    assert T0 == doc['truth']['origin_ns']


def test_a_key_no_status_holds_is_not_read_and_named(tmp_path, capsys):
    """A mapping whose key the pipeline never publishes (a typo: bpfo_sate) scored the fault 'missed', as if
    the pipeline had judged it and kept quiet. It is 'not read', with a warning naming the key and the keys
    the statuses hold; the correctly spelt kind beside it is scored as before."""
    m = tmp_path / 'typo.yaml'
    m.write_text('status_name: "my_pipe: {point}"\nfaults:\n  outer_race: {key: bpfo_sate}\n'
                 '  inner_race: {key: bpfo.state}\n')
    verdicts = _write_statuses(tmp_path / 'always', _pipeline_arrays(lambda t: 'alarm'))
    doc = _score([SAMPLE, '--verdicts', verdicts, '--pipeline', str(m)], capsys)
    for p in POINTS:
        d = _row(doc['detections'], p, 'outer_race')
        assert d['detected'] is None and d['warn'] is None and d['alarm'] is None and not d['mapped']
    assert not any(r['fault'] == 'outer_race' for r in doc['false_alarms'])
    assert _row(doc['false_alarms'], 'bearing_left', 'inner_race')['count'] == 1     # alarm from 0.5 s on
    (w,) = doc['warnings']
    assert "faults.outer_race.key: no status named 'my_pipe: {point}' holds bpfo_sate" in w
    assert 'keys seen: bpfo.state' in w
    code = cli_main(['score', SAMPLE, '--verdicts', verdicts, '--pipeline', str(m)])
    out = capsys.readouterr()
    assert code == 0 and 'missed' not in out.out and 'not read' in out.out and 'bpfo_sate' in out.err


def test_a_looped_replay_is_refused_in_one_line(tmp_path, mapping, capsys):
    """A verdicts bag recorded over two passes of `replay --loop` (the same stamps again, 4 s later) laid
    both passes onto the one run: the second pass's verdicts were read between the first's. Refused."""
    truth = [(log, stamp, sts) for log, stamp, sts in _truth_arrays(SAMPLE)]
    pipe = _pipeline_arrays(lambda t: 'ok') + _pipeline_arrays(lambda t: 'alarm', shift_ns=4 * S)
    looped = [(log + k * 4 * S, stamp, sts) for k in (0, 1) for log, stamp, sts in truth]
    verdicts = _write_statuses(tmp_path / 'looped', sorted(looped + pipe, key=lambda a: a[0]))
    assert cli_main(['score', SAMPLE, '--verdicts', verdicts, '--pipeline', mapping]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'goes back from 4.00 s to 0.05 s of data time (a looped replay?)' in err, err
    one = _write_statuses(tmp_path / 'one', sorted(truth + _pipeline_arrays(lambda t: 'ok'), key=lambda a: a[0]))
    assert cli_main(['score', SAMPLE, '--verdicts', one, '--pipeline', mapping]) == 0


def _truth_arrays(bag_path):
    """The /diagnostics arrays of a bag as (log ns, stamp ns, statuses)."""
    from loco_vib.bag import open_bag
    with open_bag(bag_path) as bag:
        return [(log_ns, *cdr.decode_diagnostic_array(raw)) for _t, _ty, log_ns, raw in
                bag.messages(topics=['/diagnostics'])]


def test_point_names_that_are_no_measurement_point_are_a_warning(tmp_path, mapping, capsys):
    """A pipeline naming its channels its own way ('my_pipe: left_box') is scored, but no row can be at the
    fault's point: that used to pass without a word."""
    arrays = [(ns, st, [dict(s, name=s['name'].replace('bearing_left', 'left_box').replace('bearing_right', 'right_box'))
                        for s in sts]) for ns, st, sts in _pipeline_arrays(lambda t: 'ok')]
    verdicts = _write_statuses(tmp_path / 'names', arrays)
    doc = _score([SAMPLE, '--verdicts', verdicts, '--pipeline', mapping], capsys)
    assert not any(r['at_location'] for r in doc['detections'])
    assert doc['warnings'] == ["no point of 'my_pipe: {point}' is a measurement point of the truth (bearing_left, "
                               "bearing_right, wheel_left, wheel_right; the statuses name left_box, right_box): "
                               "no detection is at its fault's point"]
    verdicts = _write_statuses(tmp_path / 'right', _pipeline_arrays(lambda t: 'ok'))
    assert _score([SAMPLE, '--verdicts', verdicts, '--pipeline', mapping], capsys)['warnings'] == []
