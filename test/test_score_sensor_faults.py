"""`loco-vib score` on sensor and data faults: the ground truth names them by point and kind, the
reference monitor's sensor check is scored on them (its `sensor.state`, counted only while
`sensor.fault` lists the finding the fault should produce, `sensor_check.EXPECTED_FINDING`), and a
mapping file can read another pipeline the same way (`only_if`).

The expectations are the documented rules, not captured scores: a halved sensitivity is a `gain`
finding once the sensor check has its reference (learnt over the scored run's first 4 windows,
2.5 s here, before the onset), lost blocks are a `dropout` warn from the first lost block on, and a
fault on one point is that point's (`*`), named in the truth as the simulator's parameter says."""
import json
import os
from pathlib import Path

import pytest

from cli_process import run_cli
from loco_vib.score.mapping import FaultKey, MappingError, REFERENCE_MAPPING, known_fault_kinds, mapping_from_dict
from loco_vib.sim.settings import SENSOR_FAULT_KINDS, SENSOR_SPECS, fault_kind, fault_location

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def test_every_sensor_fault_has_a_kind_and_its_point():
    for spec in SENSOR_SPECS:
        _, point, param = spec.name.split('.')
        assert fault_location(spec.name) == point
        if param == 'spike_amplitude_m_s2':             # shapes the spike train, no fault of its own
            assert fault_kind(spec.name) not in known_fault_kinds()
            continue
        assert fault_kind(spec.name) == SENSOR_FAULT_KINDS[param] in known_fault_kinds()
        assert fault_kind(spec.name) in REFERENCE_MAPPING.faults       # the reference monitor is scored on it
    # mechanical names as before: the measure and unit stripped, the component before them
    assert (fault_kind('fault.bearing_left.outer_race_depth_mm'), fault_location('bearing_left.outer_race_depth_mm'),
            fault_location('fault.gear.tooth_crack_loss')) == ('outer_race', 'bearing_left', 'gear')


def test_a_listed_finding_counts_only_while_it_is_listed():
    key = FaultKey('sensor.state', listed_in='sensor.fault', item='gain')
    status = lambda state, fault: {'values': {'sensor.state': state, 'sensor.fault': fault}}   # noqa: E731
    assert key.state(status('warn', 'gain')) == 'warn'
    assert key.state(status('warn', 'spikes,gain')) == 'warn'     # the monitor's comma list
    assert key.state(status('warn', 'spikes')) == 'ok'            # another finding: not this fault's verdict
    assert key.state(status('ok', 'none')) == 'ok'
    assert key.state({'values': {'bearing_outer_race.state': 'ok'}}) is None    # says nothing about it


def test_a_mapping_file_reads_only_if_and_refuses_a_broken_one():
    m = mapping_from_dict({'status_name': 'p: {point}', 'faults': {
        'gain': {'key': 'chan.state', 'warn': ['suspect'], 'alarm': ['bad'], 'only_if': {'key': 'chan.why', 'lists': 'Gain'}}}})
    fk = m.faults['gain']
    assert fk.state({'values': {'chan.state': 'bad', 'chan.why': 'offset, gain'}}) == 'alarm'
    assert fk.state({'values': {'chan.state': 'bad', 'chan.why': 'offset'}}) == 'ok'
    with pytest.raises(MappingError, match=r"^map: faults.gain.only_if: must be \{key: <status value>, lists: <item>\}"):
        mapping_from_dict({'status_name': 'p: {point}', 'faults': {'gain': {'key': 'k', 'only_if': {'key': 'w'}}}},
                          source='map')


def test_the_level_key_defaults_to_its_own_words():
    """`{key: level}` alone used to be refused ("faults.flat.alarm: 'alarm' is no status level"), for a value
    the user never wrote: the default alarm word was the values' 'alarm', which no level is. The level's
    defaults are warn and error, the DiagnosticStatus levels 1 and 2."""
    fk = mapping_from_dict({'status_name': 'p: {point}', 'faults': {'flat': {'key': 'level'}}}).faults['flat']
    assert [fk.state({'level': lv, 'values': {}}) for lv in (0, 1, 2, 3)] == ['ok', 'warn', 'alarm', 'ok']
    fk = mapping_from_dict({'status_name': 'p: {point}', 'faults': {'flat': {'key': 'wheel'}}}).faults['flat']
    assert (fk.warn, fk.alarm) == (('warn',), ('alarm',))          # a value's defaults are unchanged
    with pytest.raises(MappingError, match=r"^map: faults.flat.alarm: 'alarm' is no status level"):
        mapping_from_dict({'status_name': 'p: {point}', 'faults': {'flat': {'key': 'level', 'alarm': ['alarm']}}},
                          source='map')


@pytest.fixture(scope='module')
def scored(tmp_path_factory):
    d = tmp_path_factory.mktemp('score_sensor_faults')
    truth = str(d / 'truth')
    r = run_cli('simulate', '--quiet', '--duration', '7', '--seed', '4', '--set', 'sensor.bearing_left.gain=0.5@4',
                '--set', 'sensor.wheel_right.block_loss_probability=0.2@4', '--set', 'sensor.wheel_left.dropout=true@5',
                '--out', truth, env=ENV)
    assert r.returncode == 0, r.stderr
    r = run_cli('score', truth, '--reference', '--json', env=ENV)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _row(doc, point, fault):
    (row,) = [r for r in doc['detections'] if r['point'] == point and r['fault'] == fault]
    return row


def _row_fa(doc, point, fault):
    (row,) = [r for r in doc['false_alarms'] if r['point'] == point and r['fault'] == fault]
    return row


def test_the_truth_names_sensor_faults_by_point_and_kind(scored):
    faults = {(f['location'], f['fault']): f for f in scored['truth']['faults']}
    assert set(faults) == {('bearing_left', 'gain'), ('wheel_right', 'block_loss'), ('wheel_left', 'dropout')}
    assert faults['bearing_left', 'gain']['onset_s'] == pytest.approx(4.0)


def test_the_reference_monitor_is_scored_on_sensor_faults(scored):
    gain = _row(scored, 'bearing_left', 'gain')
    assert gain['at_location'] and gain['mapped'] and gain['detected']
    # The windows end on a 0.5 s grid counted from the first stamp's whole second, and the start is the
    # wall clock's: over the grid's phase this run's delay is 1.2-2.1 s (start 0, 0.1 ... 0.45 s past a
    # second: 2.0, 1.4, 1.3, 1.2, 2.1, 2.05 s), a window more when the onset falls late in one
    assert 0.0 < gain['delay_s'] <= 2.5
    assert gain['severity_at_detection'] == pytest.approx(0.5)
    loss = _row(scored, 'wheel_right', 'block_loss')
    assert loss['at_location'] and loss['detected'] and loss['delay_s'] <= 2.5
    # a silent channel is the dropout alarm after the 1 s silence timeout; lost blocks (the same finding's
    # warn) are no dropout: wheel_right's raise no false dropout
    dead = _row(scored, 'wheel_left', 'dropout')
    assert dead['at_location'] and dead['alarm']['detected'] and 0.9 <= dead['alarm']['delay_s'] <= 1.6
    # a sensor fault is scored on its own point; the other points' sensors are fine: no false sensor warn
    # anywhere, over their healthy running through the other points' faults too
    assert [r['point'] for r in scored['detections'] if r['fault'] == 'gain'] == ['bearing_left']
    assert _row_fa(scored, 'bearing_right', 'gain')['healthy_s'] > 5.0
    sensor_kinds = set(SENSOR_FAULT_KINDS.values())
    assert sum(r['count'] for r in scored['false_alarms'] if r['fault'] in sensor_kinds) == 0


def test_a_sensor_finding_on_another_point_is_a_false_alarm(tmp_path, capsys):
    """A gain fault on bearing_right from 2 s; the pipeline flags bearing_right from 2.5 s and, wrongly,
    bearing_left's sensor over 3.0-3.5 s. A sensor fault is in one channel: bearing_left's sensor stayed
    healthy, so that is one false warn over its 3.5 s of healthy running (0.5 s to 4 s), 0.5 s in a wrong
    state. It used to be no false alarm at all (its healthy time ended at the other point's onset) and a
    'detection' of the gain fault on bearing_left."""
    from truth_bags import write_truth_bag
    state = {'bearing_left': lambda t: 'warn' if 3.0 <= t < 3.5 else 'ok',
             'bearing_right': lambda t: 'warn' if t >= 2.5 else 'ok'}
    pipe = [(0.5 * k, [{'level': 0, 'name': f'p: {p}', 'hardware_id': p, 'values': {'chan': f(0.5 * k)}}
                       for p, f in state.items()]) for k in range(1, 9)]
    bag = write_truth_bag(tmp_path / 'truth', 4.0, faults=[('sensor.bearing_right.gain', 2.0, 2.0, None)],
                          statuses=pipe)
    (tmp_path / 'map.yaml').write_text('status_name: "p: {point}"\nfaults:\n  gain: {key: chan}\n')
    from loco_vib.cli import main as cli_main
    assert cli_main(['score', bag, '--pipeline', str(tmp_path / 'map.yaml'), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    (det,) = doc['detections']
    assert (det['point'], det['fault'], det['at_location']) == ('bearing_right', 'gain', True)
    assert det['delay_s'] == pytest.approx(0.5) and det['severity_at_detection'] == 2.0
    fa = {r['point']: r for r in doc['false_alarms']}
    assert fa['bearing_left']['healthy_s'] == pytest.approx(3.5) and fa['bearing_left']['count'] == 1
    assert fa['bearing_left']['per_hour'] == pytest.approx(3600 / 3.5)
    assert fa['bearing_left']['wrong_state_s'] == pytest.approx(0.5)
    assert fa['bearing_right']['healthy_s'] == pytest.approx(1.5) and fa['bearing_right']['count'] == 0
