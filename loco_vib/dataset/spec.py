"""A dataset SPEC (YAML): a base run, sweep axes and seeds, expanded into runs with content ids.

    base: {duration_s: 10, speed_rpm: 3200}         # run options and simulator settings
                                                     # or {scenario: config/scenarios/NAME.yaml}
    sweep:
      speed_rpm: [1600, 3200]                        # a list of values ...
      torque_nm: {start: 1000, stop: 3000, num: 3}   # ... or a range (num points, or a step)
      fault.bearing_left.outer_race_depth_mm: [0.0, 0.05, 0.1]
    seeds: 2                                         # 0..N-1, or a list of seeds
    outputs: [bag]                                   # bag and/or windows
    window_s: 1.0                                    # windows: length (and window_format: npz|parquet)
    retries: 1                                       # extra attempts of a failing run

Any name of the settings table (loco_vib.sim.settings) may be set in ``base`` or swept, checked by
its ``validate_setting``; the run options below may be too. With ``base.scenario`` (a scenario file,
loco_vib.sim.scenario) each run plays that scenario: ``duration_s`` is optional (default the file's),
and a setting given in base or swept sets the scenario's ``initial`` value (one the scenario's events
drive is refused). Labels then come from the faults the scenario reaches and its first fault event. A run's id is a hash of everything that
determines its output: the machine config's content, the full settings, the run options, the seed.
"""
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field

from ..config import ConfigError, default_config_path, parse_config
from ..config import limits
from ..config.limits import LimitError, at_least_one_sample, finite_number, shown
from ..config.loader import field_name, read_yaml_file
from ..sim.integrator import config_settings
from ..sim.settings import SPECS_BY_NAME, SettingError, SimulationSettings, fault_kind, validate_setting

ID_LENGTH = 16
MAX_RUNS = 1_000_000
OUTPUTS = ('bag', 'windows')
WINDOW_FORMATS = ('npz', 'parquet')
TOP_KEYS = ('base', 'sweep', 'seeds', 'outputs', 'window_s', 'window_format', 'retries')


class SpecError(ValueError):
    """A dataset SPEC that cannot be run; the message names the field and the limit."""


def _number(where, value, *, minimum=None, above=None, maximum=None, integer=False):
    """``value`` (an int when ``integer``) if it is a finite number within the bounds, else SpecError."""
    kind = 'an integer' if integer else 'a number'
    if integer and not isinstance(value, int):
        raise SpecError(f'{where}: must be {kind}, got {shown(value)}')
    finite_number(where, value, kind=kind, error=SpecError)
    if minimum is not None and value < minimum:
        raise SpecError(f'{where}: must be >= {minimum}, got {value!r}')
    if above is not None and not value > above:
        raise SpecError(f'{where}: must be > {above}, got {value!r}')
    if maximum is not None and value > maximum:
        raise SpecError(f'{where}: must be <= {maximum}, got {value!r}')
    return value


def _limited(limit):
    """Check of a run option against its config.limits range (the one `loco-vib simulate` applies)."""
    def check(where, value):
        try:
            return limit.check(where, value)
        except LimitError as exc:
            raise SpecError(str(exc)) from None
    return check


# Run options beside the settings table (the `loco-vib simulate` options a run needs): name -> check.
RUN_OPTIONS = {
    'duration_s': _limited(limits.SIMULATE_DURATION_S),
    'sample_rate_hz': _limited(limits.SAMPLE_RATE_HZ),
    'block_size': _limited(limits.BLOCK_SIZE),
    'fault_onset_s': lambda w, v: float(_number(w, v, minimum=0)),
    'start_time_ns': lambda w, v: _number(w, v, minimum=limits.START_TIME_NS.lo, maximum=limits.START_TIME_NS.hi,
                                          integer=True),
    'config': lambda w, v: v if isinstance(v, str) and v else _raise(f'{w}: must be a path to a machine YAML'),
}
RUN_DEFAULTS = {'sample_rate_hz': 20000.0, 'block_size': 1000, 'fault_onset_s': 0.0,
                'start_time_ns': 1_700_000_000_000_000_000}


def _raise(message):
    raise SpecError(message)


def check_value(where, name, value):
    """``value`` of setting or run option ``name`` converted, or SpecError naming ``where``."""
    if name in RUN_OPTIONS:
        return RUN_OPTIONS[name](where, value)
    if name == 'scenario':
        if not isinstance(value, str) or not value:
            raise SpecError(f'{where}: must be the path of a scenario YAML file, got {value!r}')
        return value
    if name not in SPECS_BY_NAME:
        raise SpecError(f'{where}: unknown parameter {name!r} (not in the settings table or the run options '
                        f'{", ".join(RUN_OPTIONS)})')
    try:
        return validate_setting(name, value)
    except SettingError as exc:
        detail = str(exc).split(': ', 1)[-1]
        raise SpecError(f'{where}: {detail}') from None


def _axis_values(name, value):
    where = f'sweep.{field_name(name)}'
    if name not in RUN_OPTIONS and name not in SPECS_BY_NAME:
        check_value(where, name, None)      # raises: unknown parameter (or scenario)
    if isinstance(value, dict):
        extra = set(value) - {'start', 'stop', 'num', 'step'}
        if extra or 'start' not in value or 'stop' not in value or ('num' in value) == ('step' in value):
            raise SpecError(f'{where}: a range is {{start, stop, num}} or {{start, stop, step}}, got {value!r}')
        start = _number(f'{where}.start', value['start'])
        stop = _number(f'{where}.stop', value['stop'])
        if 'num' in value:
            num = _number(f'{where}.num', value['num'], minimum=1, maximum=MAX_RUNS, integer=True)
            values = [start + (stop - start) * k / (num - 1) for k in range(num)] if num > 1 else [start]
        else:
            step = _number(f'{where}.step', value['step'], above=0)
            span = (stop - start) / step * (1 + 1e-12)       # inf when stop - start overflows a float
            if not 0 <= span < MAX_RUNS:
                count = 0 if span < 0 else f'more than {MAX_RUNS}'
                raise SpecError(f'{where}: range gives {count} values (need 1..{MAX_RUNS})')
            values = [start + k * step for k in range(math.floor(span) + 1)]
        spec = SPECS_BY_NAME.get(name)
        if spec is not None and type(spec.default) is int:      # an integer setting (a polygon's order)
            odd = next((v for v in values if not float(v).is_integer()), None)
            if odd is not None:
                raise SpecError(f'{where}: the range gives {odd:g}, not an integer ({name} is an integer '
                                'setting: give integer start, stop and step)')
            values = [int(v) for v in values]
        elif all(isinstance(x, int) for x in (value['start'], value['stop'], value.get('step', 1))) and \
                all(float(v).is_integer() for v in values):
            values = [int(v) for v in values]
    elif isinstance(value, list):
        if not value:
            raise SpecError(f'{where}: empty list')
        values = value
    else:
        raise SpecError(f'{where}: must be a list of values or a range {{start, stop, num|step}}, got {value!r}')
    checked = [check_value(f'{where}[{i}]', name, v) for i, v in enumerate(values)]
    for i, v in enumerate(checked):
        if v in checked[:i]:
            raise SpecError(f'{where}[{i}]: duplicate value {values[i]!r}')
    return checked


@dataclass
class Run:
    """One simulation of the sweep: its id, hashed key, axis values and what the worker needs."""
    id: str
    key: dict            # everything that determines the output (hashed into id)
    swept: dict          # axis name -> value (as written in the spec, after validation)
    seed: int
    labels: dict         # fault_kind, fault_location, fault_severity, fault_unit, fault_onset_s
    task: dict = field(repr=False)


@dataclass
class DatasetSpec:
    path: str
    axes: list
    seeds: list
    outputs: tuple
    window_s: float
    window_format: str
    retries: int
    runs: list


def _config(path, spec_dir, where):
    """(parsed YAML data, display name) of a machine config; the data are hashed and sent to workers."""
    full = path if os.path.isabs(path) else os.path.join(spec_dir, path)
    try:
        data = read_yaml_file(full)
        parse_config(data, source=full)
    except ConfigError as exc:
        raise SpecError(f'{where}: {exc}') from None
    return data, full


def run_id(key):
    """Content id: sha256 of the canonical JSON of ``key``, first ID_LENGTH hex digits."""
    text = json.dumps(key, sort_keys=True, separators=(',', ':'), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:ID_LENGTH]


def run_faults(settings):
    """The faults a run injects: the mechanical ones (fault.<location>.<kind>) and the sensor and data
    faults (sensor.<point>.<kind> away from nominal), as the settings table's active_* lists them."""
    return settings.active_faults() + settings.active_sensor_faults()


def labels_of(settings, onset_s):
    """Labels of a run from its settings' active faults, mechanical and sensor (``run_faults``)."""
    faults = run_faults(settings)
    if not faults:
        return {'fault_kind': 'none', 'fault_location': '', 'fault_severity': 0.0, 'fault_unit': '',
                'fault_onset_s': None}
    join = '+'.join
    return {'fault_kind': join(fault_kind(f['parameter']) for f in faults), 'fault_location': join(f['point'] for f in faults),
            'fault_severity': float(faults[0]['value']) if len(faults) == 1 else join(f'{f["value"]:g}' for f in faults),
            'fault_unit': join(f['unit'] for f in faults), 'fault_onset_s': onset_s}


def _scenario_file(path, spec_dir, cache):
    """(raw YAML mapping, full path) of a scenario file, validated once; SpecError naming base.scenario."""
    from ..sim.scenario import ScenarioError, load_scenario
    full = path if os.path.isabs(path) else os.path.join(spec_dir, path)
    if full not in cache:
        try:
            load_scenario(full)
            cache[full] = read_yaml_file(full, ScenarioError)
        except ScenarioError as exc:
            raise SpecError(f'base.scenario: {exc}') from None
    return cache[full], full


def _scenario_run(path, overrides, spec_dir, cache, where):
    """(scenario mapping with ``overrides`` in its initial, Scenario, fault onset s or None, final settings
    overrides) for one run of a scenario base; SpecError when an override is a setting the events drive."""
    from ..sim.scenario import ScenarioError, parse_scenario
    data, full = _scenario_file(path, spec_dir, cache)
    scenario = parse_scenario(data, source=full)
    driven = {name for ev in scenario.events for name in ev.values}
    for name in overrides:
        if name in driven:
            raise SpecError(f'{name}: driven by the events of {full}; only settings the scenario does not '
                            f'script can be set or swept (run {where})')
    data = dict(data, initial={**(data.get('initial') or {}), **overrides})
    try:
        scenario = parse_scenario(data, source=full)
    except ScenarioError as exc:
        raise SpecError(f'base.scenario: {exc} (run {where})') from None
    final = dict(scenario.initial)
    def injects(values):            # settings that put a fault in (a sensor's gain 1 is none, its 0 one)
        faulty = {f['parameter'] for f in run_faults(SimulationSettings().updated(**values))}
        return any(name in faulty for name in values)
    onsets = [0.0] if injects(scenario.initial) else []
    for ev in scenario.events:
        final.update(ev.values)
        if injects(ev.values):
            onsets.append(ev.at_s)
    return data, scenario, (min(onsets) if onsets else None), final


def _make_run(values, swept, seed, configs, spec_path, outputs, window_s, window_format):
    config_path = values.get('config', default_config_path())
    if config_path not in configs:
        configs[config_path] = _config(config_path, os.path.dirname(spec_path), 'config')
    data, config_name = configs[config_path]
    options = dict(RUN_DEFAULTS)
    options.update({k: v for k, v in values.items() if k in RUN_OPTIONS and k != 'config'})
    where = ', '.join(f'{k}={v}' for k, v in swept.items()) or 'base'
    overrides = {k: v for k, v in values.items() if k in SPECS_BY_NAME}
    scenario_data = None
    if 'scenario' in values:
        scenario_data, scenario, onset, final = _scenario_run(
            values['scenario'], overrides, os.path.dirname(spec_path), configs.setdefault(('scenario files',), {}), where)
        options.setdefault('duration_s', RUN_OPTIONS['duration_s'](f'{values["scenario"]}: duration_s',
                                                                   scenario.duration_s))
        overrides = final
    if 'duration_s' not in options:
        raise SpecError('base.duration_s: required (simulated time per run, s)')
    if options['fault_onset_s'] >= options['duration_s']:
        raise SpecError(f'fault_onset_s: {options["fault_onset_s"]} s is not before duration_s '
                        f'{options["duration_s"]} s (run {where})')
    if 'windows' in outputs and window_s > options['duration_s']:
        raise SpecError(f'window_s: {window_s} s is longer than duration_s {options["duration_s"]} s (run {where})')
    if 'windows' in outputs:
        at_least_one_sample('window_s', window_s, options['sample_rate_hz'], error=SpecError)
    settings = config_settings(parse_config(data, source=config_name)).updated(**overrides)
    if scenario_data is None:
        # sensor faults switch on at fault_onset_s too (they were set from 0 s and labelled 'none')
        faults = [(f['parameter'], f['value'], options['fault_onset_s']) for f in run_faults(settings)]
        changes = {k: v for k, v in overrides.items() if k not in {name for name, _, _ in faults}}
        onset = options['fault_onset_s'] if faults else None
    else:
        faults, changes = [], {}          # the scenario carries them (settings: its final state)
    key = {'config': data, 'settings': settings.values, 'run': options, 'seed': seed}
    if any(name.startswith('sensor.') for name, _, _ in faults) and options['fault_onset_s'] > 0:
        key['sensor_faults_from_onset'] = True     # unlike runs before this rule: not the same output
    if scenario_data is not None:
        key['scenario'] = scenario_data
    rid = run_id(key)
    task = {'id': rid, 'config_data': data, 'config_name': config_name, 'changes': changes, 'faults': faults,
            'scenario_data': scenario_data, 'seed': seed, 'options': options, 'outputs': list(outputs),
            'window_s': window_s, 'window_format': window_format, 'key': key}
    return Run(rid, key, swept, seed, labels_of(settings, onset), task)


def parse_spec(data, path='SPEC'):
    """Validate a SPEC mapping and expand it into runs; raises SpecError naming the first bad field."""
    if not isinstance(data, dict):
        raise SpecError(f'{path}: must be a mapping with base, sweep, seeds')
    for k in data:
        if k not in TOP_KEYS:
            raise SpecError(f'{field_name(k)}: unknown key (one of {", ".join(TOP_KEYS)})')
    base = data.get('base')
    if not isinstance(base, dict):
        raise SpecError(f'base: must be a mapping of run options and settings, got {base!r}')
    base = {k: check_value(f'base.{field_name(k)}', k, v) for k, v in base.items()}
    sweep = data.get('sweep') or {}
    if not isinstance(sweep, dict):
        raise SpecError(f'sweep: must be a mapping of parameter -> values, got {sweep!r}')
    axes = [(name, _axis_values(name, values)) for name, values in sweep.items()]
    seeds = data.get('seeds', 1)
    if isinstance(seeds, list):
        seeds = [_number(f'seeds[{i}]', s, minimum=limits.SEED.lo, maximum=limits.SEED.hi, integer=True)
                 for i, s in enumerate(seeds)]
        if len(set(seeds)) != len(seeds) or not seeds:
            raise SpecError('seeds: a list of distinct integers >= 0')
    else:
        seeds = list(range(_number('seeds', seeds, minimum=1, maximum=MAX_RUNS, integer=True)))
    outputs = data.get('outputs', ['bag'])
    outputs = [outputs] if isinstance(outputs, str) else outputs
    if not isinstance(outputs, list) or not outputs or any(o not in OUTPUTS for o in outputs):
        raise SpecError(f'outputs: a list of {" and/or ".join(OUTPUTS)}, got {data.get("outputs")!r}')
    window_s = float(_number('window_s', data.get('window_s', 1.0), above=0))
    window_format = data.get('window_format', 'npz')
    if window_format not in WINDOW_FORMATS:
        raise SpecError(f'window_format: one of {"|".join(WINDOW_FORMATS)}, got {window_format!r}')
    retries = _number('retries', data.get('retries', 1), minimum=0, integer=True)
    count = math.prod(len(v) for _, v in axes) * len(seeds)
    if count > MAX_RUNS:
        raise SpecError(f'sweep: {count} runs is above the limit {MAX_RUNS}')
    runs, seen, configs = [], set(), {}
    for combo in itertools.product(*[v for _, v in axes]):
        swept = {name: v for (name, _), v in zip(axes, combo)}
        for seed in seeds:
            try:
                run = _make_run({**base, **swept}, swept, seed, configs, path, outputs, window_s, window_format)
            except SettingError as exc:
                raise SpecError(f'sweep: {exc}') from None
            if run.id not in seen:
                seen.add(run.id)
                runs.append(run)
    return DatasetSpec(path, [n for n, _ in axes], seeds, tuple(outputs), window_s, window_format, retries, runs)


def load_spec(path):
    """Read a SPEC YAML file (see the module docstring) into a DatasetSpec."""
    return parse_spec(read_yaml_file(path, SpecError), os.path.abspath(path))

