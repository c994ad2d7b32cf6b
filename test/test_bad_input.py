"""Bad input through the real command line (issue 12, items 2-4): a directory or a non-UTF-8 file as
--config, and sizes out of range, are refused with one line naming the file or the field and the
limit, exit code 2, no traceback, and promptly (the 100-million-element config grew to 13.5 GB)."""
import copy
import os
import subprocess
import sys

import pytest
import yaml

from loco_vib.config import ConfigError, default_config_path, load_config, parse_config
from loco_vib.config import limits as L
from loco_vib.config.loader import yaml_load
from paper_shaft import MINIMAL_YAML


def run_cli(*args, timeout=120):
    env = dict(os.environ, MPLBACKEND='Agg')
    return subprocess.run([sys.executable, '-m', 'loco_vib.cli', *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def one_line_error(r, command):
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert 'Traceback' not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f'loco-vib {command}: ')
    return lines[0]


MODEL_COMMANDS = (['modal', '--speed', '10'], ['campbell', '--speeds', '0:100:3'],
                  ['frf', '--speed', '10', '--input', 'axle:z', '--output', 'axle:z'])


@pytest.mark.parametrize('cmd', MODEL_COMMANDS, ids=lambda c: c[0])
def test_config_directory_is_one_line(tmp_path, cmd):
    line = one_line_error(run_cli(cmd[0], '--config', str(tmp_path), *cmd[1:]), cmd[0])
    assert f'{tmp_path}: is a directory' in line


@pytest.mark.parametrize('cmd', MODEL_COMMANDS, ids=lambda c: c[0])
def test_config_not_utf8_is_one_line(tmp_path, cmd):
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(MINIMAL_YAML.replace('steel', 'st\xe4hl').encode('latin-1'))
    line = one_line_error(run_cli(cmd[0], '--config', str(path), *cmd[1:]), cmd[0])
    assert f'{path}: not UTF-8 text (byte 0xe4 at offset ' in line


def test_unreadable_and_oversized_files(tmp_path):
    big = tmp_path / 'big.yaml'
    big.write_bytes(b'#' * (L.CONFIG_FILE_BYTES.hi + 1))
    with pytest.raises(ConfigError, match=f'big.yaml: must be <= {L.CONFIG_FILE_BYTES.hi} bytes'):
        load_config(big)
    if os.geteuid() != 0:
        locked = tmp_path / 'locked.yaml'
        locked.write_text(MINIMAL_YAML)
        locked.chmod(0)
        with pytest.raises(ConfigError, match='locked.yaml: cannot read: Permission denied'):
            load_config(locked)


def test_hundred_million_elements_refused_by_the_cli(tmp_path):
    path = tmp_path / 'huge.yaml'
    path.write_text(MINIMAL_YAML.replace('elements: 20', 'elements: 100000000'))
    line = one_line_error(run_cli('modal', '--config', str(path), '--speed', '10', timeout=60), 'modal')
    assert line.endswith('shafts[0].segments[0].elements: must be <= 200 (FE elements per segment), '
                         'got 100000000')


def default_data():
    with open(default_config_path()) as f:
        return yaml_load(f)


def error_of(data):
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    return str(exc.value)


def _component(data, shaft, kind):
    return next(c for c in data['shafts'][shaft]['components'] if c['type'] == kind)


def test_total_elements_bounded_even_when_each_segment_is_legal():
    data = default_data()
    for s in data['shafts']:
        for seg in s['segments']:
            seg['elements'] = 160
    msg = error_of(data)
    assert msg.startswith(f'shafts (elements of all segments): must be <= {L.TOTAL_ELEMENTS.hi} ')


@pytest.mark.parametrize('mutate, field, limit', [
    (lambda d: _component(d, 0, 'bearing').update(rollers=1000), 'shafts[0].components[', L.ROLLERS),
    (lambda d: _component(d, 0, 'gear').update(teeth=100000), 'shafts[0].components[', L.GEAR_TEETH),
    (lambda d: d['meshes'][0].setdefault('shape', {}).update(smoothing_harmonics=10 ** 6),
     'meshes[0].shape.smoothing_harmonics', L.SMOOTHING_HARMONICS),
    (lambda d: d['meshes'][0].setdefault('shape', {}).update(harmonics=[0.1] * 1000),
     'meshes[0].shape.harmonics (length)', L.MESH_HARMONICS),
    (lambda d: d['shafts'][0]['segments'].extend([{'length': 0.01, 'outer_diameter': 0.1}] * 200),
     'shafts[0].segments (count)', L.SEGMENTS_PER_SHAFT),
])
def test_machine_sizes_have_an_upper_limit(mutate, field, limit):
    data = default_data()
    mutate(data)
    msg = error_of(data)
    assert msg.startswith(field) and f'must be <= {limit.hi}' in msg and f'({limit.what})' in msg


def test_sizes_at_the_limit_still_load(tmp_path):
    data = default_data()
    _component(data, 0, 'bearing')['rollers'] = L.ROLLERS.hi
    data['meshes'][0].setdefault('shape', {})['harmonics'] = [0.1] * L.MESH_HARMONICS.hi
    data['shafts'][1]['segments'][0]['elements'] = L.ELEMENTS_PER_SEGMENT.hi
    cfg = parse_config(copy.deepcopy(data))
    assert cfg.shafts[1].segments[0].elements == L.ELEMENTS_PER_SEGMENT.hi


def test_harmonics_entries_must_be_numbers():
    data = default_data()
    data['meshes'][0].setdefault('shape', {})['harmonics'] = [1.0, 'a lot']
    assert error_of(data).startswith('meshes[0].shape.harmonics: must be a list of finite numbers')


@pytest.mark.parametrize('argv, needle', [
    (['simulate', '--duration', '1e9', '--out', '{tmp}/b'], '--duration: must be <= 3600 s'),
    (['simulate', '--duration', '1', '--block-size', '10000000', '--out', '{tmp}/b'],
     '--block-size: must be <= 100000 (samples per block)'),
    (['simulate', '--duration', '1', '--sample-rate', '1e9', '--out', '{tmp}/b'],
     '--sample-rate: must be <= 1000000 Hz'),
    (['campbell', '--speeds', '0:100:1000000'], '--speeds N: must be <= 200'),
    (['campbell', '--speeds', '0:100:5', '--count', '100000'], '--count: must be <= 500'),
    (['modal', '--speed', '10', '--count', '100000'], '--count: must be <= 500'),
    (['frf', '--speed', '10', '--input', 'axle:z', '--output', 'axle:z', '--points', '100000000'],
     '--points: must be <= 100000 (frequencies of an FRF)'),
    (['demo', '--duration', '1e7'], '--duration: must be <= 3600 s (run time of the demo graph)'),
])
def test_run_sizes_have_an_upper_limit(tmp_path, argv, needle):
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    line = one_line_error(run_cli(*argv, timeout=60), argv[0])
    assert needle in line
    assert not os.path.exists(tmp_path / 'b')


def test_size_limit_messages():
    lim = L.SizeLimit('widgets', 1, 10)
    assert lim.check('x', 10) == 10
    for bad, text in ((11, 'x: must be <= 10 (widgets), got 11'), (0, 'x: must be >= 1 (widgets), got 0'),
                      (2.5, 'x: must be a whole number (widgets), got 2.5'),
                      ('3', "x: must be a number (widgets), got '3'"),
                      (True, 'x: must be a number (widgets), got True')):
        with pytest.raises(L.LimitError) as exc:
            lim.check('x', bad)
        assert str(exc.value) == text
    with pytest.raises(L.LimitError, match='must be finite'):
        L.SAMPLE_RATE_HZ.check('rate', float('inf'))


def test_node_parameter_ranges_come_from_the_limits():
    from loco_vib.ros.monitor_node import MONITOR_SPECS
    from loco_vib.ros.simulator_node import node_specs
    sim = {s.name: s for s in node_specs('x.yaml')}
    assert (sim['block_size'].min, sim['block_size'].max) == (L.BLOCK_SIZE.lo, L.BLOCK_SIZE.hi)
    assert (sim['sample_rate_hz'].min, sim['sample_rate_hz'].max) == (L.SAMPLE_RATE_HZ.lo, L.SAMPLE_RATE_HZ.hi)
    mon = {s.name: s for s in MONITOR_SPECS}
    assert mon['bearing.rollers'].max == L.ROLLERS.hi and mon['gear.gear_teeth'].max == L.GEAR_TEETH.hi


def test_yaml_dump_of_default_roundtrips():
    # guard for the helpers above: the default file parses after a YAML round trip
    parse_config(yaml_load(yaml.safe_dump(default_data())))
