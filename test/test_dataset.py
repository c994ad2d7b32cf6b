"""`loco-vib dataset` on Dask: a 2-worker LocalCluster sweep checked with rosbags, resume by content,
a worker killed mid-run, Ctrl-C, an existing scheduler, and one-line errors for bad specs."""
import csv
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from loco_vib.dataset.spec import SpecError, parse_spec
from loco_vib.sim.settings import FAULT_SHAPE_SUFFIXES, FAULT_SPECS, fault_kind
from cli_process import CLI

ROOT = Path(__file__).resolve().parents[1]
FAULT = 'fault.bearing_left.outer_race_depth_mm'


def _env():
    env = dict(os.environ)
    env.setdefault('NUMBA_CACHE_DIR', str(ROOT / '.numba_cache'))
    return env


def _write_spec(path, spec):
    path.write_text(yaml.safe_dump(spec))
    return path


def _dataset(spec_path, out, *extra, timeout=600):
    return subprocess.run([*CLI, 'dataset', str(spec_path), '--out', str(out), '--quiet', *extra],
                          capture_output=True, text=True, timeout=timeout, env=_env())


def _manifest(out):
    with open(out / 'manifest.csv', newline='') as f:
        return list(csv.DictReader(f))


def _rosbags_decode(path):
    """{topic: [decoded message]} read by rosbags (an independent rosbag2 reader)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(path) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype))
    return out


def _truth(msgs):
    """Fault severities the bag's last /diagnostics 'faults' status reports (decoded by rosbags)."""
    last = [s for d in msgs['/diagnostics'] for s in d.status if s.name.endswith(': faults')][-1]
    return {kv.key: kv.value for kv in last.values}


SWEEP = {'base': {'duration_s': 0.5, 'speed_rpm': 3200},
         'sweep': {'speed_rpm': [1600, 3200], FAULT: [0.0, 0.1]},
         'seeds': 1}


@pytest.fixture(scope='module')
def swept(tmp_path_factory):
    d = tmp_path_factory.mktemp('dataset')
    spec = _write_spec(d / 'spec.yaml', SWEEP)
    res = _dataset(spec, d / 'out', '--workers', '2')
    assert res.returncode == 0, res.stderr
    return spec, d / 'out', res


def test_two_worker_sweep_manifest_complete_and_bags_read_by_rosbags(swept):
    _spec, out, res = swept
    assert '4 ran, 0 failed' in res.stdout
    rows = _manifest(out)
    assert len(rows) == 4 and {r['status'] for r in rows} == {'done'}
    assert sorted((float(r['speed_rpm']), float(r[FAULT])) for r in rows) == \
        [(1600, 0), (1600, 0.1), (3200, 0), (3200, 0.1)]
    assert len({r['id'] for r in rows}) == 4
    assert len({r['worker'] for r in rows}) == 2          # both worker processes ran runs
    for r in rows:
        msgs = _rosbags_decode(out / r['bag'])
        assert len(msgs['/loco_vib/accel/bearing_left']) == 10          # 0.5 s of 50 ms blocks
        speed = msgs['/loco_vib/shaft_speeds'][-1].velocity[0]
        assert speed == pytest.approx(float(r['speed_rpm']) * np.pi / 30, rel=1e-6)
        truth = _truth(msgs)
        assert float(truth[FAULT]) == pytest.approx(float(r[FAULT]))
        if float(r[FAULT]) > 0:       # the labels say what the bag's ground truth says
            assert (r['fault_kind'], r['fault_location'], float(r['fault_severity']), r['fault_unit'],
                    float(r['fault_onset_s'])) == ('outer_race', 'bearing_left', 0.1, 'mm', 0.0)
        else:
            assert (r['fault_kind'], r['fault_location'], float(r['fault_severity'])) == ('none', '', 0.0)
    import pyarrow.parquet as pq
    table = pq.read_table(out / 'manifest.parquet').to_pylist()
    assert [t['id'] for t in table] == [r['id'] for r in rows]
    assert [t['speed_rpm'] for t in table] == [float(r['speed_rpm']) for r in rows]


def test_second_invocation_runs_nothing_and_a_damaged_run_is_redone(swept):
    spec, out, _ = swept
    rows = _manifest(out)
    stamps = {r['id']: os.stat(out / 'runs' / r['id'] / 'run.json').st_mtime_ns for r in rows}
    res = _dataset(spec, out)
    assert res.returncode == 0, res.stderr
    assert '4 already done, 0 ran' in res.stdout
    assert {r['id']: os.stat(out / 'runs' / r['id'] / 'run.json').st_mtime_ns for r in rows} == stamps
    # same size, different content: a directory that merely exists is not trusted
    victim = rows[0]['id']
    mcap = next((out / 'runs' / victim).glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2] ^= 0xFF
    mcap.write_bytes(bytes(data))
    res = _dataset(spec, out)
    assert res.returncode == 0, res.stderr
    assert '3 already done, 1 ran' in res.stdout
    assert len(_rosbags_decode(out / 'runs' / victim)['/loco_vib/accel/bearing_left']) == 10
    assert {r['status'] for r in _manifest(out)} == {'done'}


def _wait_for(predicate, timeout, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def test_killed_worker_run_is_redone(tmp_path):
    spec = _write_spec(tmp_path / 'spec.yaml', {'base': {'duration_s': 6.0}, 'sweep': {'speed_rpm': [2000, 3000]}})
    out = tmp_path / 'out'
    proc = subprocess.Popen([*CLI, 'dataset', str(spec), '--out', str(out), '--workers', '2', '--quiet'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    try:
        def writing():      # a run's scratch directory <id>.<worker pid> whose bag has data in it
            for d in (out / 'runs' / '.tmp').glob('*.*'):
                if any(p.stat().st_size > 0 for p in d.glob('*/*.mcap')):
                    return d.name
            return None
        rid, pid = _wait_for(writing, 300, 'a run to start writing').split('.')
        os.kill(int(pid), signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    rows = _manifest(out)
    assert len(rows) == 2 and {r['status'] for r in rows} == {'done'}
    redone = next(r for r in rows if r['id'] == rid)
    assert redone['worker'].split(':')[1] != pid
    msgs = _rosbags_decode(out / redone['bag'])
    assert len(msgs['/loco_vib/accel/bearing_left']) == 120                  # the whole 6 s
    assert not list((out / 'runs').glob('.tmp/*'))


def test_ctrl_c_leaves_a_consistent_manifest_and_a_rerun_completes(tmp_path):
    # 12 runs of 1 s: the sweep cannot finish between the first finished run and the signal
    spec = _write_spec(tmp_path / 'spec.yaml', {'base': {'duration_s': 1.0}, 'seeds': 12})
    out = tmp_path / 'out'
    # SIGINT at its default in the command, as in a terminal: a suite started in the background by a
    # non-interactive shell inherits SIGINT ignored, and so would the command
    proc = subprocess.Popen([*CLI, 'dataset', str(spec), '--out', str(out), '--workers', '1', '--quiet'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for(lambda: (out / 'manifest.csv').exists() and
                  any(r['status'] == 'done' for r in _manifest(out)), 300, 'a first finished run')
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    rows = _manifest(out)
    assert len(rows) == 12 and {r['status'] for r in rows} <= {'done', 'pending'}
    done = [r for r in rows if r['status'] == 'done']
    assert 1 <= len(done) < 12
    for r in done:
        assert len(_rosbags_decode(out / r['bag'])['/loco_vib/accel/bearing_left']) == 20
    res = _dataset(spec, out, '--workers', '1')
    assert res.returncode == 0, res.stderr
    assert f'{len(done)} already done, {12 - len(done)} ran' in res.stdout
    assert {r['status'] for r in _manifest(out)} == {'done'}
    assert sorted(int(r['seed']) for r in _manifest(out)) == list(range(12))


def test_existing_scheduler_and_windows_instead_of_bags(tmp_path):
    from dask.distributed import LocalCluster
    spec = _write_spec(tmp_path / 'spec.yaml', {
        'base': {'duration_s': 1.0, FAULT: 0.2, 'fault_onset_s': 0.5}, 'outputs': ['windows'], 'window_s': 0.25})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = _dataset(spec, tmp_path / 'out', '--scheduler', cluster.scheduler_address)
    assert res.returncode == 0, res.stderr
    (row,) = _manifest(tmp_path / 'out')
    assert row['status'] == 'done' and row['bag'] == '' and row['windows'].endswith('windows.npz')
    assert not list((tmp_path / 'out' / 'runs' / row['id']).glob('*.mcap'))
    w = np.load(tmp_path / 'out' / row['windows'])
    j = list(w['fault_parameters']).index(FAULT)
    assert w['accel'].shape == (4, 4, 5000, 3)
    assert list(w['severity'][:, j]) == [0.0, 0.0, 0.2, 0.2]          # onset at 0.5 s
    assert list(w['fault_kind']) == ['none', 'none', 'outer_race', 'outer_race']


def test_bad_scheduler_address_is_one_line(tmp_path):
    spec = _write_spec(tmp_path / 'spec.yaml', {'base': {'duration_s': 0.5}})
    res = _dataset(spec, tmp_path / 'out', '--scheduler', 'tcp://127.0.0.1:9', timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().count('\n') == 0 and '--scheduler tcp://127.0.0.1:9' in res.stderr


@pytest.mark.parametrize('spec, field', [
    ({'base': {'duration_s': 1, 'speed_rpm': 9000}}, 'base.speed_rpm: 9000 rpm is above the maximum 4500 rpm'),
    ({'base': {'duration_s': 1}, 'sweep': {'fault.bearing_left.outer_race': [0.1]}},
     "sweep.fault.bearing_left.outer_race: unknown parameter"),
    ({'base': {'duration_s': 1}, 'sweep': {FAULT: [0.0, 0.7]}}, f'sweep.{FAULT}[1]: 0.7 mm is above the maximum'),
    ({'base': {'duration_s': 1}, 'sweep': {'excitation.track_irregularity': ['bumpy']}},
     'sweep.excitation.track_irregularity[0]: must be one of none|german_low|german_high'),
    ({'base': {'speed_rpm': 1000}}, 'base.duration_s: required'),
    ({'base': {'duration_s': 1}, 'seeds': 0}, 'seeds: must be >= 1'),
    ({'base': {'duration_s': 1}, 'sweep': {'torque_nm': {'start': 0, 'stop': 10}}}, 'sweep.torque_nm: a range is'),
    ({'base': {'duration_s': 1}, 'swep': {}}, 'swep: unknown key'),
    ({'base': {'duration_s': 1, 'fault_onset_s': 2}}, 'fault_onset_s: 2.0 s is not before duration_s'),
    ({'base': {'scenario': 'no_such_scenario.yaml'}}, 'base.scenario: '),
    ({'base': {'duration_s': 0.5}, 'outputs': ['windows'], 'window_s': 1.0},
     'window_s: 1.0 s is longer than duration_s 0.5 s'),
    ({'base': {'duration_s': 0.5, 'sample_rate_hz': 10000}, 'outputs': ['windows'], 'window_s': 1e-6},
     'window_s: must be >= 0.0001 s (one sample at 10000 Hz), got 1e-06'),
    ({'base': {'duration_s': 1, 'config': 'nowhere.yaml'}}, 'config:'),
    # the run options share the limits of `simulate` (config.limits): a 10 Hz run diverged in every worker,
    # a 1e5 s run or a 1e8-sample block ran unbounded instead of being refused before anything ran
    ({'base': {'duration_s': 1, 'sample_rate_hz': 10}}, 'base.sample_rate_hz: must be >= 100 Hz (output sample rate)'),
    ({'base': {'duration_s': 1}, 'sweep': {'sample_rate_hz': [20000, 2e6]}},
     'sweep.sample_rate_hz[1]: must be <= 1000000 Hz (output sample rate)'),
    ({'base': {'duration_s': 1, 'block_size': 100_000_000}}, 'base.block_size: must be <= 100000 (samples per block)'),
    ({'base': {'duration_s': 100_000}}, 'base.duration_s: must be <= 3600 s (simulated time of one offline run'),
])
def test_bad_spec_names_the_field(spec, field):
    with pytest.raises(SpecError) as info:
        parse_spec(spec, str(ROOT / 'spec.yaml'))
    assert str(info.value).startswith(field) and '\n' not in str(info.value)


def test_bad_spec_from_the_command_is_one_line(tmp_path):
    spec = _write_spec(tmp_path / 'spec.yaml', {'base': {'duration_s': 1}, 'sweep': {'speed_rpm': [100, -5]}})
    res = _dataset(spec, tmp_path / 'out', timeout=120)
    assert res.returncode == 2 and res.stdout == ''
    assert res.stderr.strip() == f'loco-vib dataset: {spec}: sweep.speed_rpm[1]: -5 rpm is below the minimum 0 rpm'
    assert not (tmp_path / 'out').exists()


def test_spec_expansion_ranges_seeds_and_content_ids(tmp_path):
    spec = parse_spec({'base': {'duration_s': 1}, 'sweep': {'torque_nm': {'start': 1000, 'stop': 2000, 'num': 3},
                                                             'speed_rpm': {'start': 1000, 'stop': 1500, 'step': 250}},
                       'seeds': [3, 5]}, str(tmp_path / 's.yaml'))
    assert len(spec.runs) == 18
    assert sorted({r.swept['torque_nm'] for r in spec.runs}) == [1000, 1500, 2000]
    assert sorted({r.swept['speed_rpm'] for r in spec.runs}) == [1000, 1250, 1500]
    assert {r.seed for r in spec.runs} == {3, 5} and len({r.id for r in spec.runs}) == 18
    # the id follows the config's content, not its file name or formatting
    text = (ROOT / 'config' / 'crh_default.yaml').read_text()
    (tmp_path / 'a.yaml').write_text(text)
    (tmp_path / 'b.yaml').write_text('# a comment\n' + text)
    data = yaml.safe_load(text)
    data['operating']['torque'] = float(data['operating']['torque']) + 1.0 if 'torque' in data.get('operating', {}) \
        else pytest.fail('crh_default.yaml has no operating.torque')
    (tmp_path / 'c.yaml').write_text(yaml.safe_dump(data))
    ids = [parse_spec({'base': {'duration_s': 1, 'config': n}}, str(tmp_path / 's.yaml')).runs[0].id
           for n in ('a.yaml', 'b.yaml', 'c.yaml')]
    assert ids[0] == ids[1] != ids[2]
    # every fault-severity parameter of the settings table is a label; a defect width or a polygon order is not
    for s in FAULT_SPECS:
        (run,) = parse_spec({'base': {'duration_s': 1, s.name: s.max}}, str(tmp_path / 's.yaml')).runs
        _, location, _ = s.name.split('.', 2)
        kind = fault_kind(s.name)
        if s.name.endswith(FAULT_SHAPE_SUFFIXES):
            assert run.labels['fault_kind'] == 'none'
        else:
            assert (run.labels['fault_kind'], run.labels['fault_location'], run.labels['fault_severity']) == \
                (kind, location, s.max)


def test_a_failing_run_is_recorded_with_its_error_and_the_sweep_goes_on(tmp_path):
    # The second machine calls the right axle box 'axlebox_right': a bearing_right fault has no
    # component there, which only building the model (on the worker) finds out.
    text = (ROOT / 'config' / 'crh_default.yaml').read_text()
    (tmp_path / 'good.yaml').write_text(text)
    (tmp_path / 'renamed.yaml').write_text(text.replace('name: bearing_right', 'name: axlebox_right')
                                           .replace('component: bearing_right', 'component: axlebox_right'))
    spec = _write_spec(tmp_path / 'spec.yaml', {
        'base': {'duration_s': 0.5, 'fault.bearing_right.inner_race_depth_mm': 0.05},
        'sweep': {'config': ['good.yaml', 'renamed.yaml']}, 'retries': 1})
    out = tmp_path / 'out'
    res = _dataset(spec, out, '--workers', '1')
    assert res.returncode == 1, res.stderr
    assert '1 ran, 1 failed' in res.stdout
    rows = {r['config']: r for r in _manifest(out)}
    assert rows['good.yaml']['status'] == 'done' and rows['renamed.yaml']['status'] == 'failed'
    assert rows['renamed.yaml']['error'] == \
        "SettingError: fault.bearing_right.inner_race_depth_mm: no component 'bearing_right' in this machine"
    assert rows['renamed.yaml']['bag'] == '' and not (out / 'runs' / rows['renamed.yaml']['id']).exists()
    assert float(rows['renamed.yaml']['wall_s']) > 0
    res = _dataset(spec, out, '--workers', '1')           # the failed run is tried again, the good one is not
    assert res.returncode == 1 and '1 already done, 0 ran, 1 failed' in res.stdout


SCENARIO = """name: growth
duration_s: 1.0
initial: {speed_rpm: 3200, torque_nm: 2000}
events:
  - {at_s: 0.5, ramp: {fault.bearing_left.outer_race_depth_mm: 0.1}, over_s: 0.4}
"""


def test_scenario_base_plays_the_file_with_swept_initial_values_and_labels_its_faults(tmp_path):
    (tmp_path / 'growth.yaml').write_text(SCENARIO)
    spec = parse_spec({'base': {'scenario': 'growth.yaml'}, 'sweep': {'torque_nm': [1500, 2500]}, 'seeds': 1},
                      str(tmp_path / 'spec.yaml'))
    assert len(spec.runs) == 2 and len({r.id for r in spec.runs}) == 2
    for run in spec.runs:
        assert run.labels['fault_kind'] == 'outer_race' and run.labels['fault_location'] == 'bearing_left'
        assert run.labels['fault_severity'] == 0.1 and run.labels['fault_onset_s'] == 0.5
        assert run.task['options']['duration_s'] == 1.0          # the file's duration
        assert run.key['scenario']['initial']['torque_nm'] == run.swept['torque_nm']
    with pytest.raises(SpecError, match=r'fault.bearing_left.outer_race_depth_mm: driven by the events'):
        parse_spec({'base': {'scenario': 'growth.yaml'}, 'sweep': {FAULT: [0.0, 0.1]}}, str(tmp_path / 'spec.yaml'))
    # one run end to end: the bag's ground truth follows the scenario's ramp, the torque is the swept one
    _write_spec(tmp_path / 'one.yaml', {'base': {'scenario': 'growth.yaml', 'torque_nm': 2500}, 'seeds': 1})
    res = _dataset(tmp_path / 'one.yaml', tmp_path / 'out', '--workers', '1')
    assert res.returncode == 0, res.stderr + res.stdout
    (row,) = _manifest(tmp_path / 'out')
    assert row['status'] == 'done' and row['fault_kind'] == 'outer_race' and float(row['fault_onset_s']) == 0.5
    msgs = _rosbags_decode(tmp_path / 'out' / 'runs' / row['id'])
    depths = [float({kv.key: kv.value for kv in s.values}[FAULT]) for d in msgs['/diagnostics'] for s in d.status
              if s.name.endswith(': faults')]
    assert depths[0] == 0.0 and abs(depths[-1] - 0.1) < 1e-9, depths


def test_a_swept_sensor_fault_is_labelled_and_switches_on_at_fault_onset_s(tmp_path):
    """A sweep of sensor.bearing_left.gain used to label every run 'none' (no onset) and to apply the gain
    from 0 s, fault_onset_s notwithstanding. Its runs are labelled like a mechanical fault's, the nominal
    gain 1 alone being healthy and a dead channel's 0 a fault, and the bag's truth has the onset asked for."""
    from loco_vib.dataset.runner import _simulate
    from loco_vib.score import read_truth
    spec = parse_spec({'base': {'duration_s': 1.0, 'fault_onset_s': 0.5, 'sensor.wheel_left.bias_m_s2': 0.0},
                       'sweep': {'sensor.bearing_left.gain': [1.0, 0.0, 2.0]}}, str(tmp_path / 's.yaml'))
    labels = {r.swept['sensor.bearing_left.gain']: r.labels for r in spec.runs}
    assert labels[1.0] == {'fault_kind': 'none', 'fault_location': '', 'fault_severity': 0.0, 'fault_unit': '',
                           'fault_onset_s': None}
    for gain in (0.0, 2.0):
        assert labels[gain] == {'fault_kind': 'gain', 'fault_location': 'bearing_left', 'fault_severity': gain,
                                'fault_unit': '1', 'fault_onset_s': 0.5}
    (run,) = [r for r in spec.runs if r.swept['sensor.bearing_left.gain'] == 2.0]
    _simulate(run.task, str(tmp_path / 'bag'))
    (ep,) = read_truth(str(tmp_path / 'bag')).episodes
    assert (ep.location, ep.kind, ep.onset_s, ep.severities[-1]) == ('bearing_left', 'gain', 0.5, 2.0)
    # in a scenario base, a sensor event is a fault event: its time is the onset
    (tmp_path / 'sc.yaml').write_text('name: s\nduration_s: 1.0\nevents:\n'
                                      '  - {at_s: 0.2, set: {sensor.bearing_left.gain: 1.0}}\n'
                                      '  - {at_s: 0.6, set: {sensor.wheel_right.bias_m_s2: -2.0}}\n')
    (run,) = parse_spec({'base': {'scenario': 'sc.yaml'}}, str(tmp_path / 's.yaml')).runs
    assert (run.labels['fault_kind'], run.labels['fault_location'], run.labels['fault_severity'],
            run.labels['fault_onset_s']) == ('bias', 'wheel_right', -2.0, 0.6)
