"""What a second outside user (a ROS 2 pipeline team's first week, n43) ran into, each failing before its fix.

- `replay --clock` offered /clock as reliable *volatile*, while the simulator's /clock (and the topic
  catalogue, README: "reliable, transient-local") is transient-local: a subscriber written for the
  live simulator's clock got "incompatible QoS" and no time from the replay.
- A YAML key given twice (`duration_s: 2` then `duration_s: 3`) was taken silently, the last one
  winning, in scenario files, machine files, dataset SPECs and score mapping files.
- The score mapping file was read by a second YAML reader; `status_name: 5` said "missing", and a
  `key: level` entry with a value the level never takes (`alarm: [erorr]`) was accepted and never matched.
- A scenario naming a parameter of the simulator node (`sample_rate_hz`, `real_time_factor`, `seed`)
  was told "unknown setting (see `loco-vib param list`)", which lists them.
- A dataset range on an integer setting with a fractional step named its integer start as the culprit.
- `ros2 param set NODE speed_rpm 3000` (an INTEGER) was refused without naming the parameter.
- `simulator -p config:=FILE` with a broken file printed the exception's class name.
- `dataset --quiet` printed Dask's four-line port warning when another cluster held port 8787.
- The monitor named a dropout on a point whose first block came a tick after another point's.
- `analyze`/`score --sensor-check` took four internal limits the node has no parameter for.
"""
import time
from pathlib import Path

import pytest

import cli_process
from cli_process import one_line

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / 'bags' / 'sample'
DOMAIN = 61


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
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    clock = graph.subscribe('/clock', Clock, qos=QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
    # a subscriber on the played topic too, so that wait_for_subscribers_s ends at discovery, not after 20 s
    speeds = graph.subscribe('/loco_vib/shaft_speeds', JointState, qos=qos_profile_sensor_data)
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
    speeds.destroy()
    # its start line counts the messages it plays (it gave the whole bag's 485 for the one topic)
    from rosbags.rosbag2 import Reader
    with Reader(SAMPLE) as reader:
        n = sum(c.msgcount for c in reader.connections if c.topic == '/loco_vib/shaft_speeds')
        topics = len({c.topic for c in reader.connections})
    assert f'playing {SAMPLE}: 1 of {topics} topics, {n} messages' in proc.stderr, proc.stderr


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
                                'not a run-time setting; cannot be scripted'),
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


# --- `ros2 param set NODE speed_rpm 3000` --------------------------------------------------------------

def test_an_integer_for_a_double_parameter_is_taken_as_the_number(graph):
    """`ros2 param set /loco_vib_simulator speed_rpm 3000` sends an INTEGER; rclpy refused it with
    "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'" (naming no parameter). The
    number is meant; ranges still hold, and an integer parameter still refuses a double."""
    sim = graph.start(['simulator'], env={'LOCO_VIB_FAKE_SIM': '1'}, name='sim_int')
    graph.wait_for_service('/loco_vib_simulator/set_parameters', timeout=60, process=sim)
    (ok,) = graph.set_parameters('/loco_vib_simulator', {'speed_rpm': 3000})
    assert ok.successful, ok.reason
    value = graph.get_parameters('/loco_vib_simulator', ['speed_rpm'])['speed_rpm']
    assert value == 3000.0 and isinstance(value, float)
    (high,) = graph.set_parameters('/loco_vib_simulator', {'speed_rpm': 9000})
    assert not high.successful and 'speed_rpm' in high.reason and '4500' in high.reason, high.reason
    (order,) = graph.set_parameters('/loco_vib_simulator', {'fault.wheel_left.polygon_order': 22.5})
    assert not order.successful
    assert sim.alive
    sim.stop()


def test_simulator_with_a_broken_config_is_one_line(tmp_path):
    """`simulator --ros-args -p config:=FILE` with a broken file said `config FILE: ConfigError: FILE: ...`."""
    import os
    import subprocess
    import sys
    domain = DOMAIN + 1 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))
    text = (ROOT / 'config' / 'crh_default.yaml').read_text()
    broken = tmp_path / 'broken.yaml'
    broken.write_text(text.replace('materials:', 'materials:\n  extra_key: 1', 1))
    missing = tmp_path / 'missing.yaml'
    for path in (broken, missing):
        r = subprocess.run([str(Path(sys.prefix) / 'bin' / 'simulator'), '--ros-args', '-p', f'config:={path}'],
                           capture_output=True, text=True, timeout=300,
                           env={**os.environ, 'ROS_DOMAIN_ID': str(domain)})
        assert r.returncode == 2 and 'Traceback' not in r.stderr, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and 'ConfigError' not in lines[0], r.stderr
        assert lines[0] == f'simulator: config {path}: ' + ('materials.extra_key: must be a mapping, got int'
                                                            if path == broken else 'file not found')


def test_dataset_quiet_is_quiet_when_another_dask_cluster_holds_its_port(tmp_path):
    """With port 8787 taken (another Dask cluster, a second sweep), `dataset --quiet` printed Dask's
    four-line "UserWarning: Port 8787 is already in use ..." on stderr."""
    import socket
    holder = socket.socket()
    try:
        holder.bind(('', 8787))
        holder.listen()
    except OSError:
        pass                                  # someone holds it already: the same situation
    try:
        spec = tmp_path / 'spec.yaml'
        spec.write_text('base: {duration_s: 0.1}\nseeds: 1\noutputs: [bag]\n')
        r = cli_process.run_cli('dataset', spec, '--out', tmp_path / 'ds', '--workers', '1', '--quiet', timeout=600)
    finally:
        holder.close()
    assert r.returncode == 0, r.stderr
    assert r.stderr == '', r.stderr


# --- the monitor at a stream's start -------------------------------------------------------------------

def test_monitor_names_no_dropout_on_a_point_whose_first_block_is_still_coming(graph):
    """Replaying a bag into the monitor (`replay --clock`, monitor with use_sim_time) gave
    "STALE no data received; sensor alarm: dropout" on three points at the first status: one point's
    first block had arrived a tick before theirs. A point never heard from is a dropout once the others'
    data has flowed for stale_timeout_s (as a point that went silent), not at the first tick."""
    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2
    from ros_harness import SENSOR_QOS
    from loco_vib.ros.messages import accel_block_to_pointcloud2
    points = ['bearing_left', 'bearing_right', 'wheel_left']
    mon = graph.start(['monitor', '--ros-args', '-r', '__ns:=/start', '-p', f'points:=[{",".join(points)}]',
                       '-p', 'speed_rpm:=3000.0', '-p', 'stale_timeout_s:=2.0'], name='mon_start')
    graph.wait_for_node('/start/loco_vib_monitor', timeout=60, process=mon)
    pubs = {p: graph.node.create_publisher(PointCloud2, f'/start/loco_vib/accel/{p}', SENSOR_QOS) for p in points[:2]}
    graph.wait_until(lambda: all(pub.get_subscription_count() > 0 for pub in pubs.values()), 30,
                     'the monitor subscribes', process=mon)
    diag = graph.subscribe('/diagnostics', DiagnosticArray)
    rng = np.random.default_rng(2)
    t0 = 1_700_000_000_000_000_000

    def send(point, k):
        pubs[point].publish(accel_block_to_pointcloud2(point, t0 + k * 50_000_000, 20000.0,
                                                       rng.normal(size=(1000, 3)).astype(np.float32)))
    for k in range(12):                  # 0.6 s: bearing_right's first block is late, wheel_left never comes
        send('bearing_left', k)
        time.sleep(0.05)
    for k in range(12, 72):              # 3 s of both
        send('bearing_left', k)
        send('bearing_right', k)
        time.sleep(0.05)

    def faults(point):
        out = []
        for msg in diag.messages:
            for st in msg.status:
                if st.name == f'loco_vib_monitor: {point}':
                    out.append({kv.key: kv.value for kv in st.values}.get('sensor.fault'))
        return out
    graph.wait_until(lambda: 'dropout' in faults('wheel_left'), 30, 'wheel_left named a dropout', process=mon)
    assert 'dropout' not in faults('bearing_right'), faults('bearing_right')
    assert mon.alive
    mon.stop()
    diag.destroy()


def test_sensor_check_options_are_the_nodes_parameters():
    """`analyze --sensor-check gain_min_bands=5` was taken (an internal limit of the check), while the
    node has no `sensor_check.gain_min_bands` parameter (a `-p` of it is ignored by rclpy): the option
    and the parameter must name the same limits (README: "as the node's sensor_check.<LIMIT> parameter")."""
    from loco_vib.ros.monitor_node import MONITOR_SPECS
    declared = sorted(s.name[len('sensor_check.'):] for s in MONITOR_SPECS if s.name.startswith('sensor_check.'))
    r = cli_process.run_cli('analyze', SAMPLE, '--sensor-check', 'gain_min_bands=5', timeout=300)
    line = one_line(r, 'analyze')
    assert line == ("loco-vib analyze: --sensor-check 'gain_min_bands=5': need LIMIT=VALUE, LIMIT one of "
                    + ', '.join(declared))


def test_simulate_set_of_a_start_up_parameter_says_so(tmp_path):
    """`simulate --set sample_rate_hz=100` said "unknown setting" (the option is --sample-rate)."""
    r = cli_process.run_cli('simulate', '--duration', '0.1', '--quiet', '--set', 'sample_rate_hz=100',
                            '--out', tmp_path / 'bag', timeout=300)
    assert one_line(r, 'simulate') == ('loco-vib simulate: sample_rate_hz: read-only (start-up) parameter of '
                                       'the simulator, not a run-time setting')
