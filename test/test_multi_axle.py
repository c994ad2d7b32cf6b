"""`loco-vib sim --axles N`: N axle simulators of one locomotive in one process (issue 16).

Real integrator (the shared modal bases are the point). ROS domains 90-91 belong to this file.
"""
import sys
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2

from loco_vib.ros import messages

sys.path.insert(0, str(Path(__file__).parent))
from ros_harness import RELIABLE_QOS, SENSOR_QOS, RosGraph  # noqa: E402

POINTS = ('bearing_left', 'bearing_right', 'wheel_left', 'wheel_right')
AXLES = ('/axle1', '/axle2')
FAULT = 'fault.bearing_left.outer_race_depth_mm'


def _stamps(msgs):
    return np.array([messages.ns_from_time(m.header.stamp) for m in msgs], dtype=np.int64)


@pytest.fixture(scope='module')
def loco(tmp_path_factory):
    params = tmp_path_factory.mktemp('axles') / 'axles.yaml'
    # one fault on axle 2 only; a setting for every axle through the wildcard
    params.write_text('/axle2/loco_vib_simulator:\n  ros__parameters:\n    fault:\n      bearing_left:\n'
                      '        outer_race_depth_mm: 0.2\n'
                      '/**:\n  ros__parameters:\n    torque_nm: 1800.0\n')
    with RosGraph(domain_id=90) as g:
        proc = g.start(['loco-vib', 'sim', '--axles', '2', '--seed', '3', '--ros-args', '--params-file', str(params)],
                       name='loco')
        for ns in AXLES:
            g.wait_for_node(f'{ns}/loco_vib_simulator', timeout=90, process=proc)
            for p in POINTS:
                g.wait_for_topic(f'{ns}/loco_vib/accel/{p}', timeout=30, process=proc)
        yield g, proc


def test_ground_truth_per_axle_and_one_basis_for_the_locomotive(loco):
    g, proc = loco
    sub = g.subscribe('/diagnostics', DiagnosticArray, RELIABLE_QOS)
    by_axle = {}

    def seen():
        for arr in sub.messages:
            for s in arr.status:
                by_axle[(s.hardware_id, s.name.split(': ')[-1])] = s
        return all((f'{ns}/loco_vib_simulator', kind) in by_axle for ns in AXLES for kind in ('realtime', 'faults'))
    g.wait_until(seen, timeout=30, what='diagnostics of both axles', process=proc)
    f1 = by_axle[('/axle1/loco_vib_simulator', 'faults')]
    f2 = by_axle[('/axle2/loco_vib_simulator', 'faults')]
    assert f1.message == 'no faults'
    assert 'bearing_left.outer_race' in f2.message
    assert float(messages.diagnostic_values(f2)[FAULT]) == 0.2
    # Both axles at the same speed and torque (nothing changed yet). Each axle's simulator linearises
    # twice at start-up (the config's 2000 N·m when built, the params file's 1800 N·m at the node's
    # reset). Axle 1 computes a static point (with its reduction) and a basis on it each time (4 requests,
    # 4 computations); axle 2 asks for the same two of each and gets them from the cache (4 requests, none).
    rt = messages.diagnostic_values(by_axle[('/axle2/loco_vib_simulator', 'realtime')])
    assert (int(rt['bases_requested']), int(rt['bases_computed'])) == (8, 4), rt


def test_axles_are_namespaced_nodes_with_their_own_seeds_faults_and_parameters(loco):
    g, proc = loco
    assert {'/axle1/loco_vib_simulator', '/axle2/loco_vib_simulator'} <= g.node_names()
    assert '/loco_vib_simulator' not in g.node_names()
    assert not any(t.startswith('/loco_vib/') for t in g.topic_names())
    names = ['seed', FAULT, 'torque_nm', 'speed_rpm']
    a1 = g.get_parameters('/axle1/loco_vib_simulator', names)
    a2 = g.get_parameters('/axle2/loco_vib_simulator', names)
    assert (a1['seed'], a2['seed']) == (3, 4)                 # --seed 3: axle i gets 3 + i - 1
    assert (a1[FAULT], a2[FAULT]) == (0.0, 0.2)               # the params file's per-axle entry
    assert a1['torque_nm'] == a2['torque_nm'] == 1800.0      # its /** entry
    # each axle has its own parameter service: a set on axle 1 leaves axle 2 alone
    res = g.set_parameters('/axle1/loco_vib_simulator', {'speed_rpm': 3000.0})
    assert res[0].successful, res[0].reason
    assert g.get_parameters('/axle2/loco_vib_simulator', ['speed_rpm']) == {'speed_rpm': 3200.0}
    res = g.set_parameters('/axle2/loco_vib_simulator', {'speed_rpm': 99999.0})
    assert not res[0].successful and 'speed_rpm' in res[0].reason
    res = g.set_parameters('/axle1/loco_vib_simulator', {'speed_rpm': 3200.0})
    assert res[0].successful


def test_each_axle_streams_contiguously_with_its_own_excitation(loco):
    g, proc = loco
    p = g.get_parameters('/axle1/loco_vib_simulator', ['sample_rate_hz', 'block_size'])
    block_ns = round(p['block_size'] * 1e9 / p['sample_rate_hz'])
    subs = {ns: g.subscribe(f'{ns}/loco_vib/accel/bearing_left', PointCloud2, SENSOR_QOS) for ns in AXLES}
    got = {ns: subs[ns].wait_for(12, timeout=60, process=proc) for ns in AXLES}
    for ns, msgs in got.items():
        gaps = np.diff(_stamps(msgs))
        assert np.all(gaps == block_ns), f'{ns}: gaps {gaps}'
        assert all(m.header.frame_id == 'bearing_left' for m in msgs)
    # different seeds (and a fault on axle 2): the signals differ at equal sample counts
    a1 = np.concatenate([messages.pointcloud2_to_accel(m)[2] for m in got['/axle1'][-5:]])
    a2 = np.concatenate([messages.pointcloud2_to_accel(m)[2] for m in got['/axle2'][-5:]])
    n = min(len(a1), len(a2))
    assert np.all(np.isfinite(a1)) and np.all(np.isfinite(a2))
    assert np.linalg.norm(a1[:n] - a2[:n]) > 0.05 * np.linalg.norm(a1[:n])


def test_axle_namespaces_under_a_prefix():
    from loco_vib.ros.multi_axle import axle_namespace
    assert [axle_namespace(i) for i in (1, 6)] == ['/axle1', '/axle6']
    assert axle_namespace(2, '/loco3') == axle_namespace(2, 'loco3/') == '/loco3/axle2'
    assert axle_namespace(1, '/') == '/axle1'


def test_published_bytes_are_the_rosbags_serialization_of_what_rclpy_decodes(loco):
    """The node publishes CDR bytes it built itself (loco_vib.topics.cdr.AccelBlockEncoder): as received
    raw they must be what rosbags serializes for the message rclpy decodes from them. Between processes
    Fast DDS pads every payload to a multiple of 4 bytes with zeros (the object path's too: a
    PointCloud2 published as an object arrives with the same 3 trailing zeros)."""
    from rclpy.serialization import deserialize_message

    from loco_vib.topics import cdr
    g, proc = loco
    fs = g.get_parameters('/axle2/loco_vib_simulator', ['sample_rate_hz'])['sample_rate_hz']
    sub = g.subscribe('/axle2/loco_vib/accel/wheel_right', PointCloud2, SENSOR_QOS, raw=True)
    for raw in sub.wait_for(3, timeout=60, process=proc)[:3]:
        assert isinstance(raw, bytes)
        msg = deserialize_message(raw, PointCloud2)
        stamp, t, accel = messages.pointcloud2_to_accel(msg)
        assert msg.header.frame_id == 'wheel_right' and msg.width == len(t) > 0 and np.all(np.isfinite(accel))
        ref = cdr.encode_accel_block('wheel_right', stamp, fs, accel)
        assert raw[:len(ref)] == ref
        assert raw[len(ref):] == bytes(-len(ref) % 4)
