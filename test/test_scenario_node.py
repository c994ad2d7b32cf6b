"""The simulator node plays a scenario file: the same samples as `loco-vib simulate` block by block,
driven parameters refused while it plays (free after it ends), the scenario and faults statuses once
per simulated second, and looping."""
import math

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2

from ros_harness import RELIABLE_QOS, RosGraph
from cli_process import run_cli

DOMAIN = 84
NODE = '/loco_vib_simulator'
FS, BLOCK = 20000.0, 1000
BLOCK_NS = 50_000_000
SCENARIO = {
    'name': 'node_twin', 'duration_s': 3.0, 'seed': 9,
    'initial': {'speed_rpm': 600, 'torque_nm': 2500},
    'events': [{'at_s': 0.0, 'ramp': {'speed_rpm': 2400}, 'over_s': 1.5, 'label': 'accelerate'},
               {'at_s': 0.5, 'ramp': {'fault.bearing_left.outer_race_depth_mm': 0.1}, 'over_s': 2.0},
               {'at_s': 1.0, 'set': {'excitation.track_irregularity': 'german_low'}}]}


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _stamp(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


@pytest.fixture(scope='module')
def graph():
    with RosGraph(DOMAIN) as g:
        yield g


@pytest.fixture(scope='module')
def played(graph, tmp_path_factory):
    """The node playing SCENARIO (at factor 0.25: 12 s to set parameters in, and 4 s of wall time for
    discovery before the 1.0 s status, which under load 0.5's 2 s did not always give) with reliable streams."""
    path = tmp_path_factory.mktemp('scen') / 'node_twin.yaml'
    path.write_text(yaml.safe_dump(SCENARIO))
    accel = graph.subscribe('/loco_vib/accel/bearing_left', PointCloud2, RELIABLE_QOS)
    diag = graph.subscribe('/diagnostics', DiagnosticArray, RELIABLE_QOS)
    proc = graph.start(['simulator', '--ros-args', '-p', f'scenario:={path}', '-p', 'reliable_streams:=true',
                        '-p', 'seed:=1', '-p', 'real_time_factor:=0.25'], name='sim_scenario')
    graph.wait_for_topic('/loco_vib/accel/bearing_left', timeout=120, process=proc)
    graph.wait_for_service(f'{NODE}/set_parameters', timeout=60, process=proc)
    # refused while the scenario drives the parameter, accepted for one it does not drive
    refused = graph.set_parameters(NODE, {'speed_rpm': 1000.0}, timeout=30)[0]
    free = graph.set_parameters(NODE, {'fault.gear.tooth_crack_loss': 0.0}, timeout=30)[0]
    graph.wait_until(lambda: any(s.name.endswith(': scenario') and _values(s)['state'] == 'finished'
                                 for m in diag.messages for s in m.status), 60, 'the scenario to finish', proc)
    after = graph.set_parameters(NODE, {'speed_rpm': 1000.0}, timeout=30)[0]
    yield {'proc': proc, 'accel': list(accel.messages), 'diag': list(diag.messages), 'refused': refused,
           'free': free, 'after': after, 'path': path}
    assert proc.stop() == 0, proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr


def _statuses(diag, suffix):
    return [(_stamp(m.header), s) for m in diag for s in m.status if s.name.endswith(suffix)]


def test_live_blocks_equal_the_offline_command_block_by_block(played):
    scen = _statuses(played['diag'], ': scenario')
    # stamp of block 0, from every scenario status (stamp - scenario time): they must agree
    starts = [stamp - round(float(_values(st)['scenario_time_s']) * 1e9) for stamp, st in scen]
    start_ns = max(set(starts), key=starts.count)
    assert starts.count(start_ns) >= len(starts) - 1, sorted(set(starts))
    live = {}
    for m in played['accel']:
        k, rem = divmod(_stamp(m.header) - start_ns, BLOCK_NS)
        assert rem == 0
        live[k] = np.frombuffer(m.data.tobytes(), dtype='<f4').reshape(-1, 4)[:, 1:]
    assert len([k for k in live if k < 60]) >= 30     # discovery can cost the first blocks; most of the rest

    # the offline command in its own process, as a user runs it (no state shared with this test process)
    from loco_vib.bag import open_bag
    from loco_vib.topics import cdr
    out = played['path'].parent / 'offline_bag'
    res = run_cli('simulate', '--scenario', played['path'], '--quiet', '--start-time-ns', '0', '--block-size', BLOCK,
                  '--out', out)
    assert res.returncode == 0, res.stderr
    offline_blocks = {}
    with open_bag(str(out)) as bag:
        for _topic, _type, _log, raw in bag.messages(topics=['/loco_vib/accel/bearing_left']):
            stamp_ns, _frame, _t, accel = cdr.decode_accel_block(raw)
            offline_blocks[stamp_ns // BLOCK_NS] = np.asarray(accel, dtype='<f4')
    blocks = [offline_blocks[k] for k in sorted(offline_blocks)]
    assert sorted(offline_blocks) == list(range(len(blocks)))
    compared = 0
    for k, offline in enumerate(blocks):
        if k in live:
            if not np.array_equal(live[k], offline):
                shifted = [d for d in range(-3, 4) if k + d in live and np.array_equal(live[k + d], offline)]
                raise AssertionError(f'block {k} differs (max {np.abs(live[k] - offline).max():.3g} m/s^2; '
                                     f'equal to live block k{shifted[0]:+d})' if shifted else
                                     f'block {k} differs (max {np.abs(live[k] - offline).max():.3g} m/s^2)')
            compared += 1
    assert compared >= 30 and np.abs(blocks[-1]).max() > 0


def test_driven_parameters_are_refused_while_playing_and_free_after(played):
    r = played['refused']
    assert not r.successful
    assert r.reason.startswith("speed_rpm: driven by scenario 'node_twin' until it ends"), r.reason
    assert played['free'].successful, played['free'].reason
    assert played['after'].successful, played['after'].reason


def test_scenario_and_faults_statuses_every_simulated_second(played):
    scen = {round(float(_values(s)['scenario_time_s']), 6): (t, s) for t, s in _statuses(played['diag'], ': scenario')}
    faults = dict(_statuses(played['diag'], ': faults'))
    assert {1.0, 2.0, 3.0} <= set(scen)                       # the first (0.05 s) may precede discovery
    stamps = [scen[t][0] for t in (1.0, 2.0, 3.0)]
    assert np.diff(stamps).tolist() == [1_000_000_000] * 2 and set(stamps) <= set(faults)
    one = _values(scen[1.0][1])
    assert one['name'] == 'node_twin' and one['file'] == str(played['path']) and one['state'] == 'playing'
    assert 'german_low' in one['current_event'] and 'accelerate' in one['active_ramps']
    assert 'outer_race_depth_mm' in one['active_ramps']
    assert float(_values(scen[2.0][1])['progress_percent']) == pytest.approx(100 * 2.0 / 3.0)
    assert _values(scen[3.0][1])['state'] == 'finished'
    depth = [float(_values(faults[t])['fault.bearing_left.outer_race_depth_mm']) for t in stamps]
    # the value at each status is the script's at the block before its stamp (linear ramp 0.5-2.5 s)
    assert depth == pytest.approx([0.1 * (0.95 - 0.5) / 2.0, 0.1 * (1.95 - 0.5) / 2.0, 0.1], rel=1e-6)
    assert 'bearing_left.outer_race_depth_mm=0.1' in faults[stamps[-1]].message


def test_bad_scenario_file_stops_the_node_with_one_line(graph, tmp_path):
    bad = tmp_path / 'bad.yaml'
    data = dict(SCENARIO, events=[{'at_s': 0.5, 'ramp': {'fault.bearing_left.outer_race_depth_mm': 2},
                                   'over_s': 1}])
    bad.write_text(yaml.safe_dump(data))
    res = graph.run(['simulator', '--ros-args', '-r', '__ns:=/bad', '-p', f'scenario:={bad}'], timeout=120,
                    env={'LOCO_VIB_FAKE_SIM': '1'})
    assert res.returncode == 2
    line = res.stderr.strip().splitlines()[-1]
    assert line.endswith(f'scenario: {bad}: events[0].ramp.fault.bearing_left.outer_race_depth_mm: '
                         '2 mm is above the maximum 0.5 mm'), res.stderr


def test_loop_restarts_the_scenario_with_the_next_pass(graph, tmp_path):
    """With scenario_loop the script starts again (pass 1) instead of holding; test double, 0.5 s script."""
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump({'name': 'short', 'duration_s': 0.5, 'initial': {'speed_rpm': 1000},
                                    'events': [{'at_s': 0.2, 'set': {'speed_rpm': 1500}}]}))
    diag = graph.subscribe('/diagnostics', DiagnosticArray, RELIABLE_QOS)
    proc = graph.start(['simulator', '--ros-args', '-r', '__ns:=/looping', '-p', f'scenario:={path}',
                        '-p', 'scenario_loop:=true', '-p', 'real_time_factor:=4.0'],
                       env={'LOCO_VIB_FAKE_SIM': '1'}, name='sim_loop')

    def passes():
        return [int(_values(s)['pass']) for m in diag.messages for s in m.status
                if s.name.endswith(': scenario') and s.hardware_id == '/looping/loco_vib_simulator']
    graph.wait_until(lambda: max(passes(), default=0) >= 2, 60, 'two loops', proc)
    seen = passes()
    assert seen == sorted(seen) and seen[-1] >= 2
    assert proc.stop() == 0, proc.stderr
    diag.destroy()
