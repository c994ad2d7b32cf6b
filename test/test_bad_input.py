"""Bad input through the real command line (issue 12, items 2-4): a directory or a non-UTF-8 file as
--config, and sizes out of range, are refused with one line naming the file or the field and the
limit, exit code 2, no traceback, and promptly (the 100-million-element config grew to 13.5 GB)."""
import copy
import os
import re

import pytest
import yaml

from loco_vib.config import ConfigError, default_config_path, load_config, parse_config
from loco_vib.config import limits as L
from loco_vib.config.loader import yaml_load
from paper_shaft import MINIMAL_YAML
import cli_process


def run_cli(*args, timeout=120):
    return cli_process.run_cli(*args, timeout=timeout)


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
    assert error_of(data) == "meshes[0].shape.harmonics[1]: must be a number, got 'a lot'"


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


# --- non-finite numbers ------------------------------------------------------------------------------
# YAML reads .nan / .inf / -.inf as floats and 400 digits as an int beyond the float range; NaN passes
# every < and > test, so each loader must refuse them by the one rule (limits.finite_number), naming
# the field by its path in the file. Each case is the shipped file, one value replaced, written back
# as YAML text (yaml.safe_dump spells NaN ``.nan``) and read by the loader's own file reader.

NON_FINITE = {'nan': float('nan'), 'inf': float('inf'), '-inf': float('-inf')}
HUGE_INT = 10 ** 400


def _bearing_index(data):
    return next(i for i, c in enumerate(data['shafts'][0]['components']) if c['type'] == 'bearing')


def _load_mutated(tmp_path, mutate):
    data = default_data()
    where = mutate(data)
    path = tmp_path / 'machine.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    return str(exc.value), where


def _bearing_field(key, value):
    def mutate(data):
        i = _bearing_index(data)
        data['shafts'][0]['components'][i][key] = value
        return f'shafts[0].components[{i}].{key}'
    return mutate


@pytest.mark.parametrize('bad', NON_FINITE, ids=str)
@pytest.mark.parametrize('field, entry', [
    ('support_stiffness', lambda x: [x, 1e7, 1e6]),        # vector3, first entry
    ('support_stiffness', lambda x: [1e8, 1e7, x]),        # vector3, last entry
    ('support_damping', lambda x: [2e4, x, 2e4]),
])
def test_non_finite_vector3_entry_is_refused_naming_the_entry(tmp_path, bad, field, entry):
    value = NON_FINITE[bad]
    v = entry(value)
    k = next(i for i, x in enumerate(v) if x is value)
    msg, where = _load_mutated(tmp_path, _bearing_field(field, v))
    assert msg == f'{where}[{k}]: must be finite, got {value!r}'


@pytest.mark.parametrize('bad', NON_FINITE, ids=str)
def test_non_finite_scalar_is_refused_naming_the_field(tmp_path, bad):
    value = NON_FINITE[bad]
    msg, where = _load_mutated(tmp_path, _bearing_field('support_damping', value))   # one number for x, y, z
    assert msg == f'{where}: must be finite, got {value!r}'
    msg, where = _load_mutated(tmp_path, _bearing_field('contact_stiffness', value))
    assert msg == f'{where}: must be finite, got {value!r}'


@pytest.mark.parametrize('bad', NON_FINITE, ids=str)
def test_non_finite_list_entry_is_refused_naming_the_entry(tmp_path, bad):
    value = NON_FINITE[bad]

    def mutate(data):
        data['meshes'][0].setdefault('shape', {})['harmonics'] = [1.0, 0.3, value]
        return 'meshes[0].shape.harmonics[2]'
    msg, where = _load_mutated(tmp_path, mutate)
    assert msg == f'{where}: must be finite, got {value!r}'


def test_integer_beyond_the_float_range_is_refused_not_a_crash(tmp_path):
    """float(10**400) raises OverflowError, which escaped every loader as a traceback."""
    cases = [_bearing_field('contact_stiffness', HUGE_INT), _bearing_field('support_damping', HUGE_INT),
             _bearing_field('support_stiffness', [1e8, HUGE_INT, 1e8])]
    for mutate in cases:
        msg, where = _load_mutated(tmp_path, mutate)
        assert msg.startswith(f'{where}') and 'must be finite (within ±1.8e+308), got an integer of about 401 ' \
            'digits' in msg, msg

    def elements(data):
        data['shafts'][0]['segments'][0]['elements'] = HUGE_INT
        return 'shafts[0].segments[0].elements'
    msg, where = _load_mutated(tmp_path, elements)      # a SizeLimit field: the same rule, and its limit
    assert msg.startswith(f'{where}: must be finite') and '(FE elements per segment)' in msg, msg


def _numeric_leaves(tree, path=(), shown=''):
    """(path tuple, path as the loaders print it, value) of every int/float leaf of a YAML tree."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _numeric_leaves(v, path + (k,), f'{shown}.{k}' if shown else str(k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _numeric_leaves(v, path + (i,), f'{shown}[{i}]')
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield path, shown, tree


def _replaced(data, path, value):
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _refusals(parse, error, data):
    """For every numeric leaf of ``data`` and each non-finite value: the one-line message of
    ``parse(data with that leaf replaced)``; asserts the message names the leaf and the limit."""
    leaves = list(_numeric_leaves(data))
    assert len(leaves) > 5
    for path, shown, original in leaves:
        for value in NON_FINITE.values():
            with pytest.raises(error) as exc:
                parse(_replaced(data, path, value))
            msg = str(exc.value)
            assert '\n' not in msg
            integer = isinstance(original, int) and 'must be an integer' in msg     # e.g. elements, seed
            # a size limit names what it bounds: 'duration_s: must be finite (simulated time of ...), got nan'
            finite = re.search(rf'must be finite( \([^()]*\))?, got {re.escape(repr(value))}', msg)
            assert msg.startswith(f'{shown}: ') and (integer or finite), (shown, value, msg)


def test_every_number_of_the_default_machine_refuses_nan_and_inf():
    _refusals(parse_config, ConfigError, default_data())


@pytest.mark.parametrize('name', ['outer_race_spall_growth', 'braking_wheel_flat'])
def test_every_number_of_a_shipped_scenario_refuses_nan_and_inf(name):
    from loco_vib.sim.scenario import ScenarioError, parse_scenario
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, 'config', 'scenarios', f'{name}.yaml')) as f:
        _refusals(parse_scenario, ScenarioError, yaml_load(f))


def test_every_number_of_the_example_dataset_spec_refuses_nan_and_inf():
    from loco_vib.dataset.spec import SpecError, parse_spec
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, 'examples', 'dataset_outer_race.yaml')) as f:
        _refusals(parse_spec, SpecError, yaml_load(f))


@pytest.mark.parametrize('sweep, needle', [
    ({'speed_rpm': {'start': 0, 'stop': float('inf'), 'step': 100}}, 'sweep.speed_rpm.stop: must be finite, got inf'),
    ({'speed_rpm': {'start': float('nan'), 'stop': 100, 'num': 3}}, 'sweep.speed_rpm.start: must be finite, got nan'),
    ({'speed_rpm': {'start': 0, 'stop': 100, 'step': float('nan')}}, 'sweep.speed_rpm.step: must be finite, got nan'),
    ({'speed_rpm': {'start': -1e308, 'stop': 1e308, 'step': 1e-300}},   # stop - start overflows to inf
     'sweep.speed_rpm: range gives more than 1000000 values (need 1..1000000)'),
    ({'speed_rpm': {'start': 0, 'stop': 100, 'num': 10 ** 12}}, 'sweep.speed_rpm.num: must be <= 1000000'),
])
def test_dataset_sweep_ranges_refuse_non_finite_and_unbounded_values(tmp_path, sweep, needle):
    from loco_vib.dataset.spec import SpecError, load_spec
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump({'base': {'duration_s': 1.0}, 'sweep': sweep}))
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    assert str(exc.value).startswith(needle), str(exc.value)


def test_dataset_seed_count_is_bounded():
    """seeds: 10**30 made list(range(...)) raise OverflowError (and 10**9 would fill the memory)."""
    from loco_vib.dataset.spec import SpecError, parse_spec
    with pytest.raises(SpecError, match=r'^seeds: must be <= 1000000, got 10{30}$'):
        parse_spec({'base': {'duration_s': 1.0}, 'seeds': 10 ** 30})


def test_finite_number_rule():
    assert L.finite_number('x', 3) == 3.0 and isinstance(L.finite_number('x', 3), float)
    for bad, text in ((float('nan'), 'x: must be finite, got nan'), (float('-inf'), 'x: must be finite, got -inf'),
                      ('3', "x: must be a number, got '3'"), (True, 'x: must be a number, got True'),
                      (10 ** 400, 'x: must be finite (within ±1.8e+308), got an integer of about 401 digits'),
                      (10 ** 5000, 'x: must be finite (within ±1.8e+308), got an integer of about 5001 digits')):
        with pytest.raises(L.LimitError) as exc:
            L.finite_number('x', bad)
        assert str(exc.value) == text
    with pytest.raises(L.LimitError, match=r"^x: must be a number in rpm \(motor\), got 'fast'$"):
        L.finite_number('x', 'fast', kind='a number in rpm', note=' (motor)')
    with pytest.raises(L.LimitError, match=r'^x: must be finite \(widgets\), got nan$'):
        L.SizeLimit('widgets', 1, 10).check('x', float('nan'))


def test_non_finite_setting_is_refused_by_the_settings_table():
    from loco_vib.sim.settings import SettingError, validate_setting
    for value in NON_FINITE.values():
        with pytest.raises(SettingError) as exc:
            validate_setting('speed_rpm', value)
        assert str(exc.value) == f'speed_rpm: must be finite, got {value!r}'


def test_non_finite_node_parameter_is_refused_by_the_same_rule():
    """Node-only parameters (not in the settings table) go through ros.params.check_spec_value."""
    from loco_vib.ros.params import check_spec_value
    from loco_vib.ros.replay_node import REPLAY_SPECS
    from loco_vib.sim.settings import SettingError
    rate = next(s for s in REPLAY_SPECS if s.name == 'rate')
    assert check_spec_value(rate, 2) == 2.0
    for value in NON_FINITE.values():
        with pytest.raises(SettingError) as exc:
            check_spec_value(rate, value)
        assert str(exc.value) == f'rate: must be finite, got {value!r}'


# --- numeric command-line flags --------------------------------------------------------------------
# argparse's type=float reads 'nan', 'inf' and '-inf' as floats, and NaN passes every < and > test:
# each numeric flag goes through the one rule (limits.number_in_range, on top of finite_number), with
# the ordering checks of its range, and is refused before any model is built or node started.

FRF = ['frf', '--input', 'axle:z', '--output', 'axle:z']


@pytest.mark.parametrize('argv, message', [
    (['modal', '--speed', 'nan'], '--speed: must be finite, >= 0 rad/s and <= 942.478 rad/s (motor shaft speed), got nan'),
    (['modal', '--speed=-inf'], '--speed: must be finite, >= 0 rad/s and <= 942.478 rad/s (motor shaft speed), got -inf'),
    (['modal', '--speed=-1'], '--speed: must be >= 0 rad/s (motor shaft speed), got -1'),
    (FRF + ['--speed', 'inf'], '--speed: must be finite, >= 0 rad/s and <= 942.478 rad/s (motor shaft speed), got inf'),
    (FRF + ['--speed', '1', '--fmin', 'nan'], '--fmin: must be finite and > 0 Hz, got nan'),
    (FRF + ['--speed', '1', '--fmin=-1'], '--fmin: must be > 0 Hz, got -1'),
    (FRF + ['--speed', '1', '--fmin', '0'], '--fmin: must be > 0 Hz, got 0'),
    (FRF + ['--speed', '1', '--fmax', 'inf'], '--fmax: must be finite and > 1 Hz (above --fmin), got inf'),
    (FRF + ['--speed', '1', '--fmin', '10', '--fmax', '5'], '--fmax: must be > 10 Hz (above --fmin), got 5'),
    (FRF + ['--speed', '1', '--fmin', '10', '--fmax', '10'], '--fmax: must be > 10 Hz (above --fmin), got 10'),
    (['campbell', '--speeds', 'nan:100:3'], '--speeds A: must be finite, >= 0 rad/s and <= 942.478 rad/s (first motor speed), got nan'),
    (['campbell', '--speeds=-1:100:3'], '--speeds A: must be >= 0 rad/s (first motor speed), got -1'),
    (['campbell', '--speeds', '0:inf:3'], '--speeds B: must be finite, > 0 rad/s and <= 942.478 rad/s (above A), got inf'),
    (['campbell', '--speeds', '0:nan:3'], '--speeds B: must be finite, > 0 rad/s and <= 942.478 rad/s (above A), got nan'),
    # twice the simulator's top speed (4500 rpm): a typo is refused instead of solved
    (['modal', '--speed', '1e9'], '--speed: must be <= 942.478 rad/s (motor shaft speed), got 1000000000'),
    (FRF + ['--speed', '943'], '--speed: must be <= 942.478 rad/s (motor shaft speed), got 943'),
    (['campbell', '--speeds', '0:1e6:3'], '--speeds B: must be <= 942.478 rad/s (above A), got 1000000'),
    (['campbell', '--speeds', '100:50:3'], '--speeds B: must be > 100 rad/s (above A), got 50'),
    (['campbell', '--speeds', '50:50:3'], '--speeds B: must be > 50 rad/s (above A), got 50'),
    (['replay', 'x.mcap', '--rate', 'inf'], '--rate: must be finite, >= 0.001 and <= 1000, got inf'),
    (['replay', 'x.mcap', '--rate', '0'], '--rate: must be >= 0.001, got 0'),
    (['replay', 'x.mcap', '--start-offset', 'nan'], '--start-offset: must be finite, >= 0 s and <= 1000000000 s, got nan'),
    (['replay', 'x.mcap', '--start-offset=-1'], '--start-offset: must be >= 0 s, got -1'),
    (['replay', 'x.mcap', '--clock', 'inf'], '--clock: must be finite, >= 0.1 Hz and <= 10000 Hz, got inf'),
    (['replay', 'x.mcap', '--wait-for-subscribers', 'nan'],
     '--wait-for-subscribers: must be finite, >= 0 s and <= 3600 s, got nan'),
    (['record', '--out', '{tmp}/b', '--duration', 'inf'], '--duration: must be finite, > 0 s and <= 10000000 s, got inf'),
    (['record', '--out', '{tmp}/b', '--max-rate', 'nan'], '--max-rate: must be finite, > 0 Hz and <= 1000000 Hz, got nan'),
    (['record', '--out', '{tmp}/b', '--split-duration', '0'], '--split-duration: must be > 0 s, got 0'),
    (['record', '--out', '{tmp}/b', '--min-free=-1'], '--min-free: must be >= 0 bytes, got -1'),
    (['diag', '--duration', 'nan'], '--duration: must be finite and >= 0 s (0 = no limit), got nan'),
    (['diag', '--timeout', 'inf'], '--timeout: must be finite and >= 0 s (0 = no limit), got inf'),
    (['diag', '--count=-1'], '--count: must be >= 0 (0 = no limit), got -1'),
    (['param', 'get', '/n', '--timeout', 'nan'], '--timeout: must be finite and > 0 s, got nan'),
    (['param', 'get', '/n', '--timeout', '0'], '--timeout: must be > 0 s, got 0'),
    (['analyze', '{tmp}', '--window', 'inf'], 'window_s: must be finite (analysis window length), got inf'),
    (['analyze', '{tmp}', '--update-period=-1'], 'update_period_s: must be >= 0.05 s (time between analyses), got -1'),
    # MonitorSettings' range is the monitor node's parameter range; 1e300 used to analyse one degenerate window
    (['analyze', '{tmp}', '--window', '1e300'], 'window_s: must be <= 60 s (analysis window length), got 1e+300'),
    (['analyze', '{tmp}', '--update-period', '1e300'],
     'update_period_s: must be <= 60 s (time between analyses), got 1e+300'),
    (['analyze', '{tmp}', '--speed-rpm', 'nan'], '--speed-rpm: must be finite and >= 0 rpm (0 = none), got nan'),
    (['export', '{tmp}', '--window-s', 'inf', '--out', '{tmp}/w.npz'], 'window_s: must be finite and > 0 s, got inf'),
    (['export', '{tmp}', '--hop-s', 'nan', '--out', '{tmp}/w.npz'], 'hop_s: must be finite and > 0 s, got nan'),
], ids=lambda v: ' '.join(v) if isinstance(v, list) else None)
def test_numeric_flags_refuse_nan_inf_negative_and_reversed(tmp_path, argv, message):
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    line = one_line_error(run_cli(*argv, timeout=60), argv[0])
    assert line == f'loco-vib {argv[0]}: {message}'
    assert not os.path.exists(tmp_path / 'b')


def test_flag_range_is_the_node_parameter_range():
    """replay and record check their flags against the node's own parameter specs (one range each)."""
    from loco_vib.ros.params import check_flag
    from loco_vib.ros.replay_node import REPLAY_SPECS
    from loco_vib.sim.settings import SettingSpec
    rate = next(s for s in REPLAY_SPECS if s.name == 'rate')
    assert check_flag('--rate', rate, rate.max) == rate.max
    with pytest.raises(L.LimitError, match=rf'^--rate: must be <= {rate.max:g}, got {2 * rate.max:g}$'):
        check_flag('--rate', rate, 2 * rate.max, error=L.LimitError)
    spec = SettingSpec('x_s', 0.0, 'test', 's', 0.0, 5.0)
    assert check_flag('--x', spec, 0) == 0.0
    with pytest.raises(L.LimitError, match=r'^--x: must be > 0 s, got 0$'):
        check_flag('--x', spec, 0, lo_open=True, error=L.LimitError)


def test_number_in_range_rule():
    f = L.number_in_range
    assert f('x', 0, lo=0) == 0.0 and f('x', 5, hi=5) == 5.0 and f('x', 1e300) == 1e300
    for kwargs, bad, text in (
            (dict(lo=0, lo_open=True, unit='Hz'), 0, 'x: must be > 0 Hz, got 0'),
            (dict(lo=0, unit='Hz'), -0.5, 'x: must be >= 0 Hz, got -0.5'),
            (dict(lo=1, hi=2, note=' (why)'), 3, 'x: must be <= 2 (why), got 3'),
            (dict(lo=1, hi=2, note=' (why)'), 0, 'x: must be >= 1 (why), got 0'),
            (dict(lo=1, hi=2, unit='s'), float('nan'), 'x: must be finite, >= 1 s and <= 2 s, got nan'),
            (dict(lo=2.5, lo_open=True), float('-inf'), 'x: must be finite and > 2.5, got -inf'),
            (dict(hi=2), float('inf'), 'x: must be finite and <= 2, got inf'),
            ({}, float('nan'), 'x: must be finite, got nan'),
            (dict(lo=0), '1', "x: must be a number and >= 0, got '1'")):
        with pytest.raises(L.LimitError) as exc:
            f('x', bad, **kwargs)
        assert str(exc.value) == text


def test_monitor_window_range_is_one_definition():
    """The monitor node's window_s/update_period_s descriptors and MonitorSettings (analyze, score)
    accept and refuse the same values: both read config.limits."""
    from loco_vib.monitor import MonitorSettings
    from loco_vib.ros.monitor_node import MONITOR_SPECS
    specs = {s.name: s for s in MONITOR_SPECS}
    for name, other in (('window_s', {'update_period_s': 0.5}), ('update_period_s', {'window_s': 1.0})):
        spec = specs[name]
        for ok in (spec.min, spec.max):
            MonitorSettings(**{name: ok}, **other)
        for bad in (spec.min * 0.99, spec.max * 1.01):
            with pytest.raises(ValueError, match=rf'^{name}: must be '):
                MonitorSettings(**{name: bad}, **other)


def test_an_explicit_demod_band_is_used_as_given_and_refused_past_nyquist():
    """`analyze --demod-band lo,hi` demodulates that band (bags/sample: 20 kHz); one reaching past the
    Nyquist frequency (10 kHz) used to be cut there without a word and is now refused in one line."""
    from loco_vib.monitor import DemodBandError, MonitorSettings, analyze_bag
    sample = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'bags', 'sample')
    result = analyze_bag(sample, points={'bearing_left'}, settings=MonitorSettings(demod_band=(6000.0, 9000.0)))
    bands = [tuple(s['demod_band_hz']) for s in result['bearing_left']['summaries'] if s['evaluated']]
    # the band in bins of the order-tracked window (about 1 Hz at a 1 s window)
    assert bands and all(b == pytest.approx((6000.0, 9000.0), abs=1.5) for b in bands), bands
    with pytest.raises(DemodBandError):
        analyze_bag(sample, points={'bearing_left'}, settings=MonitorSettings(demod_band=(9000.0, 30000.0)))
    line = one_line_error(run_cli('analyze', sample, '--demod-band', '9000,30000', timeout=60), 'analyze')
    assert line == ('loco-vib analyze: --demod-band: 9000-30000 Hz: the top must be <= the Nyquist frequency, '
                    '10000 Hz for a 20000 Hz stream')
