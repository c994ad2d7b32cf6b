"""The healthy-baseline file (loco_vib.monitor.baseline_file): one reader and one writer for
`analyze --save-baseline`, `analyze --baseline`, `score --baseline` and the monitor node's
``baseline_file``. Broken files give one line naming the file and what is wrong, wrapped by each
caller with its option or parameter name; the levels written are the quantiles worked out by hand."""
import json
import math
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from loco_vib import cli
from loco_vib.monitor import Baseline, BaselineFileError, json_safe, read_baselines, write_baselines

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = str(ROOT / 'bags' / 'sample')          # 4 s simulator bag with ground truth


@pytest.mark.parametrize('content, what', [
    (b'nope', 'not JSON: Expecting value: line 1 column 1 (char 0)'),
    (b'{"points": "\xe4"}', 'not JSON: not UTF-8 text (byte 0xe4 at offset 12)'),
    (b'[1, 2]', "expected a JSON object with 'points', got a list"),
    (b'{"bag": "/x"}', "no 'points' (the {point: baseline} that `loco-vib analyze --save-baseline` writes)"),
    (b'{"points": [{"bins": {}}]}', "'points' must map point names to baseline objects, got a list"),
    (b'{"points": "bearing_left"}', "'points' must map point names to baseline objects, got a string"),
    (b'{"points": {"bearing_left": 3}}', 'points.bearing_left must be a baseline object, got a number'),
    (b'{"points": {"bearing_left": {"bins": {}}, "wheel_left": null}}',
     'points.wheel_left must be a baseline object, got null'),
    # the contents, checked by Baseline.from_dict (the layout's one definition)
    (b'{"points": {"p": {"speed_step": 0}}}', 'points.p.speed_step: must be > 0, got 0.0'),
    (b'{"points": {"p": {"quantile": 1.5}}}', 'points.p.quantile: must be in (0, 1), got 1.5'),
    (b'{"points": {"p": {"quantile": "high"}}}', "points.p.quantile: must be a number, got 'high'"),
    (b'{"points": {"p": {"bins": [1]}}}', 'points.p.bins: must map speed bins to bands, got list'),
    (b'{"points": {"p": {"bins": {"x": {}}}}}', "points.p.bins: 'x' is not a speed-bin number"),
    (b'{"points": {"p": {"bins": {"165": 2}}}}', 'points.p.bins.165: must map band names to levels, got int'),
    (b'{"points": {"p": {"bins": {"165": {"gear_mesh": {"n": 3}}}}}}',
     "points.p.bins.165.gear_mesh: must be an object with a 'level', got {'n': 3}"),
    (b'{"points": {"p": {"bins": {"165": {"gear_mesh": {"level": "a"}}}}}}',
     "points.p.bins.165.gear_mesh.level: must be a number, got 'a'"),
    (b'{"points": {"p": {"bins": {"165": {"gear_mesh": {"level": -1}}}}}}',
     'points.p.bins.165.gear_mesh.level: must be >= 0, got -1.0'),
    (b'{"points": {"p": {"bins": {"165": {"gear_mesh": {"level": 1e999}}}}}}',
     'points.p.bins.165.gear_mesh.level: must be finite, got inf'),
])
def test_broken_file_is_one_line_naming_it(tmp_path, content, what):
    path = tmp_path / 'baseline.json'
    path.write_bytes(content)
    with pytest.raises(BaselineFileError) as err:
        read_baselines(str(path))
    assert str(err.value) == f'{path}: {what}'


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(BaselineFileError) as err:
        read_baselines(str(tmp_path / 'none.json'))
    assert str(err.value) == f'{tmp_path / "none.json"}: file not found'
    with pytest.raises(BaselineFileError) as err:
        read_baselines(str(tmp_path))
    assert str(err.value) == f'{tmp_path}: is a directory, not a baseline JSON file'


def _bands(**levels):
    """BandResult stand-ins: {band: (level m/s², detected)}."""
    return {name: SimpleNamespace(evaluated=True, level=lv, detected=det) for name, (lv, det) in levels.items()}


def test_written_file_reads_back_equal(tmp_path):
    """Levels 1..5 m/s² at 3200 rpm: the 90 % quantile (linear) is 4 + 0.6 * (5 - 4) = 4.6, detected in
    3 of 5 windows (present); the bin is round(ln 3200 / ln 1.05) = 165."""
    left = Baseline(speed_step=0.05, quantile=0.9)
    for i, lv in enumerate([3.0, 1.0, 5.0, 2.0, 4.0]):
        left.add(3200.0, _bands(bearing_outer_race=(lv, i < 3), gear_mesh=(10.0 * lv, False)))
    right = Baseline(speed_step=0.1, quantile=0.5)
    for lv in (2.0, 4.0):
        right.add(1000.0, _bands(gear_mesh=(lv, True)))
    path = tmp_path / 'b.json'
    write_baselines(str(path), 'bags/healthy', {'bearing_left': left, '/axle2/bearing_right': right})

    bin_left = round(math.log(3200.0) / math.log(1.05))
    bin_right = round(math.log(1000.0) / math.log(1.1))
    assert (bin_left, bin_right) == (165, 72)
    expected = {
        'bearing_left': {'speed_step': 0.05, 'quantile': 0.9, 'bins': {str(bin_left): {
            'bearing_outer_race': {'level': pytest.approx(4.6), 'present': True, 'n': 5},
            'gear_mesh': {'level': pytest.approx(46.0), 'present': False, 'n': 5}}}},
        '/axle2/bearing_right': {'speed_step': 0.1, 'quantile': 0.5, 'bins': {str(bin_right): {
            'gear_mesh': {'level': pytest.approx(3.0), 'present': True, 'n': 2}}}},
    }
    assert read_baselines(str(path)) == expected
    with open(path) as f:
        doc = json.load(f)                       # the standard library's reader: plain JSON
    assert doc['bag'] == os.path.abspath('bags/healthy')
    assert doc['points'] == expected
    again = Baseline.from_dict(read_baselines(str(path))['bearing_left'])
    assert again.lookup(3200.0, 'bearing_outer_race')['level'] == pytest.approx(4.6)


def test_json_safe():
    doc = json_safe({'a': float('nan'), 'b': [np.float32(0.5), (np.int64(3), float('-inf'))], 'c': 'x'})
    assert doc == {'a': None, 'b': [0.5, [3, None]], 'c': 'x'}
    assert type(doc['b'][0]) is float and type(doc['b'][1][0]) is int
    assert json.loads(json.dumps(doc, allow_nan=False)) == doc


def _one_line(capsys, argv):
    assert cli.main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_commands_name_their_option(tmp_path, capsys):
    missing = tmp_path / 'none.json'
    # analyze checks only that the bag exists before reading the baseline
    assert _one_line(capsys, ['analyze', str(tmp_path), '--baseline', str(missing)]) == \
        f'loco-vib analyze: --baseline {missing}: file not found'
    listed = tmp_path / 'listed.json'
    listed.write_text('{"points": []}')
    assert _one_line(capsys, ['score', SAMPLE, '--reference', '--baseline', str(listed)]) == \
        f"loco-vib score: --baseline {listed}: 'points' must map point names to baseline objects, got a list"
    out = tmp_path / 'no_dir' / 'b.json'
    assert _one_line(capsys, ['analyze', SAMPLE, '--points', 'bearing_left', '--save-baseline', str(out)]) == \
        f'loco-vib analyze: --save-baseline {out}: cannot write: No such file or directory'


@pytest.mark.ros
def test_monitor_node_refuses_a_broken_baseline_file(tmp_path):
    from ros_harness import RosGraph
    path = tmp_path / 'listed.json'
    path.write_text('{"points": []}')
    with RosGraph(domain_id=66) as g:
        r = g.run(['monitor', '--ros-args', '-p', f'baseline_file:={path}'], timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"monitor: baseline_file {path}: 'points' must map point names to baseline objects, got a list"]


def test_a_null_level_reads_as_nan_and_judges_nothing():
    """json_safe writes a NaN level as null; read back it is NaN, and the band then has no baseline ratio."""
    bl = Baseline.from_dict({'speed_step': 0.05, 'quantile': 0.9,
                             'bins': {'165': {'gear_mesh': {'level': None, 'present': False, 'n': 0}}}})
    entry = bl.lookup(3200.0, 'gear_mesh')
    assert math.isnan(entry['level']) and not entry['level'] > 0
