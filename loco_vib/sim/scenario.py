"""Scenario files: scripted drive cycles, fault growth and track sections (YAML), and their player.

A scenario names simulator run-time settings exactly as the simulator node's parameters are named
(the one table, ``loco_vib.sim.settings.SETTING_SPECS``) and says how they move over simulated time::

    name: outer_race_spall_growth
    duration_s: 600
    seed: 11                                   # optional
    initial: {speed_rpm: 0, torque_nm: 0}      # settings at t = 0
    events:                                    # sorted by at_s
      - {at_s: 0,  ramp: {speed_rpm: 3200}, over_s: 40}
      - {at_s: 60, ramp: {fault.bearing_left.outer_race_depth_mm: 0.15}, over_s: 400, law: exponential}
      - {at_s: 300, set: {excitation.track_irregularity: german_high}, label: rough section}

``load_scenario(path)`` validates the whole file before anything runs and raises ``ScenarioError``
with one line naming the place (``events[3].ramp.fault...: 2 mm is above the maximum 0.5 mm``).

``ScenarioPlayer`` turns a scenario into the settings of each block. The settings of block k depend
only on k, the block length and the scenario (never on wall time), so a live node and the offline
command that use the same block size produce the same samples. Events act at the first block that
starts at or after ``at_s``; ramps of numeric settings are evaluated at each block start, except the
motor speed: a linear ``speed_rpm`` ramp becomes the simulator's own set-point and rate
(``speed_rpm`` = target, ``speed_ramp_rpm_per_s`` = |change| / over_s), so the speed moves
continuously sample by sample and the integrator re-bases along the ramp.
"""
import math
from dataclasses import dataclass, replace

from ..config.limits import SEED, finite_number
from ..config.loader import field_name, read_yaml_file
from . import settings as settings_table

LAWS = ('linear', 'exponential')
DEFAULT_GROWTH = 4.0          # e-foldings of an exponential ramp: its last rate is e^4 ≈ 55× its first
SPEED = 'speed_rpm'
SPEED_RATE = 'speed_ramp_rpm_per_s'
TOP_KEYS = ('name', 'description', 'duration_s', 'seed', 'initial', 'events')
EVENT_KEYS = ('at_s', 'set', 'ramp', 'over_s', 'law', 'growth', 'label')


class ScenarioError(ValueError):
    """A scenario file that cannot be played; the message is one line naming the place and the limit."""


@dataclass(frozen=True)
class Ramp:
    """One setting moving from ``start`` to ``target`` between ``t0_s`` and ``t1_s`` (s of scenario time)."""

    name: str
    t0_s: float
    t1_s: float
    start: float
    target: float
    law: str = 'linear'
    growth: float = DEFAULT_GROWTH

    def value(self, t_s):
        """The setting's value at scenario time ``t_s`` (held at ``start`` before and ``target`` after)."""
        if t_s <= self.t0_s:
            return self.start
        if t_s >= self.t1_s:
            return self.target
        u = (t_s - self.t0_s) / (self.t1_s - self.t0_s)
        if self.law == 'exponential':
            u = math.expm1(self.growth * u) / math.expm1(self.growth)
        return self.start + (self.target - self.start) * u

    def max_rate(self):
        """Largest |d value / dt| along the ramp, unit of the setting per s."""
        slope = abs(self.target - self.start) / (self.t1_s - self.t0_s)
        if self.law == 'exponential':
            slope *= self.growth * math.exp(self.growth) / math.expm1(self.growth)
        return slope


@dataclass(frozen=True)
class Event:
    """One entry of ``events``: ``kind`` 'set' or 'ramp' of ``values`` at ``at_s``."""

    index: int
    at_s: float
    kind: str
    values: dict
    over_s: float = 0.0
    law: str = 'linear'
    growth: float = DEFAULT_GROWTH
    label: str = ''

    def describe(self):
        """Short human text, e.g. 'events[2] ramp speed_rpm -> 3200 over 40 s'."""
        what = ', '.join(f'{k} -> {_fmt(v)}' for k, v in self.values.items())
        text = f'events[{self.index}] {self.kind} {what}'
        if self.kind == 'ramp':
            text += f' over {_fmt(self.over_s)} s' + (f' ({self.law})' if self.law != 'linear' else '')
        return text + (f' [{self.label}]' if self.label else '')


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``initial``/event values are already converted by ``validate_setting``."""

    name: str
    duration_s: float
    initial: dict
    events: tuple
    seed: int = None
    description: str = ''
    source: str = ''

    def with_duration(self, duration_s):
        """The same scenario played for ``duration_s`` (shorter: later events never start; longer: the
        final state is held)."""
        return replace(self, duration_s=_number('--duration', duration_s, 0.0, strict=True))

    @property
    def parameters(self):
        """Names of every setting the scenario drives (in ``initial`` or any event)."""
        names = set(self.initial)
        for ev in self.events:
            names.update(ev.values)
            if ev.kind == 'ramp' and SPEED in ev.values:
                names.add(SPEED_RATE)
        return frozenset(names)


def _fmt(v):
    return f'{v:g}' if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v)


def _number(where, value, minimum=None, strict=False):
    value = finite_number(where, value, error=ScenarioError)
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ScenarioError(f'{where}: must be {">" if strict else ">="} {minimum:g}, got {value:g}')
    return value


def _setting(where, name, value, ramp=False):
    """``value`` checked by the settings table (the same rule as the parameter service)."""
    if not isinstance(name, str):
        raise ScenarioError(f'{where}: setting names are strings, got {name!r}')
    spec = settings_table.SPECS_BY_NAME.get(name)
    if spec is None:
        why = settings_table.node_parameter_note(name)
        if why:                           # the node's own parameter, which `loco-vib param list` shows too
            raise ScenarioError(f'{where}.{name}: {why}; cannot be scripted'
                                + (" (the file's top-level seed sets the seed)" if name == 'seed' else ''))
        raise ScenarioError(f'{where}.{field_name(name)}: unknown setting (see `loco-vib param list` or '
                            'loco_vib/sim/settings.py)')
    if spec.read_only:
        raise ScenarioError(f'{where}.{name}: read-only (start-up) setting, cannot be scripted')
    if ramp and not isinstance(spec.default, float):
        kind = 'an integer' if type(spec.default) is int else 'not a number'
        raise ScenarioError(f'{where}.{name}: only real-valued settings can ramp ({kind}); use set')
    try:
        return settings_table.validate_setting(name, value)
    except settings_table.SettingError as exc:
        raise ScenarioError(f'{where}.{exc}') from None


def _mapping(where, value):
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ScenarioError(f'{where}: must be a mapping of setting: value, got {type(value).__name__}')
    return value


def parse_scenario(data, source=''):
    """A ``Scenario`` from the parsed YAML mapping ``data``; raises ScenarioError (one line)."""
    if not isinstance(data, dict):
        raise ScenarioError(f'top level: must be a mapping with name, duration_s, events, got {type(data).__name__}')
    for key in data:
        if key not in TOP_KEYS:
            raise ScenarioError(f'{field_name(key)}: unknown key (allowed: {", ".join(TOP_KEYS)})')
    name = data.get('name')
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f'name: required, a non-empty string, got {name!r}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ScenarioError(f'description: must be a string, got {description!r}')
    if 'duration_s' not in data:
        raise ScenarioError('duration_s: required (simulated time, s)')
    duration = _number('duration_s', data['duration_s'], 0.0, strict=True)
    seed = data.get('seed')
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or
                             not SEED.lo <= seed <= SEED.hi):
        raise ScenarioError(f'seed: must be an integer in {SEED.lo}..{SEED.hi}, got {seed!r}')
    initial = {k: _setting('initial', k, v) for k, v in _mapping('initial', data.get('initial')).items()}
    raw_events = data.get('events') or []
    if not isinstance(raw_events, list):
        raise ScenarioError(f'events: must be a list, got {type(raw_events).__name__}')
    events = tuple(_parse_event(i, e) for i, e in enumerate(raw_events))
    scenario = Scenario(name=name.strip(), duration_s=duration, initial=initial, events=events, seed=seed,
                        description=description.strip(), source=str(source))
    _check_timeline(scenario)
    return scenario


def _parse_event(i, e):
    where = f'events[{i}]'
    if not isinstance(e, dict):
        raise ScenarioError(f'{where}: must be a mapping like {{at_s: 0, set: {{...}}}}, got {e!r}')
    for key in e:
        if key not in EVENT_KEYS:
            raise ScenarioError(f'{where}.{field_name(key)}: unknown key (allowed: {", ".join(EVENT_KEYS)})')
    if 'at_s' not in e:
        raise ScenarioError(f'{where}.at_s: required (scenario time of the event, s)')
    at = _number(f'{where}.at_s', e['at_s'], 0.0)
    kinds = [k for k in ('set', 'ramp') if k in e]
    if len(kinds) != 1:
        raise ScenarioError(f'{where}: needs exactly one of set or ramp, got {kinds or "neither"}')
    kind = kinds[0]
    values = _mapping(f'{where}.{kind}', e[kind])
    if not values:
        raise ScenarioError(f'{where}.{kind}: names no setting')
    values = {k: _setting(f'{where}.{kind}', k, v, ramp=kind == 'ramp') for k, v in values.items()}
    label = e.get('label', '')
    if not isinstance(label, str):
        raise ScenarioError(f'{where}.label: must be a string, got {label!r}')
    if kind == 'set':
        for key in ('over_s', 'law', 'growth'):
            if key in e:
                raise ScenarioError(f'{where}.{key}: only for ramp events (set steps at at_s)')
        return Event(i, at, kind, values, label=label)
    if 'over_s' not in e:
        raise ScenarioError(f'{where}.over_s: required for a ramp (its length, s)')
    over = _number(f'{where}.over_s', e['over_s'], 0.0, strict=True)
    law = e.get('law', 'linear')
    if law not in LAWS:
        raise ScenarioError(f'{where}.law: must be one of {"|".join(LAWS)}, got {law!r}')
    growth = DEFAULT_GROWTH
    if 'growth' in e:
        if law != 'exponential':
            raise ScenarioError(f'{where}.growth: only for law: exponential')
        growth = _number(f'{where}.growth', e['growth'], 0.0, strict=True)
        if growth > 50:
            raise ScenarioError(f'{where}.growth: must be <= 50 e-foldings, got {growth:g}')
    return Event(i, at, kind, values, over, law, growth, label)


def _check_timeline(scenario):
    """Order, end times, overlapping ramps and the motor's rate limit, by walking the events once."""
    base = {s.name: s.default for s in settings_table.SETTING_SPECS}
    _build_timeline(scenario, base, within=scenario.duration_s)


def _build_timeline(scenario, base, within=None):
    """Per-setting pieces [(t_s, value) or Ramp] from ``base`` values overridden by the scenario.

    within: events must end by this time (s); None for a run shortened or lengthened by the caller
    (events past its end never start, a ramp cut by it stops where it is).
    """
    current = {**base, **scenario.initial}
    pieces = {name: [(0.0, value)] for name, value in scenario.initial.items()}
    busy = {}                                  # setting -> (ramp end time, event index)
    previous = 0.0
    for ev in scenario.events:
        where = f'events[{ev.index}]'
        if ev.at_s < previous:
            raise ScenarioError(f'{where}.at_s: {ev.at_s:g} s is before the previous event ({previous:g} s); '
                                'events are sorted by at_s')
        previous = ev.at_s
        end = ev.at_s + ev.over_s
        if within is not None and end > within + 1e-9:
            what = 'ramp ends at' if ev.kind == 'ramp' else 'at_s'
            raise ScenarioError(f'{where}.at_s: {what} {end:g} s, past duration_s {within:g} s')
        names = list(ev.values)
        if ev.kind == 'ramp' and SPEED in names:
            names.append(SPEED_RATE)           # a speed ramp drives the motor's rate too
        for name in names:
            until, other = busy.get(name, (-1.0, None))
            if ev.at_s < until - 1e-9:
                raise ScenarioError(f'{where}.{ev.kind}.{name}: still ramping (events[{other}], until '
                                    f'{until:g} s)')
        for name, value in ev.values.items():
            if ev.kind == 'set':
                pieces.setdefault(name, []).append((ev.at_s, value))
            else:
                ramp = Ramp(name, ev.at_s, end, float(current[name]), value, ev.law, ev.growth)
                _check_speed_rate(f'{where}.ramp.{name}', ramp)
                pieces.setdefault(name, []).append(ramp)
                for n in names:
                    busy[n] = (end, ev.index)
            current[name] = value
    return pieces


def _check_speed_rate(where, ramp):
    if ramp.name != SPEED:
        return
    spec = settings_table.SPECS_BY_NAME[SPEED_RATE]
    rate = ramp.max_rate()
    if spec.max is not None and rate > spec.max:
        raise ScenarioError(f'{where}: {ramp.start:g} -> {ramp.target:g} rpm over {ramp.t1_s - ramp.t0_s:g} s '
                            f'needs {rate:g} rpm/s, above the maximum {SPEED_RATE} {spec.max:g} rpm/s')


def load_scenario(path):
    """Read and validate a scenario YAML file; raises ScenarioError with one line naming the place."""
    path = str(path)
    data = read_yaml_file(path, ScenarioError)     # the machine file's reader and YAML dialect
    try:
        return parse_scenario(data, source=path)
    except ScenarioError as exc:
        raise ScenarioError(f'{path}: {exc}') from None


class ScenarioPlayer:
    """Settings of each block of a scenario, for blocks of ``block_size`` samples at ``sample_rate_hz``.

    ``base``: the SimulationSettings the scenario starts from (what it does not name keeps its value).
    Pure: ``values_for_block(k)`` depends on k only, so any number of callers can replay it.
    """

    def __init__(self, scenario, base, sample_rate_hz, block_size):
        self.scenario = scenario
        self.base = base
        self.block_s = block_size / float(sample_rate_hz)
        self._fs = float(sample_rate_hz)
        self._block_size = int(block_size)
        self._pieces = _build_timeline(scenario, dict(base.values))
        self.n_blocks = int(math.ceil(round(scenario.duration_s * self._fs / self._block_size, 9)))

    @property
    def parameters(self):
        return self.scenario.parameters

    def time_of_block(self, k):
        """Scenario time of block k's first sample, s (exact to the sample grid)."""
        return k * self._block_size / self._fs

    def finished(self, k):
        """Whether block k starts at or after the end of the scenario."""
        return k >= self.n_blocks

    def _value(self, name, t):
        value = None
        for piece in self._pieces[name]:
            start = piece.t0_s if isinstance(piece, Ramp) else piece[0]
            if start > t + 1e-9:
                break
            value = piece if isinstance(piece, Ramp) else piece[1]
        return value

    def values_for_block(self, k):
        """{setting: value} the scenario prescribes for block k (blocks past the end hold the last)."""
        k = min(k, self.n_blocks)
        t = self.time_of_block(k)
        out = {}
        for name in self._pieces:
            v = self._value(name, t)
            if isinstance(v, Ramp):
                if name == SPEED:
                    continue               # below, with the motor rate
                v = v.value(t)
            if v is not None:
                out[name] = v
        if SPEED in self._pieces:
            out.update(self._speed_values(k, t))
        return out

    def _speed_values(self, k, t):
        v = self._value(SPEED, t)
        # after (or between) speed ramps the motor follows set-points at its own rate again
        rest = {SPEED_RATE: self._value_or_base(SPEED_RATE, t)} if SPEED_RATE in self.parameters else {}
        if not isinstance(v, Ramp):
            return {SPEED: v, **rest} if v is not None else rest
        if t >= v.t1_s - 1e-9:
            return {SPEED: v.target, **rest}
        spec = settings_table.SPECS_BY_NAME[SPEED_RATE]
        if v.law == 'linear':
            rate = abs(v.target - v.start) / (v.t1_s - v.t0_s)
            if spec.min is None or rate >= spec.min:
                return {SPEED: v.target, SPEED_RATE: rate}
        # a curved (or very slow) ramp: the chord of this block, reached at the block's end
        t_next = self.time_of_block(k + 1)
        end = v.value(t_next)
        rate = abs(end - v.value(t)) / (t_next - t)
        lo = spec.min if spec.min is not None else 0.0
        hi = spec.max if spec.max is not None else rate
        return {SPEED: end, SPEED_RATE: min(max(rate, lo), hi)}

    def _value_or_base(self, name, t):
        if name in self._pieces:
            v = self._value(name, t)
            if v is not None and not isinstance(v, Ramp):
                return v
        return self.base[name]

    def reset_values(self):
        """Block 0's values with the motor speed where the script starts it (a ramp starting at t = 0
        has its set-point at the target, but the shafts start from the ramp's start value)."""
        values = self.values_for_block(0)
        v = self._value(SPEED, 0.0) if SPEED in self._pieces else None
        if isinstance(v, Ramp):
            values[SPEED] = v.start
        return values

    def settings_for_block(self, k, settings):
        """``settings`` (SimulationSettings) with the scenario's values for block k."""
        return settings.updated(**self.values_for_block(k))

    def current_event(self, t):
        """The last event started at or before scenario time ``t`` (None before the first)."""
        last = None
        for ev in self.scenario.events:
            if ev.at_s > t + 1e-9:
                break
            last = ev
        return last

    def active_ramps(self, t):
        """Events whose ramps are under way at scenario time ``t``."""
        return [ev for ev in self.scenario.events if ev.kind == 'ramp' and ev.at_s <= t + 1e-9 < ev.at_s + ev.over_s]

    def status(self, k, loop_pass=0, looping=False):
        """(message, values) for the '<node>: scenario' diagnostic status at the start of block k."""
        sc = self.scenario
        t = self.time_of_block(min(k, self.n_blocks))
        done = self.finished(k)
        ev = self.current_event(t)
        ramps = self.active_ramps(t) if not done else []
        if done:
            state = 'finished, holding the final state'
        else:
            state = f'playing, {t:.1f}/{sc.duration_s:g} s'
        message = f'{sc.name}: {state}' + (f'; {ev.describe()}' if ev is not None and not done else '')
        values = {
            'name': sc.name,
            'file': sc.source,
            'scenario_time_s': t,
            'duration_s': sc.duration_s,
            'progress_percent': 100.0 * min(t / sc.duration_s, 1.0),
            'state': 'finished' if done else 'playing',
            'current_event': ev.describe() if ev is not None else '',
            'current_event_index': ev.index if ev is not None else -1,
            'active_ramps': '; '.join(r.describe() for r in ramps),
            'loop': looping,
            'pass': loop_pass,
            'driven_parameters': ','.join(sorted(self.parameters)),
        }
        return message, values
