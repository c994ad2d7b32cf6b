"""loco_vib bags open in Foxglove / Lichtblick: every message decodes through the app's reading path.

The JS side (test/foxglove/read_bag.js) is the app's parseChannel for cdr + ros2msg; rosbags is the
reference it is compared with. The recorder's bag is checked in test_record_replay.py.
"""
import subprocess
from pathlib import Path

from foxglove_reader import check_against_rosbags, foxglove_read
from cli_process import run_cli

ROOT = Path(__file__).resolve().parents[1]


def test_committed_sample_bag_in_foxglove():
    report = check_against_rosbags(ROOT / 'bags' / 'sample')
    assert report['/loco_vib/accel/bearing_left']['count'] == 80
    assert report['/loco_vib/accel/bearing_left']['stamps_ns'][0] == '1700000000000000000'


def test_simulate_bag_in_foxglove(tmp_path):
    out = tmp_path / 'run'
    res = run_cli('simulate', '--duration', '0.5', '--seed', '3', '--start-time-ns', '1700000000123456789', '--quiet',
                  '--out', out, timeout=300)
    assert res.returncode == 0, res.stderr
    report = check_against_rosbags(out)
    stamps = [int(s) for s in report['/loco_vib/accel/wheel_left']['stamps_ns']]
    assert stamps[0] == 1700000000123456789 and all(b - a == 50_000_000 for a, b in zip(stamps, stamps[1:]))


def test_old_schema_text_fails_in_foxglove_until_repaired(tmp_path):
    """The check can fail: the schema text loco_vib wrote before (MSG: std_msgs/msg/Header) is refused
    by the app's parser; `bag repair --force` rewrites it so that every message decodes."""
    from mcap.writer import Writer
    from loco_vib.bag import msgdef, repair_bag
    from loco_vib.topics import cdr
    text = msgdef.message_definition('sensor_msgs/msg/PointCloud2')[1]
    old = text.replace('MSG: std_msgs/Header', 'MSG: std_msgs/msg/Header')
    bag = tmp_path / 'old'
    bag.mkdir()
    with open(bag / 'old_0.mcap', 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2')
        ch = w.register_channel('/loco_vib/accel/p', 'cdr',
                                w.register_schema('sensor_msgs/msg/PointCloud2', 'ros2msg', old.encode()))
        for k in range(5):
            w.add_message(ch, 10 + k, cdr.encode_accel_block('p', 10 + k, 1000.0, [[0.0, 1.0, 2.0]] * 4), 10 + k)
        w.finish()
    node = subprocess.run(['node', str(ROOT / 'test' / 'foxglove' / 'read_bag.js'), str(bag / 'old_0.mcap')],
                          capture_output=True, text=True, timeout=120)
    assert node.returncode == 1 and "Expected 1 top level type definition for 'std_msgs/Header'" in node.stderr
    repair_bag(bag, force=True, keep_original=False)
    report = check_against_rosbags(bag)
    assert report['/loco_vib/accel/p']['stamps_ns'] == [str(10 + k) for k in range(5)]
    assert foxglove_read([bag / 'old_0.mcap'])['topics']['/loco_vib/accel/p']['count'] == 5
