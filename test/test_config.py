"""YAML machine config: the minimal file of issue 2 loads; broken files fail with the field path."""
import os

import pytest

from loco_vib.config import ConfigError, default_config_path, load_config, parse_config
from loco_vib.config.loader import yaml_load
from paper_shaft import MINIMAL_YAML
import cli_process

MINIMAL = MINIMAL_YAML


def write(tmp_path, text, name='machine.yaml'):
    p = tmp_path / name
    p.write_text(text)
    return p


def minimal():
    return yaml_load(MINIMAL)


def error_of(data):
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    return str(exc.value)


def test_minimal_file_loads(tmp_path):
    cfg = load_config(write(tmp_path, MINIMAL))
    assert list(cfg.materials) == ['steel']
    steel = cfg.materials['steel']
    # 2.1e11 without a dot or sign is a float (plain YAML 1.1 would read a string)
    assert steel.youngs_modulus == 2.1e11 and isinstance(steel.youngs_modulus, float)
    assert steel.shear_modulus == 8.1e10 and steel.density == 7850
    (shaft,) = cfg.shafts
    assert shaft.name == 'axle' and shaft.material == 'steel' and shaft.speed_ratio == 1.0
    (seg,) = shaft.segments
    assert (seg.length, seg.outer_diameter, seg.inner_diameter, seg.elements) == (2.1, 0.2, 0.065, 20)
    assert shaft.components == [] and cfg.meshes == [] and cfg.wheel_rail is None
    assert cfg.source == str(tmp_path / 'machine.yaml')


def test_default_config_loads_and_is_the_paper_machine():
    path = default_config_path()
    assert os.path.exists(path) and path.endswith(os.path.join('config', 'crh_default.yaml'))
    cfg = load_config(path)
    _, pinion = cfg.component('pinion')
    _, gear = cfg.component('big_gear')
    assert (pinion.teeth, gear.teeth, pinion.module) == (14, 63, 0.006)          # paper §4
    axle = next(s for s in cfg.shafts if s.name == 'axle')
    assert axle.length == pytest.approx(2.1)
    assert axle.segments[0].outer_diameter == 0.2 and axle.segments[0].inner_diameter == 0.065
    assert cfg.component('wheel_left')[1].mass == 305.0
    assert cfg.component('bearing_left')[1].rollers == 17
    assert axle.speed_ratio == pytest.approx(-14 / 63)


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d['shafts'][0]['segments'].append({'length': -1.0, 'outer_diameter': 0.2}),
     'shafts[0].segments[1].length: must be > 0'),
    (lambda d: d['shafts'][0]['segments'][0].update(length=0),
     'shafts[0].segments[0].length: must be > 0'),
    (lambda d: d['shafts'][0]['segments'][0].update(inner_diameter=0.3),
     'shafts[0].segments[0].inner_diameter: must be < outer_diameter'),
    (lambda d: d['shafts'][0]['segments'][0].update(elements=0),
     'shafts[0].segments[0].elements: must be >= 1'),
    (lambda d: d['materials']['steel'].update(density=-7850),
     'materials.steel.density: must be > 0'),
    (lambda d: d['shafts'][0].update(material='titanium'),
     "shafts[0].material: unknown material 'titanium'"),
    (lambda d: d['shafts'][0].pop('material'),
     'shafts[0].material: required field is missing'),
    (lambda d: d.pop('shafts'),
     'shafts: required list is missing'),
    (lambda d: d['shafts'][0].update(components=[{'type': 'disk', 'name': 'd', 'position': 3.0, 'mass': 1.0}]),
     'shafts[0].components[0].position: must be within the shaft length'),
    (lambda d: d['shafts'][0].update(components=[{'type': 'flywheel', 'name': 'd', 'position': 1.0}]),
     'shafts[0].components[0].type: must be one of'),
])
def test_bad_values_name_the_field(mutate, message):
    data = minimal()
    mutate(data)
    assert error_of(data).startswith(message)


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d['shafts'][0]['segments'][0].update(lenght=2.0), 'shafts[0].segments[0].lenght: unknown field'),
    (lambda d: d.update(dampng={'ratio': 0.02}), 'dampng: unknown field'),
    (lambda d: d['materials']['steel'].update(poisson=0.3), 'materials.steel.poisson: unknown field'),
    (lambda d: d['shafts'][0].update(colour='red'), 'shafts[0].colour: unknown field'),
])
def test_unknown_fields_are_rejected(mutate, message):
    data = minimal()
    mutate(data)
    msg = error_of(data)
    assert msg.startswith(message)
    assert 'known:' in msg                      # and the message lists what would be accepted


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d['shafts'][0]['segments'][0].update(length='long'), 'shafts[0].segments[0].length: must be a number'),
    (lambda d: d['shafts'][0]['segments'][0].update(length=True), 'shafts[0].segments[0].length: must be a number'),
    (lambda d: d['shafts'][0]['segments'][0].update(elements=2.5), 'shafts[0].segments[0].elements: must be an integer'),
    (lambda d: d['shafts'][0].update(segments={'length': 1.0}), 'shafts[0].segments: must be a list'),
    (lambda d: d.update(materials=['steel']), 'materials: must be a mapping'),
    (lambda d: d['shafts'][0].update(name=3), 'shafts[0].name: must be a non-empty string'),
    (lambda d: d['shafts'][0]['segments'][0].update(length=float('inf')), 'shafts[0].segments[0].length: must be finite'),
])
def test_wrong_types_name_the_field(mutate, message):
    data = minimal()
    mutate(data)
    assert error_of(data).startswith(message)


def test_cross_field_checks():
    data = yaml_load(open(default_config_path(), encoding='utf-8'))
    data['shafts'][1]['speed_ratio'] = -0.25
    assert error_of(data).startswith('shafts[1].speed_ratio: must be -0.2222222222')
    data = yaml_load(open(default_config_path(), encoding='utf-8'))
    data['meshes'][0]['gear'] = 'wheel_left'
    assert error_of(data).startswith("meshes[0].gear: 'wheel_left' is not a gear component")
    data = yaml_load(open(default_config_path(), encoding='utf-8'))
    data['wheel_rail']['wheels'] = ['wheel_left', 'pinion']
    assert error_of(data).startswith("wheel_rail.wheels[1]: 'pinion' is not a wheel component")
    data = yaml_load(open(default_config_path(), encoding='utf-8'))
    data['shafts'][1]['components'][0]['support_stiffness'] = [1e6, 0, 1e6]
    assert error_of(data).startswith('shafts[1].components[0].support_stiffness: a housing with mass needs')


def test_yaml_syntax_error_gives_line(tmp_path):
    broken = MINIMAL.replace('density: 7850}', 'density: 7850')
    with pytest.raises(ConfigError) as exc:
        load_config(write(tmp_path, broken))
    msg = str(exc.value)
    assert 'machine.yaml: not valid YAML (line ' in msg
    assert '\n' not in msg


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(ConfigError, match='file not found'):
        load_config(tmp_path / 'nope.yaml')
    with pytest.raises(ConfigError, match='file is empty'):
        load_config(write(tmp_path, '# nothing here\n'))
    with pytest.raises(ConfigError, match=r'^<top>: must be a mapping'):
        load_config(write(tmp_path, '- 1\n- 2\n'))


def run_cli(*args):
    return cli_process.run_cli(*args, timeout=120)


@pytest.mark.parametrize('text, needle', [
    (MINIMAL.replace('length: 2.1', 'length: -2.1'), 'shafts[0].segments[0].length: must be > 0, got -2.1'),
    (MINIMAL.replace('density: 7850}', 'density: 7850'), 'not valid YAML (line'),
    (MINIMAL + 'gearz: []\n', 'gearz: unknown field'),
    (MINIMAL.replace('elements: 20', 'elements: twenty'), 'shafts[0].segments[0].elements: must be an integer'),
])
def test_cli_prints_one_line_and_exits_2(tmp_path, text, needle):
    path = write(tmp_path, text)
    for cmd in (['modal', '--speed', '10'], ['campbell', '--speeds', '0:100:3'],
                ['frf', '--speed', '10', '--input', 'axle:z', '--output', 'axle:z']):
        r = run_cli(cmd[0], '--config', str(path), *cmd[1:])
        assert r.returncode == 2, (cmd, r.stderr)
        assert 'Traceback' not in r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, r.stderr
        assert lines[0].startswith(f'loco-vib {cmd[0]}: ') and needle in lines[0]
        assert r.stdout == ''
