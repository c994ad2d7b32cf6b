"""Scenario files: validation (one-line errors naming the place), the player's values against closed
forms, offline runs that follow the script (speeds from the bag's JointState, fault severity from the
faults status), bit-reproducibility, and a shortened copy of each shipped scenario."""
import copy
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from loco_vib.sim import settings as settings_table
from loco_vib.sim.scenario import ScenarioError, ScenarioPlayer, load_scenario, parse_scenario
from loco_vib.sim.settings import SettingSpec, SimulationSettings
from cli_process import run_cli

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / 'config' / 'scenarios'
SHIPPED = ('acceleration_run', 'outer_race_spall_growth', 'braking_wheel_flat', 'rough_track_section',
           'tooth_crack_growth', 'wheel_polygon_growth')
FS, BLOCK = 20000.0, 1000

ISSUE_EXAMPLE = {
    'name': 'outer_race_spall_growth', 'duration_s': 600, 'seed': 11,
    'initial': {'speed_rpm': 0, 'torque_nm': 0},
    'events': [
        {'at_s': 0, 'ramp': {'speed_rpm': 3200}, 'over_s': 40},
        {'at_s': 0, 'set': {'torque_nm': 4000}},
        {'at_s': 40, 'set': {'torque_nm': 1500}},
        {'at_s': 60, 'ramp': {'fault.bearing_left.outer_race_depth_mm': 0.15}, 'over_s': 400, 'law': 'exponential'},
        {'at_s': 300, 'set': {'excitation.track_irregularity': 'german_high'}},
        {'at_s': 360, 'set': {'excitation.track_irregularity': 'german_low'}},
        {'at_s': 540, 'ramp': {'speed_rpm': 0}, 'over_s': 50},
    ]}


def broken(path, value):
    """The issue's example with one place (a tuple path into the mapping) replaced by ``value``."""
    data = copy.deepcopy(ISSUE_EXAMPLE)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_issue_example_is_valid_and_its_values_are_converted():
    sc = parse_scenario(ISSUE_EXAMPLE)
    assert sc.name == 'outer_race_spall_growth' and sc.duration_s == 600.0 and sc.seed == 11
    assert sc.initial == {'speed_rpm': 0.0, 'torque_nm': 0.0} and isinstance(sc.initial['speed_rpm'], float)
    assert [e.kind for e in sc.events] == ['ramp', 'set', 'set', 'ramp', 'set', 'set', 'ramp']
    assert sc.parameters == {'speed_rpm', 'speed_ramp_rpm_per_s', 'torque_nm',
                             'fault.bearing_left.outer_race_depth_mm', 'excitation.track_irregularity'}


@pytest.mark.parametrize('path, value, needle', [
    (('events', 3, 'ramp', 'fault.bearing_left.outer_race_depth_mm'), 2,
     'events[3].ramp.fault.bearing_left.outer_race_depth_mm: 2 mm is above the maximum 0.5 mm'),
    (('events', 1, 'set', 'torque_nm'), -5, 'events[1].set.torque_nm: -5 N*m is below the minimum 0'),
    (('events', 2, 'set'), {'torque_nmm': 1}, 'events[2].set.torque_nmm: unknown setting'),
    (('initial', 'speed_rpm'), 'fast', "initial.speed_rpm: must be a number in rpm, got 'fast'"),
    (('events', 4, 'set', 'excitation.track_irregularity'), 'bumpy',
     "events[4].set.excitation.track_irregularity: must be one of none|german_low|german_high, got 'bumpy'"),
    (('events', 5, 'at_s'), 200, 'events[5].at_s: 200 s is before the previous event (300 s)'),
    (('events', 6, 'over_s'), 100, 'events[6].at_s: ramp ends at 640 s, past duration_s 600 s'),
    (('events', 6, 'at_s'), 700, 'events[6].at_s: ramp ends at 750 s, past duration_s 600 s'),
    (('events', 0, 'over_s'), KeyError, 'events[0].over_s: required for a ramp'),
    (('events', 1, 'over_s'), 3, 'events[1].over_s: only for ramp events'),
    (('events', 3, 'law'), 'cubic', "events[3].law: must be one of linear|exponential, got 'cubic'"),
    (('events', 4), {'at_s': 300, 'ramp': {'excitation.track_irregularity': 'german_high'}, 'over_s': 10},
     'events[4].ramp.excitation.track_irregularity: only real-valued settings can ramp (not a number); use set'),
    (('events', 4), {'at_s': 300, 'ramp': {'fault.wheel_left.polygon_order': 24}, 'over_s': 10},
     'events[4].ramp.fault.wheel_left.polygon_order: only real-valued settings can ramp (an integer); use set'),
    (('events', 2, 'at_s'), 10, 'events[2].set.torque_nm'),            # placeholder: replaced below
    (('events', 0, 'ramp', 'speed_rpm'), True, 'events[0].ramp.speed_rpm: must be a number in rpm, got True'),
    (('duration_s',), 0, 'duration_s: must be > 0, got 0'),
    (('duration_s',), KeyError, 'duration_s: required'),
    (('name',), KeyError, 'name: required'),
    (('seed',), 1.5, 'seed: must be an integer'),
    (('events',), {'at_s': 0}, 'events: must be a list'),
    (('events', 0), {'at_s': 0, 'set': {'speed_rpm': 1}, 'ramp': {'torque_nm': 1}, 'over_s': 1},
     "events[0]: needs exactly one of set or ramp, got ['set', 'ramp']"),
    (('events', 0, 'at'), 1, 'events[0].at: unknown key'),
    (('repeat',), 3, 'repeat: unknown key'),
    (('events', 0, 'over_s'), 0.1, 'events[0].ramp.speed_rpm: 0 -> 3200 rpm over 0.1 s needs 32000 rpm/s, '
                                    'above the maximum speed_ramp_rpm_per_s 20000 rpm/s'),
    (('events', 0, 'ramp', 'config'), 'x.yaml',
     'events[0].ramp.config: read-only (start-up) parameter of the simulator'),
])
def test_broken_scenarios_fail_with_one_line_naming_the_place(path, value, needle):
    data = broken(path, value)
    if needle == 'events[2].set.torque_nm':
        # a set during a ramp of the same setting: the ramp would be cut silently
        data['events'][2] = {'at_s': 10, 'set': {'speed_rpm': 100}}
        needle = 'events[2].set.speed_rpm: still ramping (events[0], until 40 s)'
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    text = str(err.value)
    assert needle in text and '\n' not in text, text


def test_file_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nduration_s: 10\nevents:\n  - {at_s: 0, set: {speed_rpm: 1}\n')
    with pytest.raises(ScenarioError, match=r'bad\.yaml: not valid YAML \(line \d+, column \d+\)') as err:
        load_scenario(bad)
    assert '\n' not in str(err.value)
    with pytest.raises(ScenarioError, match='missing.yaml: file not found'):
        load_scenario(tmp_path / 'missing.yaml')
    bad.write_text(yaml.safe_dump(broken(('events', 3, 'ramp', 'fault.bearing_left.outer_race_depth_mm'), 2)))
    with pytest.raises(ScenarioError) as err:
        load_scenario(bad)
    assert str(err.value) == (f'{bad}: events[3].ramp.fault.bearing_left.outer_race_depth_mm: '
                              '2 mm is above the maximum 0.5 mm')


def test_a_setting_added_to_the_table_is_scriptable_at_once(monkeypatch):
    """Scenarios take whatever the settings table holds (e.g. sensor.* parameters added later)."""
    spec = SettingSpec('sensor.test_gain', 1.0, 'test-only gain', '1', 0.5, 2.0)
    monkeypatch.setattr(settings_table, 'SETTING_SPECS', settings_table.SETTING_SPECS + (spec,))
    monkeypatch.setitem(settings_table.SPECS_BY_NAME, spec.name, spec)
    sc = parse_scenario({'name': 's', 'duration_s': 4, 'events': [
        {'at_s': 1, 'ramp': {'sensor.test_gain': 1.5}, 'over_s': 2}]})
    assert sc.events[0].values == {'sensor.test_gain': 1.5}
    with pytest.raises(ScenarioError, match=r'events\[0\]\.ramp\.sensor\.test_gain: 3 is above the maximum 2$'):
        parse_scenario({'name': 's', 'duration_s': 4, 'events': [
            {'at_s': 1, 'ramp': {'sensor.test_gain': 3}, 'over_s': 2}]})


def test_player_values_follow_the_laws_in_closed_form():
    sc = parse_scenario({'name': 's', 'duration_s': 20, 'initial': {'torque_nm': 1000},
                         'events': [{'at_s': 2, 'ramp': {'torque_nm': 3000}, 'over_s': 8},
                                    {'at_s': 5, 'ramp': {'fault.gear.tooth_crack_loss': 0.5}, 'over_s': 10,
                                     'law': 'exponential', 'growth': 3},
                                    {'at_s': 12, 'set': {'excitation.mesh_stiffness_variation': False}}]})
    player = ScenarioPlayer(sc, SimulationSettings(), FS, BLOCK)
    for t in (0.0, 2.0, 4.5, 9.95, 10.0, 15.0):
        v = player.values_for_block(round(t / 0.05))
        assert v['torque_nm'] == pytest.approx(1000 + 2000 * min(max((t - 2) / 8, 0), 1), abs=1e-9)
        u = min(max((t - 5) / 10, 0), 1)
        crack = 0.5 * (math.exp(3 * u) - 1) / (math.exp(3) - 1)
        assert v.get('fault.gear.tooth_crack_loss', 0.0) == pytest.approx(crack, abs=1e-12)
        assert v.get('excitation.mesh_stiffness_variation', True) is (t < 12)
    assert player.n_blocks == 400 and player.finished(400) and not player.finished(399)
    assert player.values_for_block(10 ** 6) == player.values_for_block(400)     # holds the final state


def test_speed_ramp_becomes_the_motor_set_point_and_rate():
    sc = parse_scenario({'name': 's', 'duration_s': 30, 'initial': {'speed_rpm': 0},
                         'events': [{'at_s': 1, 'ramp': {'speed_rpm': 3600}, 'over_s': 9},
                                    {'at_s': 20, 'ramp': {'speed_rpm': 1000}, 'over_s': 5, 'law': 'exponential'},
                                    {'at_s': 25, 'set': {'speed_rpm': 2000}}]})
    base = SimulationSettings()
    player = ScenarioPlayer(sc, base, FS, BLOCK)
    assert player.values_for_block(0) == {'speed_rpm': 0.0, 'speed_ramp_rpm_per_s': 500.0}
    assert player.values_for_block(20) == {'speed_rpm': 3600.0, 'speed_ramp_rpm_per_s': 400.0}
    assert player.values_for_block(100) == {'speed_rpm': 3600.0, 'speed_ramp_rpm_per_s': 400.0}
    assert player.values_for_block(300) == {'speed_rpm': 3600.0, 'speed_ramp_rpm_per_s': 500.0}  # between ramps
    # exponential: the chord of each block, ending on the curve
    k = 450
    v = player.values_for_block(k)
    curve = lambda t: 3600 - 2600 * math.expm1(4 * (t - 20) / 5) / math.expm1(4)
    assert v['speed_rpm'] == pytest.approx(curve((k + 1) * 0.05))
    assert v['speed_ramp_rpm_per_s'] == pytest.approx(abs(curve((k + 1) * 0.05) - curve(k * 0.05)) / 0.05)
    # after the speed ramps, set-points are followed at the motor's base rate again
    assert player.values_for_block(520) == {'speed_rpm': 2000.0, 'speed_ramp_rpm_per_s': base['speed_ramp_rpm_per_s']}


def test_linear_speed_ramp_rate_is_the_ramp_slope():
    sc = parse_scenario({'name': 's', 'duration_s': 50, 'initial': {'speed_rpm': 0},
                         'events': [{'at_s': 0, 'ramp': {'speed_rpm': 3200}, 'over_s': 40}]})
    v = ScenarioPlayer(sc, SimulationSettings(), FS, BLOCK).values_for_block(10)
    assert v == {'speed_rpm': 3200.0, 'speed_ramp_rpm_per_s': 80.0}


def test_shortened_and_lengthened_runs():
    sc = parse_scenario(ISSUE_EXAMPLE)
    short = ScenarioPlayer(sc.with_duration(50), SimulationSettings(), FS, BLOCK)
    assert short.n_blocks == 1000
    assert short.values_for_block(999)['torque_nm'] == 1500.0
    assert short.values_for_block(10 ** 6) == short.values_for_block(1000)
    with pytest.raises(ScenarioError, match='--duration: must be > 0'):
        sc.with_duration(-1)


def test_every_shipped_scenario_is_valid_and_at_most_ten_minutes():
    files = sorted(p.stem for p in SCENARIOS.glob('*.yaml'))
    assert files == sorted(SHIPPED)
    for name in SHIPPED:
        sc = load_scenario(SCENARIOS / f'{name}.yaml')
        assert sc.name == name and 0 < sc.duration_s <= 600 and sc.description


def test_setup_installs_the_shipped_scenarios():
    text = (ROOT / 'setup.py').read_text()
    assert "glob('config/scenarios/*.yaml')" in text and "'config', 'scenarios'" in text


# --- offline runs ---------------------------------------------------------------------------------
class MemorySink:
    """Sink for run_offline keeping the blocks and statuses (what a bag would get)."""

    def __init__(self):
        self.blocks, self.statuses = [], []

    def write_block(self, stamp_ns, end_ns, blk):
        self.blocks.append((stamp_ns, blk))

    def write_statuses(self, stamp_ns, statuses):
        self.statuses.append((stamp_ns, statuses))


def _simulator():
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator
    return TransmissionSimulator(load_config(default_config_path()), sample_rate_hz=FS)


def _status_values(statuses, suffix):
    return [dict(s['values'], message=s['message']) for s in statuses if s['name'].endswith(suffix)][0]


def time_scaled(name, duration_s):
    """A shipped scenario with every time scaled so that it lasts ``duration_s`` (all its events play)."""
    data = yaml.safe_load((SCENARIOS / f'{name}.yaml').read_text())
    f = duration_s / data['duration_s']
    data['duration_s'] = duration_s
    for e in data['events']:
        e['at_s'] *= f
        if 'over_s' in e:
            e['over_s'] *= f
    return parse_scenario(data, source=f'{name} x{f:.3g}')


@pytest.mark.parametrize('name', SHIPPED)
def test_shortened_copy_of_each_shipped_scenario_plays_its_script(name):
    from loco_vib.sim.run import run_offline
    sc = time_scaled(name, 3.0)
    sim = _simulator()
    sink = MemorySink()
    summary = run_offline(sim, sc, sink, block_size=BLOCK, seed=sc.seed)
    assert summary['blocks'] == 60 and len(sink.blocks) == 60
    player = ScenarioPlayer(sc, _simulator().settings, FS, BLOCK)
    final = player.values_for_block(59)
    for key, value in final.items():                                # the last block has the script's values
        assert sim.settings[key] == (pytest.approx(value) if isinstance(value, float) else value), key
    for _, blk in sink.blocks:
        for a in blk.accel.values():
            assert np.all(np.isfinite(a)) and np.abs(a).max() < 1e4
    truth = [_status_values(s, ': faults') for _, s in sink.statuses]
    scen = [_status_values(s, ': scenario') for _, s in sink.statuses]
    assert len(truth) == 4 and scen[-1]['state'] == 'finished' and scen[0]['name'] == name
    growth = {'outer_race_spall_growth': 'fault.bearing_left.outer_race_depth_mm',
              'tooth_crack_growth': 'fault.gear.tooth_crack_loss',
              'wheel_polygon_growth': 'fault.wheel_left.polygon_amplitude_mm'}.get(name)
    if growth:
        sev = [float(v[growth]) for v in truth]
        assert sev[0] == 0.0 < sev[1] < sev[2] < sev[3] and sev[3] == pytest.approx(final[growth])
        # the status carries the value the script has at the status' time (the block before its stamp)
        for (stamp, _), v in zip(sink.statuses, truth):
            k = round(stamp / (BLOCK / FS * 1e9)) - 1
            assert float(v[growth]) == pytest.approx(player.values_for_block(k).get(growth, 0.0), rel=1e-8)


def test_simulate_scenario_bag_follows_the_ramps_and_faults_and_is_bit_reproducible(tmp_path):
    """`loco-vib simulate --scenario`: JointState speeds on the ramp (and settled), growing severity in
    the bag's faults status, the same bytes again for the same file and seed, other samples for another."""
    scenario = tmp_path / 'ramp.yaml'
    scenario.write_text(yaml.safe_dump({
        'name': 'ramp_test', 'duration_s': 3.0, 'seed': 5, 'initial': {'speed_rpm': 0, 'torque_nm': 3000},
        'events': [{'at_s': 0.0, 'ramp': {'speed_rpm': 1800}, 'over_s': 1.5},
                   {'at_s': 0.5, 'ramp': {'fault.bearing_right.outer_race_depth_mm': 0.2}, 'over_s': 2.0,
                    'law': 'exponential'}]}))

    def simulate(out, *extra):
        res = run_cli('simulate', '--scenario', scenario, '--quiet', '--start-time-ns', '0', '--out', out, *extra)
        assert res.returncode == 0, res.stderr
        return res.stdout

    assert 'scenario ramp_test seed 5' in simulate(tmp_path / 'a')
    ts = get_typestore(Stores.ROS2_JAZZY)

    def read(path):
        out = {}
        with Reader(path) as reader:
            for conn, t, raw in reader.messages():
                out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype), raw))
        return out

    a = read(tmp_path / 'a')
    speeds = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.velocity[0] * 30 / math.pi)
              for _, m, _ in a['/loco_vib/shaft_speeds']]
    assert len(speeds) == 60
    for t, rpm in speeds:
        ideal = 1800 * min(t / 1.5, 1.0)
        assert rpm == pytest.approx(ideal, rel=0.01, abs=1e-6), t
    faults = [(t, s) for t, d, _ in a['/diagnostics'] for s in d.status if s.name.endswith(': faults')]
    assert [t for t, _ in faults] == [50_000_000, 1_000_000_000, 2_000_000_000, 3_000_000_000]
    depth = [float({kv.key: kv.value for kv in s.values}['fault.bearing_right.outer_race_depth_mm'])
             for _, s in faults]
    assert depth[0] == 0.0 < depth[1] < depth[2] < depth[3] == pytest.approx(0.2)
    assert 'bearing_right.outer_race_depth_mm=' in faults[-1][1].message
    scen = [s for _, d, _ in a['/diagnostics'] for s in d.status if s.name.endswith(': scenario')]
    assert 'ramp_test' in scen[0].message and len(scen) == 4

    simulate(tmp_path / 'b')
    simulate(tmp_path / 'c', '--seed', '6', '--duration', '1')
    b, c = read(tmp_path / 'b'), read(tmp_path / 'c')
    topic = '/loco_vib/accel/bearing_right'
    assert [raw for _, _, raw in a[topic]] == [raw for _, _, raw in b[topic]]
    assert len(c[topic]) == 20 and c[topic][0][2] != a[topic][0][2]


def test_simulate_refuses_a_broken_scenario_and_mixed_options(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(broken(('events', 3, 'ramp', 'fault.bearing_left.outer_race_depth_mm'), 2)))
    res = run_cli('simulate', '--quiet', '--out', tmp_path / 'o', '--scenario', bad, timeout=120)
    assert res.returncode != 0
    assert res.stderr.strip().splitlines()[-1].endswith(
        'events[3].ramp.fault.bearing_left.outer_race_depth_mm: 2 mm is above the maximum 0.5 mm')
    res = run_cli('simulate', '--quiet', '--out', tmp_path / 'o', '--scenario', SCENARIOS / 'acceleration_run.yaml',
                  '--speed-rpm', '100', timeout=120)
    assert res.returncode != 0 and '--speed-rpm: cannot be combined with --scenario' in res.stderr
    assert not (tmp_path / 'o').exists()


def test_standstill_and_crawl_to_full_speed_without_divergence():
    """Speed 0 held, then 0 -> 4500 rpm (fast, so the run stays short) and the same run again: identical."""
    from loco_vib.sim.run import run_offline
    sc = parse_scenario({'name': 'crawl', 'duration_s': 3.0, 'initial': {'speed_rpm': 0, 'torque_nm': 4500},
                         'events': [{'at_s': 1.0, 'ramp': {'speed_rpm': 4500}, 'over_s': 1.5}]})
    runs = []
    for _ in range(2):
        sink = MemorySink()
        run_offline(_simulator(), sc, sink, block_size=BLOCK, seed=3)
        runs.append(sink.blocks)
    speeds = np.concatenate([blk.shaft_speed_rad_s['motor_shaft'] for _, blk in runs[0]]) * 30 / math.pi
    t = np.arange(len(speeds)) / FS
    ideal = 4500 * np.clip((t - 1.0) / 1.5, 0, 1)
    assert np.max(np.abs(speeds - ideal)) < 1e-6 * 4500
    assert np.all(speeds[:20000] == 0.0)
    for (_, x), (_, y) in zip(*runs):
        for p in x.accel:
            assert np.array_equal(x.accel[p], y.accel[p])
    standstill = np.concatenate([blk.accel['bearing_left'] for _, blk in runs[0][:20]])
    assert np.all(np.isfinite(standstill)) and np.std(standstill[:, 2]) > 0      # random force still acts
