"""What a third outside user (integrating the nodes into a vehicle's ROS graph, n48) ran into, each
failing before its fix.

- A node started with `use_sim_time:=true` (as a launch file sets it for every node) ran its own
  housekeeping timers on simulation time: with no /clock yet the recorder never polled the graph again
  and recorded nothing of a simulator started after it, the simulator sent no `realtime` status, and
  the monitor sent no status at all; with a paused simulator's /clock it sent no STALE.
- Two monitors side by side (`-r __ns:=/axle1`, `/axle2`) sent the same status names and hardware
  ids on /diagnostics: nothing told the axles apart.
- `--ros-args` that rcl refuses (a params file that does not open or parse, a bad remap rule) gave a
  20-line RCLError traceback and exit code 1 on every node and command.
- `monitor -p 'points:=[]'` died with a TypeError traceback (rcl gives an empty list no type).
- `replay -p report_file:=` in a missing directory played the whole bag, then died with a traceback.
- A set of an undeclared parameter was refused with "Invalid access to undeclared parameter(s): []",
  one of the wrong type with "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.STRING'".
- The recorder took a relative name of its `topics` as absolute: in /axle2, `loco_vib/accel/bearing_left`
  waited for /loco_vib/accel/bearing_left and recorded nothing.
"""
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from sensor_msgs.msg import PointCloud2

from ros_harness import RELIABLE_QOS, SENSOR_QOS, RosGraph

NS = '/axle2'
SAMPLE = Path(__file__).resolve().parents[1] / 'bags' / 'sample'
SIM = f'{NS}/loco_vib_simulator'


def _statuses(collector, name_part):
    return [s for m in list(collector.messages) for s in m.status if name_part in s.name]


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """A recorder, then a simulator (the test double) and a one-point monitor in /axle2, every node
    with use_sim_time:=true and nobody publishing /clock: simulation time stands at 0."""
    bag = tmp_path_factory.mktemp('sim_time') / 'bag'
    with RosGraph(domain_id=53) as g:
        g.diag = g.subscribe('/diagnostics', DiagnosticArray, qos=RELIABLE_QOS)
        g.bag = bag
        g.recorder = g.start(['recorder', '--ros-args', '-p', f'output:={bag}', '-p', 'use_sim_time:=true',
                              '-p', f'topics:=[{NS}/loco_vib/accel/bearing_left]', '-p', 'discovery_period_s:=0.2'],
                             name='recorder')
        g.wait_for_node('/loco_vib_recorder', timeout=30, process=g.recorder)
        g.sim = g.start(['simulator', '--ros-args', '-r', f'__ns:={NS}', '-p', 'use_sim_time:=true'],
                        env={'LOCO_VIB_FAKE_SIM': '1'}, name='simulator')
        g.monitor = g.start(['monitor', '--ros-args', '-r', f'__ns:={NS}', '-p', 'use_sim_time:=true',
                             '-p', 'points:=[bearing_left]'], name='monitor')
        g.wait_for_node(SIM, timeout=30, process=g.sim)
        yield g


def test_simulator_realtime_status_runs_on_wall_time_under_use_sim_time(graph):
    got = graph.wait_until(lambda: [s for s in _statuses(graph.diag, ': realtime') if s.hardware_id == SIM], 20,
                           'a realtime status of the simulator', process=graph.sim)
    assert got[0].name == 'loco_vib_simulator: realtime'


def test_monitor_statuses_come_and_name_their_namespace(graph):
    got = graph.wait_until(lambda: _statuses(graph.diag, 'loco_vib_monitor: bearing_left'), 30,
                           'a status of the monitor', process=graph.monitor)
    # the axle's monitor is told apart from another axle's (in the root namespace: the point alone)
    assert {s.hardware_id for s in got} == {f'{NS}/bearing_left'}


def test_recorder_under_use_sim_time_finds_a_publisher_that_comes_after_it(graph):
    topic = f'{NS}/loco_vib/accel/bearing_left'
    graph.wait_until(lambda: f'recording {topic}' in graph.recorder.stderr, 20, 'the recorder subscribing',
                     process=graph.recorder)
    graph.subscribe(topic, PointCloud2, qos=SENSOR_QOS).wait_for(10, timeout=20, process=graph.sim)
    assert graph.recorder.stop() == 0, graph.recorder.stderr
    counts = _counts(graph.bag)
    assert counts.get(topic, 0) > 0, (counts, graph.recorder.stderr)


def _counts(bag):
    """Messages per topic of a recorded bag, counted by the mcap library's reader."""
    counts = {}
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def test_recorder_topics_are_relative_to_its_namespace(graph, tmp_path):
    """`record --topics loco_vib/accel/bearing_left --ros-args -r __ns:=/axle2` records the axle's stream."""
    topic = f'{NS}/loco_vib/accel/bearing_left'
    rec = graph.start(['recorder', '--ros-args', '-r', f'__ns:={NS}', '-p', f'output:={tmp_path / "bag"}',
                       '-p', 'topics:=[loco_vib/accel/bearing_left]', '-p', 'discovery_period_s:=0.2'],
                      name='recorder_ns')
    graph.wait_until(lambda: f'recording {topic}' in rec.stderr, 20, 'the recorder subscribing', process=rec)
    graph.subscribe(topic, PointCloud2, qos=SENSOR_QOS).wait_for(5, timeout=20, process=graph.sim)
    assert rec.stop() == 0, rec.stderr
    assert set(_counts(tmp_path / 'bag')) == {topic}, rec.stderr


def test_an_undeclared_parameter_is_refused_naming_it(graph):
    result, = graph.set_parameters(SIM, {'spead_rpm': 3000.0})
    assert not result.successful and 'spead_rpm' in result.reason, result.reason
    ok, = graph.set_parameters(SIM, {'speed_rpm': 3000.0})       # the node is up and serves the next one
    assert ok.successful, ok.reason


@pytest.mark.parametrize('name, value, reason', [
    ('speed_rpm', 'fast', "speed_rpm: must be of type double (0 to 4500 rpm), got string 'fast'"),
    ('fault.wheel_left.polygon_order', 5.0,
     'fault.wheel_left.polygon_order: must be of type integer (1 to 40), got double 5.0'),
    ('use_sim_time', 'yes', "use_sim_time: must be of type bool, got string 'yes'"),
    ('sample_rate_hz', 'fast', 'Trying to set a read-only parameter: sample_rate_hz.'),     # read-only says so first
])
def test_a_value_of_the_wrong_type_is_refused_naming_the_parameter_and_its_type(graph, name, value, reason):
    before = graph.get_parameters(SIM, [name])
    result, = graph.set_parameters(SIM, {name: value})
    assert (result.successful, result.reason) == (False, reason)
    assert graph.get_parameters(SIM, [name]) == before


@pytest.mark.parametrize('cmd, prog, args, needle', [
    (['simulator'], 'simulator: bad ROS arguments', ['--params-file', '{bad}'],
     "Couldn't parse params file: '--params-file {bad}'"),
    (['recorder'], 'recorder: bad ROS arguments', ['--params-file', '{missing}'], 'Error opening YAML file'),
    (['python', '-c', 'import sys; from loco_vib.cli import main; sys.exit(main(sys.argv[1:]))', 'param', 'get',
      '/loco_vib_simulator', 'speed_rpm'], 'loco-vib param: bad ROS arguments', ['-r', 'foo'],
     "Couldn't parse remap rule: '-r foo'"),
    (['monitor'], 'monitor', ['-p', 'points:=[]'], 'points must be non-empty'),   # was a TypeError traceback
    # was a FileNotFoundError traceback after the whole playback
    (['replay'], 'replay', ['-p', f'bag:={SAMPLE}', '-p', 'report_file:={missing}/r.json'],
     'report_file {missing}/r.json: cannot write: No such file or directory'),
])
def test_ros_arguments_rcl_refuses_are_one_line(graph, tmp_path, cmd, prog, args, needle):
    bad, missing = tmp_path / 'bad.yaml', tmp_path / 'missing.yaml'
    bad.write_text('loco_vib_simulator:\n  ros__parameters\n    speed_rpm: 5000.0\n')
    fill = {'bad': bad, 'missing': missing}
    r = graph.run([*cmd, '--ros-args', *(a.format(**fill) for a in args)], env={'LOCO_VIB_FAKE_SIM': '1'},
                  timeout=60)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{prog}: '), r.stderr
    assert needle.format(**fill) in lines[0] and ', at /' not in lines[0], lines[0]
