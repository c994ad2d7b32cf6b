"""What a second outside user (a ROS 2 pipeline team's first week, n43) ran into, each failing before its fix.

- `replay --clock` offered /clock as reliable *volatile*, while the simulator's /clock (and the topic
  catalogue, README: "reliable, transient-local") is transient-local: a subscriber written for the
  live simulator's clock got "incompatible QoS" and no time from the replay.
- A YAML key given twice (`duration_s: 2` then `duration_s: 3`) was taken silently, the last one
  winning, in scenario files, machine files, dataset SPECs and score mapping files.
- The score mapping file was read by a second YAML reader; `status_name: 5` said "missing", and a
  `key: level` entry with a value the level never takes (`alarm: [erorr]`) was accepted and never matched.
"""
import time
from pathlib import Path

import pytest

import cli_process

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / 'bags' / 'sample'
DOMAIN = 61


def one_line(r, command):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert 'Traceback' not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'loco-vib {command}: '), r.stderr
    return lines[0]


# --- the replay's /clock ------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def graph():
    from ros_harness import RosGraph
    with RosGraph(domain_id=DOMAIN) as g:
        yield g


def test_replay_clock_is_offered_as_the_simulators(graph):
    """A subscriber with the QoS the README gives the simulator's /clock (reliable, transient-local)
    receives the replay's clock, and the offer is that QoS."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    clock = graph.subscribe('/clock', Clock, qos=QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
    proc = graph.start(['replay', '--ros-args', '-p', f'bag:={SAMPLE}', '-p', 'publish_clock:=true',
                        '-p', 'topics:=[/loco_vib/shaft_speeds]', '-p', 'wait_for_subscribers_s:=20.0'],
                       name='replay_clock')
    graph.wait_for_topic('/clock', timeout=60, process=proc)
    offers = [i.qos_profile for i in graph.node.get_publishers_info_by_topic('/clock')]
    assert [(q.reliability, q.durability) for q in offers] == \
        [(ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)]
    ticks = clock.wait_for(5, timeout=60, process=proc)
    t0 = 1_700_000_000                                   # the sample bag's first stamp, s
    assert all(t0 <= c.clock.sec <= t0 + 5 for c in ticks)
    proc.stop()
    clock.destroy()


# --- duplicate keys -----------------------------------------------------------------------------------

def test_a_key_given_twice_is_one_line_naming_it(tmp_path):
    from loco_vib.config import ConfigError
    from loco_vib.config.loader import read_yaml_file
    scenario = tmp_path / 'dup.yaml'
    scenario.write_text('name: t\nduration_s: 2\nevents: []\nduration_s: 3\n')
    r = cli_process.run_cli('simulate', '--scenario', scenario, '--quiet', '--out', tmp_path / 'bag', timeout=300)
    line = one_line(r, 'simulate')
    assert line == f"loco-vib simulate: {scenario}: not valid YAML (line 4, column 1): duplicate key 'duration_s'"
    assert not (tmp_path / 'bag').exists()
    nested = tmp_path / 'nested.yaml'                   # also inside a nested mapping (a flow mapping here)
    nested.write_text('base: {duration_s: 1, speed_rpm: 100, speed_rpm: 200}\n')
    with pytest.raises(ConfigError, match=r"line 1, column \d+\): duplicate key 'speed_rpm'"):
        read_yaml_file(nested)
    spec = tmp_path / 'spec.yaml'
    spec.write_text('base: {duration_s: 0.1}\nseeds: 1\nseeds: 2\n')
    line = one_line(cli_process.run_cli('dataset', spec, '--out', tmp_path / 'ds', timeout=300), 'dataset')
    assert line.endswith("not valid YAML (line 3, column 1): duplicate key 'seeds'")
    ok = tmp_path / 'ok.yaml'                             # the same key in two mappings is no duplicate
    ok.write_text('a: {x: 1}\nb: {x: 2}\n')
    assert read_yaml_file(ok) == {'a': {'x': 1}, 'b': {'x': 2}}


# --- the score mapping file -------------------------------------------------------------------------

@pytest.mark.parametrize('text, message', [
    ('status_name: 5\nfaults: {outer_race: {key: bpfo.state}}\n',
     'status_name: must be a string with {point}, got 5'),
    ('status_name: "p: {point}"\nfaults: {flat: {key: level, alarm: [erorr]}}\n',
     "faults.flat.alarm: 'erorr' is no status level (key level is one of ok, warn, error, stale)"),
    ('status_name: "p: {point}"\nfaults: {outer_race: {key: a}}\nfaults: {outer_race: {key: b}}\n',
     "not valid YAML (line 3, column 1): duplicate key 'faults'"),
    ('status_name: "p: {point}"\nfaults:\n\t- x\n',
     'not valid YAML (line 3, column 1): found character'),
])
def test_mapping_file_mistakes_are_one_line(tmp_path, text, message):
    mapping = tmp_path / 'map.yaml'
    mapping.write_text(text)
    r = cli_process.run_cli('score', SAMPLE, '--pipeline', mapping, timeout=300)
    line = one_line(r, 'score')
    assert line.startswith(f'loco-vib score: {mapping}: ') and message in line, line


def test_mapping_file_level_values_are_read_as_the_level():
    from loco_vib.score.mapping import mapping_from_dict
    m = mapping_from_dict({'status_name': 'p: {point}', 'faults': {'flat': {'key': 'level', 'warn': ['WARN'],
                                                                             'alarm': ['error', 'stale']}}})
    assert [m.faults['flat'].state({'level': lv}) for lv in (0, 1, 2, 3)] == ['ok', 'warn', 'alarm', 'alarm']


# --- scenario names that are the simulator node's own parameters ---------------------------------------

@pytest.mark.parametrize('name, value, message', [
    ('sample_rate_hz', 10000.0, 'initial.sample_rate_hz: read-only (start-up) parameter of the simulator, '
                                'cannot be scripted'),
    ('real_time_factor', 0.0, 'initial.real_time_factor: a parameter of the simulator node, not a simulation '
                              'setting; cannot be scripted'),
    ('seed', 3, "(the file's top-level seed sets the seed)"),
    ('speed_rmp', 1.0, 'initial.speed_rmp: unknown setting'),
])
def test_scenario_names_a_node_parameter(name, value, message):
    """`loco-vib param list` shows sample_rate_hz, real_time_factor and seed beside the settings; a
    scenario naming them was told "unknown setting (see `loco-vib param list` ...)", and the README's
    "read-only settings" were never reported as such."""
    from loco_vib.sim.scenario import ScenarioError, parse_scenario
    with pytest.raises(ScenarioError) as info:
        parse_scenario({'name': 't', 'duration_s': 1, 'initial': {name: value}})
    assert message in str(info.value) and '\n' not in str(info.value)


# --- a dataset sweep over an integer setting ------------------------------------------------------------

def test_dataset_range_of_an_integer_setting():
    """`{start: 18, stop: 24, step: 2.5}` on the polygon order was refused as "[0]: must be an integer,
    got 18.0" (the start, which is one); `{start: 18.0, stop: 24.0, step: 2.0}` was refused likewise."""
    from loco_vib.dataset.spec import SpecError, parse_spec
    order = 'fault.wheel_left.polygon_order'
    with pytest.raises(SpecError) as info:
        parse_spec({'base': {'duration_s': 1}, 'sweep': {order: {'start': 18, 'stop': 24, 'step': 2.5}}})
    assert str(info.value).endswith(f'sweep.{order}: the range gives 20.5, not an integer ({order} is an '
                                    'integer setting: give integer start, stop and step)'), info.value
    spec = parse_spec({'base': {'duration_s': 1}, 'sweep': {order: {'start': 18.0, 'stop': 24.0, 'step': 2.0}}})
    assert sorted(r.swept[order] for r in spec.runs) == [18, 20, 22, 24]
