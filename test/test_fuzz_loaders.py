"""Fuzz the file loaders (issue 12) on random YAML: random documents, random bytes, and the valid
file with one field replaced, deleted or added anywhere in its tree. Properties: the loader returns
or raises its own error type with a one-line message (never another exception), and the valid file
loads normally after any of it.

Each loader (machine config, scenario, dataset SPEC) is one ``LoaderCase`` in ``LOADERS``; another
loader joins every test here with one line::

    LoaderCase('name', load_function, ItsError, lambda: path_of_a_valid_file),
"""
import copy
from dataclasses import dataclass
from typing import Callable

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import os

from loco_vib.config import ConfigError, default_config_path, load_config
from loco_vib.config.loader import yaml_load
from loco_vib.dataset.spec import SpecError, load_spec
from loco_vib.sim.scenario import ScenarioError, load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclass(frozen=True)
class LoaderCase:
    name: str
    load: Callable            # path -> parsed object, raises ``error`` on bad input
    error: type               # the loader's own (ValueError) error type
    valid_path: Callable      # () -> path of a file the loader accepts


LOADERS = [
    LoaderCase('config', load_config, ConfigError, default_config_path),
    LoaderCase('scenario', load_scenario, ScenarioError,
               lambda: os.path.join(ROOT, 'config', 'scenarios', 'outer_race_spall_growth.yaml')),
    LoaderCase('spec', load_spec, SpecError, lambda: os.path.join(ROOT, 'examples', 'dataset_outer_race.yaml')),
]

FUZZ = settings(derandomize=True, deadline=None, max_examples=100, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large])

SCALARS = (st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12) | st.integers()
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
           | st.sampled_from(['steel', 'wheel', 'bearing', 'gear', 'axle', 'motor_shaft', 'fourier', 'german_low']))
KEYS = st.text(max_size=10) | st.sampled_from(
    ['materials', 'shafts', 'segments', 'components', 'meshes', 'elements', 'rollers', 'teeth', 'type',
     'name', 'position', 'material', 'length', 'outer_diameter', 'harmonics', 'wheel_rail', 'wheels'])
VALUES = st.recursive(SCALARS, lambda kids: st.lists(kids, max_size=4) | st.dictionaries(KEYS, kids, max_size=4),
                      max_leaves=20)


def write_yaml(tmp_path, data, name='fuzz.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    return path


def check_one(case, path):
    """The loader's contract on one file: a result or its own one-line error, nothing else."""
    try:
        return case.load(path)
    except case.error as exc:
        msg = str(exc)
        assert msg and '\n' not in msg, msg
        return None


def valid_data(case):
    with open(case.valid_path(), encoding='utf-8') as f:
        return yaml_load(f)


def paths_of(tree, prefix=()):
    """Every (path tuple) to a node of a YAML tree, the root included."""
    yield prefix
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from paths_of(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from paths_of(v, prefix + (i,))


def mutated(data, path, action, value):
    data = copy.deepcopy(data)
    if not path:
        return value
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    if action == 'replace':
        parent[last] = value
    elif action == 'delete':
        del parent[last]
    elif action == 'add' and isinstance(parent, dict):
        parent[f'fuzz_{last}'] = value
    elif action == 'add':
        parent.append(value)
    return data


@pytest.fixture(params=LOADERS, ids=lambda c: c.name)
def case(request):
    return request.param


@FUZZ
@given(doc=VALUES)
def test_random_documents(case, tmp_path_factory, doc):
    tmp = tmp_path_factory.mktemp('doc')
    check_one(case, write_yaml(tmp, doc))
    assert check_one(case, case.valid_path()) is not None


@FUZZ
@given(raw=st.binary(max_size=300) | st.text(max_size=300).map(lambda t: t.encode('utf-8')))
def test_random_bytes(case, tmp_path_factory, raw):
    path = tmp_path_factory.mktemp('raw') / 'raw.yaml'
    path.write_bytes(raw)
    check_one(case, path)


@FUZZ
@given(data=st.data())
def test_one_field_broken_anywhere(case, tmp_path_factory, data):
    good = valid_data(case)
    paths = list(paths_of(good))
    path = data.draw(st.sampled_from(paths), label='path')
    action = data.draw(st.sampled_from(['replace', 'replace', 'delete', 'add']) if path else st.just('replace'),
                       label='action')
    value = data.draw(VALUES, label='value')
    tmp = tmp_path_factory.mktemp('mut')
    check_one(case, write_yaml(tmp, mutated(good, path, action, value)))
    assert check_one(case, case.valid_path()) is not None        # valid input after bad is fine


def test_yaml_features_a_hostile_file_may_use(case, tmp_path):
    """Anchors that nest deeply, a self-referencing alias, a huge integer, tags PyYAML's safe loader
    refuses: each is a one-line error or a result."""
    texts = ['a: &x [*x]\n',
             'a: &a [1]\n' + ''.join(f'{c}: &{c} [*{p}, *{p}, *{p}]\n' for p, c in zip('abcdefgh', 'bcdefghi')),
             'materials: {steel: {youngs_modulus: 1' + '0' * 5000 + '}}\n',
             '!!python/object:os.system {}\n',
             'x: !!binary AAAA\n', '[' * 2000 + ']' * 2000 + '\n', '\t\x00\n']
    for i, text in enumerate(texts):
        p = tmp_path / f'h{i}.yaml'
        p.write_text(text)
        check_one(case, p)
