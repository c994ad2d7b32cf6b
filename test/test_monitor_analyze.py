"""`loco-vib analyze` over a bag written with loco_vib.bag from independent synthetic signals."""
import json

import numpy as np
import pytest

from loco_vib import cli
from loco_vib.bag import BagWriter
from loco_vib.topics import cdr
from loco_vib.monitor import BAND_NAMES
from loco_vib.monitor.synthetic import Fault, synthesize

FS = 20000.0
BLOCK = 1000
T0 = 1_765_000_000_000_000_000


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'run1'
    faulty = synthesize(5.0, FS, 3200, faults=[Fault('inner_race', 0.3)], snr_db=-8, seed=11)
    healthy = synthesize(5.0, FS, 3200, seed=12)
    with BagWriter(str(path)) as w:
        w.add_topic('/loco_vib/accel/bearing_left', 'sensor_msgs/msg/PointCloud2')
        w.add_topic('/loco_vib/accel/bearing_right', 'sensor_msgs/msg/PointCloud2')
        w.add_topic('/loco_vib/shaft_speeds', 'sensor_msgs/msg/JointState')
        wm, wa = faulty.speeds['motor_shaft'][0], faulty.speeds['axle'][0]
        for k in range(faulty.t.size // BLOCK):
            st = T0 + int(round(k * BLOCK / FS * 1e9))
            sl = slice(k * BLOCK, (k + 1) * BLOCK)
            w.write('/loco_vib/shaft_speeds', cdr.encode_joint_state(
                st, ['motor_shaft', 'axle'], [wm * k * BLOCK / FS, -wa * k * BLOCK / FS], [wm, -wa], [0, 0]), st)
            w.write('/loco_vib/accel/bearing_left', cdr.encode_accel_block('bearing_left', st, FS, faulty.accel[sl]), st)
            raw = cdr.encode_accel_block('bearing_right', st, FS, healthy.accel[sl])
            if k == 40:
                raw = raw[:len(raw) // 2]                    # a truncated (malformed) record
            w.write('/loco_vib/accel/bearing_right', raw, st)
    return str(path)


def test_json_report(bag, capsys):
    assert cli.main(['analyze', bag, '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    left, right = doc['points']['bearing_left'], doc['points']['bearing_right']
    assert left['evaluated'] >= 7
    assert left['bands']['bearing_inner_race']['state_final'] in ('warn', 'alarm')
    assert left['bands']['bearing_inner_race']['detected_fraction'] >= 0.8
    assert left['bands']['bearing_inner_race']['freq_hz'] == pytest.approx(115.9, rel=0.02)
    assert left['speed_rpm'] == pytest.approx(3200, rel=2e-4)
    assert left['level_final'] in ('warn', 'alarm')
    # the skipped record is a 50 ms hole in the stream: the sensor check reports it (dropout, warn)
    # for one window length, the bands stay ok
    assert right['level_worst'] == 'warn' and right['level_final'] == 'ok'
    assert list(right['sensor']['faults']) == ['dropout'] and right['sensor']['state_final'] == 'ok'
    assert right['sensor']['faults']['dropout']['first_s'] == pytest.approx(2.5, abs=0.5)
    assert left['sensor'] == {'state_final': 'ok', 'state_worst': 'ok', 'faults': {}, 'fault_final': 'none'}
    assert right['malformed_blocks'] == 1
    assert all(right['bands'][b]['state_worst'] == 'ok' for b in BAND_NAMES)
    assert right['bands']['gear_mesh']['level'] == pytest.approx(2.0, rel=0.02)


def test_table_and_plots(bag, tmp_path, capsys):
    out = tmp_path / 'plots'
    assert cli.main(['analyze', bag, '--plot', str(out), '--points', 'bearing_left']) == 0
    text = capsys.readouterr().out
    assert 'bearing_left' in text and 'bearing_right' not in text.split('plots:')[0]
    row = next(line for line in text.splitlines() if line.strip().startswith('bearing_inner_race'))
    assert row.split()[-2] in ('warn', 'alarm')
    for kind in ('spectrum', 'envelope', 'spectrogram'):
        png = out / f'bearing_left_{kind}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_user_errors(tmp_path, capsys):
    assert cli.main(['analyze', str(tmp_path / 'nope')]) == 2
    assert 'no such bag' in capsys.readouterr().err
    empty = tmp_path / 'empty'
    with BagWriter(str(empty)) as w:
        w.add_topic('/other', 'sensor_msgs/msg/JointState')
        w.write('/other', cdr.encode_joint_state(T0, ['a'], [0.0], [1.0], [0.0]), T0)
    assert cli.main(['analyze', str(empty)]) == 2
    assert 'no acceleration topics' in capsys.readouterr().err
    assert cli.main(['analyze', str(empty), '--pfa', '0.9']) == 2
    _ = np


def test_broken_config_stops_the_run_with_one_line(bag, tmp_path, capsys):
    """The catalogue is read when a point's first block arrives: a broken --config must end the
    run with its error, not turn every block into a malformed one."""
    from loco_vib.monitor import ConfigCatalogueError, analyze_bag
    broken = tmp_path / 'broken.yaml'
    broken.write_text('foo: [1\n')
    with pytest.raises(ConfigCatalogueError, match=f'^config {broken}: {broken}: not valid YAML'):
        analyze_bag(bag, config=str(broken))
    assert cli.main(['analyze', bag, '--config', str(broken)]) == 2
    out = capsys.readouterr()
    assert out.out == ''
    (line,) = out.err.strip().splitlines()
    assert line.startswith(f'loco-vib analyze: --config config {broken}: {broken}: not valid YAML (line 2')


def _sim_bag(out, depth, seconds, seed):
    from loco_vib.config.loader import default_config_path
    from loco_vib.sim.integrator import TransmissionSimulator
    sim = TransmissionSimulator.from_config_file(default_config_path(), sample_rate_hz=FS, seed=seed)
    sim.apply_settings(sim.settings.updated(**{'fault.bearing_left.outer_race_depth_mm': depth}))
    sim.reset(seed=seed)
    names = list(sim.shaft_names)
    with BagWriter(str(out)) as w:
        for p in sim.points:
            w.add_topic(f'/loco_vib/accel/{p}', 'sensor_msgs/msg/PointCloud2')
        w.add_topic('/loco_vib/shaft_speeds', 'sensor_msgs/msg/JointState')
        for _ in range(int(seconds * FS / BLOCK)):
            b = sim.step_block(BLOCK)
            st = T0 + int(round(b.t0_s * 1e9))
            w.write('/loco_vib/shaft_speeds', cdr.encode_joint_state(
                st, names, [b.shaft_angle_rad[n][0] for n in names], [b.shaft_speed_rad_s[n][0] for n in names],
                [0.0] * len(names)), st)
            for p in sim.points:
                w.write(f'/loco_vib/accel/{p}', cdr.encode_accel_block(p, st, FS, b.accel[p]), st)
    return str(out)


@pytest.mark.slow
def test_simulator_fault_against_its_healthy_twin(tmp_path, capsys):
    """End to end on the finite-element simulator: the healthy twin gives the baseline (its bearings
    show the varying-compliance BPFO comb of any clearance-loaded roller bearing), a second healthy
    run stays OK against it, the run with a 0.05 mm outer-race spall on the left bearing is flagged
    at bearing_outer_race."""
    healthy = _sim_bag(tmp_path / 'healthy', 0.0, 5.0, seed=1)
    twin = _sim_bag(tmp_path / 'healthy2', 0.0, 5.0, seed=2)
    faulty = _sim_bag(tmp_path / 'faulty', 0.05, 5.0, seed=1)
    base = tmp_path / 'baseline.json'
    common = ['--demod-band', 'resonance', '--json']
    assert cli.main(['analyze', healthy, *common, '--save-baseline', str(base)]) == 0
    capsys.readouterr()
    assert cli.main(['analyze', twin, *common, '--baseline', str(base)]) == 0
    ok = json.loads(capsys.readouterr().out)['points']
    assert cli.main(['analyze', faulty, *common, '--baseline', str(base)]) == 0
    bad = json.loads(capsys.readouterr().out)['points']
    for b in ('bearing_outer_race', 'bearing_inner_race', 'bearing_roller', 'bearing_cage'):
        assert ok['bearing_left']['bands'][b]['state_final'] == 'ok', b
    left = bad['bearing_left']['bands']
    assert left['bearing_outer_race']['state_final'] == 'alarm'
    assert left['bearing_outer_race']['freq_hz'] == pytest.approx(85.75, rel=0.01)
    assert left['bearing_outer_race']['level'] > 4 * ok['bearing_left']['bands']['bearing_outer_race']['level']


def test_sensor_check_limits_from_the_command_line(bag, capsys):
    """--sensor-check LIMIT=VALUE sets the node's sensor_check.<LIMIT> in analyze: with the check off
    the truncated record's dropout warn on bearing_right is gone; a value out of range ends the run
    with one line naming the option, the parameter and the limit."""
    assert cli.main(['analyze', bag, '--json', '--points', 'bearing_right', '--sensor-check', 'enabled=false']) == 0
    right = json.loads(capsys.readouterr().out)['points']['bearing_right']
    assert right['sensor']['faults'] == {} and right['level_worst'] == 'ok' and right['malformed_blocks'] == 1
    for item, message in (('spike_k=1', '--sensor-check sensor_check.spike_k: 1 is below the minimum 3'),
                          ('gain_ratio=true', '--sensor-check sensor_check.gain_ratio: must be a number, got True'),
                          ('spike_k', "--sensor-check 'spike_k': need LIMIT=VALUE, LIMIT one of "),
                          ('hf_band_fraction=0.3', "--sensor-check 'hf_band_fraction=0.3': need LIMIT=VALUE")):
        assert cli.main(['analyze', bag, '--sensor-check', item]) == 2
        out = capsys.readouterr()
        (line,) = out.err.strip().splitlines()
        assert out.out == '' and line.startswith(f'loco-vib analyze: {message}'), line
