"""How to read a pipeline's verdicts off its /diagnostics statuses: the mapping file.

```yaml
status_name: "my_pipeline: {point}"      # {point} = measurement point
faults:                                   # fault kind -> where the pipeline says it
  outer_race: {key: bpfo.state, warn: [warn], alarm: [alarm]}
  inner_race: {key: bpfi.state, warn: [warn], alarm: [alarm]}
```

``key`` names a value of the status (``level`` = the status level itself, read as ok|warn|error|stale);
a value listed under ``alarm`` is an alarm, under ``warn`` a warning, anything else ok (defaults: warn,
and alarm, or error for ``level``); a status
without the key says nothing about that kind. Fault kinds are the simulator's, derived from its
settings table (``outer_race``, ``inner_race``, ``roller``, ``tooth_crack``, ``flat``, ...).
"""
import re
from dataclasses import dataclass

from loco_vib.sim.settings import FAULT_SEVERITY_SPECS, SENSOR_FAULT_KINDS, fault_kind

LEVEL_KEY = 'level'
LEVEL_NAMES = {0: 'ok', 1: 'warn', 2: 'error', 3: 'stale'}
STATE_RANK = {'ok': 0, 'warn': 1, 'alarm': 2}


def mechanical_fault_kinds():
    """The fault kinds of the machine (bearings, gear, wheels), without the sensor and data faults."""
    return tuple(dict.fromkeys(fault_kind(s.name) for s in FAULT_SEVERITY_SPECS))


def known_fault_kinds():
    """Every fault kind the simulator can inject (mechanical and sensor), from its settings table."""
    return mechanical_fault_kinds() + tuple(dict.fromkeys(SENSOR_FAULT_KINDS.values()))


class MappingError(ValueError):
    """A mapping file that cannot be used; the message names the file and the field."""


def listed_items(value):
    """The items of a status value that lists several ('gain,noise', 'gain, noise' -> {'gain', 'noise'})."""
    return {item.strip().lower() for item in str(value).split(',') if item.strip()}


@dataclass(frozen=True)
class FaultKey:
    """Where a pipeline's status says one fault kind: the value ``key`` (or the status level), read as
    warn or alarm by the ``warn``/``alarm`` values. With ``listed_in``, the state counts only while the
    status value ``listed_in`` lists ``item`` (a pipeline that reports one sensor state and a list of
    sensor findings, as the reference monitor's ``sensor.state`` and ``sensor.fault`` do)."""
    key: str
    warn: tuple = ('warn',)
    alarm: tuple = ('alarm',)
    listed_in: str = None
    item: str = None

    def state(self, status):
        """'ok' | 'warn' | 'alarm' from a status dict, or None when the status does not carry the key."""
        if self.listed_in is not None:
            listed = status.get('values', {}).get(self.listed_in)
            if listed is None:
                return None
            if self.item not in listed_items(listed):
                return 'ok'
        if self.key == LEVEL_KEY:
            level = status.get('level', 0)
            value = LEVEL_NAMES.get(level, str(level))
        elif self.key in status.get('values', {}):
            value = status['values'][self.key]
        else:
            return None
        value = str(value).strip().lower()
        if value in self.alarm:
            return 'alarm'
        if value in self.warn:
            return 'warn'
        return 'ok'


@dataclass(frozen=True)
class PipelineMapping:
    """status_name: a pattern with '{point}'; faults: {kind: FaultKey}."""
    status_name: str
    faults: dict

    def __post_init__(self):
        if '{point}' not in self.status_name:
            raise MappingError(f'status_name: must contain {{point}}, got {self.status_name!r}')
        head, _, tail = self.status_name.partition('{point}')
        object.__setattr__(self, '_pattern', re.compile(f'^{re.escape(head)}(?P<point>.+?){re.escape(tail)}$'))

    def point_of(self, status_name):
        """The measurement point of a status of this pipeline, or None for other statuses."""
        m = self._pattern.match(status_name)
        return m.group('point') if m else None

    def states(self, status):
        """{kind: 'ok'|'warn'|'alarm'|None} of one status."""
        return {kind: fk.state(status) for kind, fk in self.faults.items()}


# The reference monitor (loco_vib_monitor): one status per point, a state per band.
REFERENCE_BANDS = {
    'outer_race': 'bearing_outer_race',
    'inner_race': 'bearing_inner_race',
    'roller': 'bearing_roller',
    'tooth_crack': 'gear_sidebands',         # a cracked pinion tooth modulates the mesh at the pinion rate
    'flat': 'wheel_flat',
    'polygon': 'wheel_polygon',
}
# Its sensor check: one sensor.state per point and the findings in sensor.fault; each injected
# sensor fault is scored by the finding it should produce (sensor_check.EXPECTED_FINDING).
REFERENCE_SENSOR_KEY, REFERENCE_FINDINGS_KEY = 'sensor.state', 'sensor.fault'


# Two faults share the `dropout` finding: a silent channel is its alarm, lost blocks its warn. So the
# `dropout` fault counts the alarm alone (lost blocks are no dropout), `block_loss` the warn alone (a dead
# channel's alarm is no block loss: it was one false block_loss alarm on a point with a dropout).
_WARN_IS_NOT = {'dropout'}
_ALARM_IS_NOT = {'block_loss'}


def _reference_sensor_keys():
    from loco_vib.monitor.sensor_check import EXPECTED_FINDING
    return {SENSOR_FAULT_KINDS[param]: FaultKey(REFERENCE_SENSOR_KEY,
                                                () if SENSOR_FAULT_KINDS[param] in _WARN_IS_NOT else ('warn',),
                                                () if SENSOR_FAULT_KINDS[param] in _ALARM_IS_NOT else ('alarm',),
                                                REFERENCE_FINDINGS_KEY, finding)
            for param, finding in EXPECTED_FINDING.items()}


REFERENCE_MAPPING = PipelineMapping('loco_vib_monitor: {point}',
                                    {**{k: FaultKey(f'{band}.state') for k, band in REFERENCE_BANDS.items()},
                                     **_reference_sensor_keys()})


def _strings(value, where):
    if isinstance(value, (str, int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, (str, int, float)) for v in value):
        raise MappingError(f'{where}: must be a list of values, got {value!r}')
    return tuple(str(v).strip().lower() for v in value)


def _only_if(spec, where):
    """(listed_in, item) of a mapping entry's ``only_if: {key: K, lists: ITEM}`` (None: (None, None))."""
    if spec is None:
        return None, None
    if (not isinstance(spec, dict) or set(spec) != {'key', 'lists'} or not isinstance(spec['key'], str)
            or not spec['key'] or not isinstance(spec['lists'], (str, int, float)) or isinstance(spec['lists'], bool)):
        raise MappingError(f'{where}: must be {{key: <status value>, lists: <item>}}, got {spec!r}')
    return spec['key'], str(spec['lists']).strip().lower()


def mapping_from_dict(doc, source='mapping'):
    """PipelineMapping from the parsed YAML document; MappingError names the field."""
    if not isinstance(doc, dict):
        raise MappingError(f'{source}: must be a mapping with status_name and faults')
    if 'status_name' not in doc:
        raise MappingError(f'{source}: status_name: missing (a string with {{point}})')
    name = doc['status_name']
    if not isinstance(name, str) or not name:
        raise MappingError(f'{source}: status_name: must be a string with {{point}}, got {name!r}')
    faults = doc.get('faults')
    if not isinstance(faults, dict) or not faults:
        raise MappingError(f'{source}: faults: missing (fault kind -> {{key, warn, alarm}})')
    kinds = known_fault_kinds()
    out = {}
    for kind, spec in faults.items():
        where = f'{source}: faults.{kind}'
        if kind not in kinds:
            raise MappingError(f'{where}: unknown fault kind (one of {", ".join(kinds)})')
        if not isinstance(spec, dict) or not isinstance(spec.get('key'), str) or not spec['key']:
            raise MappingError(f'{where}.key: missing (the status value that holds the verdict)')
        unknown = set(spec) - {'key', 'warn', 'alarm', 'only_if'}
        if unknown:
            raise MappingError(f'{where}: unknown field {sorted(unknown)[0]!r} (key, warn, alarm, only_if)')
        # the defaults are words of the values; the level's alarm word is 'error' (a default 'alarm' would be
        # refused below, for a value the user never wrote)
        warn = _strings(spec.get('warn', ['warn']), f'{where}.warn')
        alarm = _strings(spec.get('alarm', [LEVEL_NAMES[2] if spec['key'] == LEVEL_KEY else 'alarm']), f'{where}.alarm')
        if spec['key'] == LEVEL_KEY:        # the level takes only these values: another one would never match
            for field, values in (('warn', warn), ('alarm', alarm)):
                wrong = [v for v in values if v not in LEVEL_NAMES.values()]
                if wrong:
                    raise MappingError(f'{where}.{field}: {wrong[0]!r} is no status level (key {LEVEL_KEY} is one '
                                       f'of {", ".join(LEVEL_NAMES.values())})')
        if set(warn) & set(alarm):
            raise MappingError(f'{where}: {sorted(set(warn) & set(alarm))[0]!r} is both warn and alarm')
        out[kind] = FaultKey(spec['key'], warn, alarm, *_only_if(spec.get('only_if'), f'{where}.only_if'))
    try:
        return PipelineMapping(name, out)
    except MappingError as exc:
        raise MappingError(f'{source}: {exc}') from None


def load_mapping(path):
    """PipelineMapping from a YAML file; MappingError (one line) for a missing or broken file."""
    from loco_vib.config.loader import read_yaml_file
    return mapping_from_dict(read_yaml_file(path, MappingError), str(path))   # the loaders' one YAML reader
