"""The Foxglove reading path (test/foxglove/read_bag.js under node) and an rosbags reference to compare it with.

``foxglove_read(files)`` runs the app's decoding (@mcap/core indexed reader, @foxglove/rosmsg parse
with ros2: true, @foxglove/rosmsg2-serialization MessageReader) over every message and returns its
JSON report. ``check_against_rosbags(path, files)`` asserts that report agrees with rosbags on every
topic: message count, every header/clock stamp, and the PointCloud2 fields and widths.
"""
import glob
import json
import os
import shutil
import subprocess
from pathlib import Path

from rosbags.highlevel import AnyReader

SCRIPT = Path(__file__).resolve().parent / 'foxglove' / 'read_bag.js'
ACCEL_FIELDS = [['t', 0, 7, 1], ['ax', 4, 7, 1], ['ay', 8, 7, 1], ['az', 12, 7, 1]]


def mcap_files(path):
    path = Path(path)
    return sorted(glob.glob(str(path / '*.mcap'))) if path.is_dir() else [str(path)]


def foxglove_read(files):
    node = shutil.which('node')
    assert node, 'node is not installed (the Foxglove compatibility test needs node 18+)'
    assert (SCRIPT.parent / 'node_modules' / '@mcap' / 'core').is_dir(), \
        "test/foxglove/node_modules missing: run 'make venv' (npm ci)"
    res = subprocess.run([node, str(SCRIPT), *map(str, files)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _stamp(msg):
    t = msg.header.stamp if hasattr(msg, 'header') else getattr(msg, 'clock', None)
    return None if t is None else str(t.sec * 10**9 + t.nanosec)


def check_against_rosbags(path, files=None):
    """Decode the bag at ``path`` both ways and compare; returns the Foxglove report."""
    files = files or mcap_files(path)
    report = foxglove_read(files)['topics']
    ref = {}
    with AnyReader([Path(path)] if os.path.isdir(path) else [Path(f) for f in files]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            r = ref.setdefault(conn.topic, {'schema': conn.msgtype, 'count': 0, 'stamps_ns': [], 'fields': None,
                                            'widths': []})
            r['count'] += 1
            if _stamp(msg) is not None:
                r['stamps_ns'].append(_stamp(msg))
            if conn.msgtype == 'sensor_msgs/msg/PointCloud2':
                r['fields'] = [[f.name, f.offset, f.datatype, f.count] for f in msg.fields]
                r['widths'].append(msg.width)
    assert {t for t, r in report.items() if r['count']} == set(ref)  # channels without messages aside
    for topic, r in ref.items():
        fox = report[topic]
        assert fox['schema'] == r['schema'], topic
        assert fox['count'] == r['count'] > 0, topic
        assert fox['stamps_ns'] == r['stamps_ns'], topic
        assert fox['fields'] == r['fields'] and fox['widths'] == r['widths'], topic
        if topic.startswith('/loco_vib/accel/'):
            assert fox['fields'] == ACCEL_FIELDS, topic
    return report
