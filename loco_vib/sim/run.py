"""The run loop shared by the live simulator node and `loco-vib simulate`: blocks, stamps, scenario settings.

``start_run`` puts a simulator at a scenario's initial state; ``scenario_settings`` gives the settings
to apply before block k; ``block_stamp_ns`` the stamp of block k. The live node calls these from its
compute thread and paces the blocks on the wall clock; ``run_offline`` calls them as fast as it can and
hands each block and each second's diagnostic statuses to a sink (a bag writer). Both use the same
functions in the same order, so the same scenario, seed and block size give the same samples.
"""
import time
from fractions import Fraction

from .scenario import Scenario, ScenarioPlayer
from .sensors import SensorChain
from .settings import ground_truth

NS_PER_S = 1_000_000_000
NODE_NAME = 'loco_vib_simulator'          # the live node's name; offline statuses carry the same names
DIAGNOSTICS_PERIOD_S = 1.0                # faults/scenario statuses: once per second of simulation time


def block_stamp_ns(start_ns, k, block_size, sample_rate_hz):
    """Stamp of block k's first sample, integer ns, exact (no accumulated rounding)."""
    return start_ns + int(Fraction(k * block_size * NS_PER_S) / Fraction(sample_rate_hz))


def origin_ns_from_realtime(values):
    """Stamp (integer ns) of simulation time 0, the live node's first sample, from its realtime status
    ``values`` ({key: string}: ``sim_time_s``, the end stamp of the last published block, s;
    ``blocks_published``; ``block_size``; ``sample_rate_hz``), or None when they are missing or no
    block is out yet. The node stamps block k at origin + ``block_stamp_ns(0, k, ...)``, so the end of
    block n-1 less n blocks is the origin, to the µs that ``sim_time_s`` is printed to."""
    try:
        end_ns = round(float(values['sim_time_s']) * NS_PER_S)
        blocks = int(values['blocks_published'])
        block_size, fs = int(values['block_size']), float(values['sample_rate_hz'])
        return end_ns - block_stamp_ns(0, blocks, block_size, fs) if blocks > 0 and fs > 0 else None
    except (KeyError, ValueError, OverflowError):
        return None


ORIGIN_PRINT_NS = 2_000      # how far the realtime status's origin can be off: sim_time_s to the µs, read as a float


def origin_on_block_grid(origin_ns, stamp_ns, block_size, sample_rate_hz):
    """The exact origin (ns) of a live run from ``origin_ns`` (``origin_ns_from_realtime``: off by up to
    ``ORIGIN_PRINT_NS``, the µs print and a float of some 1.8e9 s, 240 ns apart) and the stamp of one of
    its blocks, ``stamp_ns``: that block's stamp less its block offset, when the two agree within
    ``ORIGIN_PRINT_NS``; else ``origin_ns``."""
    block_ns = block_size * NS_PER_S / sample_rate_hz
    k = round((stamp_ns - origin_ns) / block_ns)
    if k < 0:
        return origin_ns
    exact = stamp_ns - block_stamp_ns(0, k, block_size, sample_rate_hz)
    return exact if abs(exact - origin_ns) <= ORIGIN_PRINT_NS else origin_ns


def start_run(sim, player, seed, base=None, sensors=None):
    """Reset ``sim`` (and its SensorChain ``sensors``, if given) with ``seed`` to the static state where the
    scenario starts (over ``base``, default the simulator's settings), then set block 0's settings (a speed
    ramp's set-point and rate)."""
    base = base if base is not None else sim.settings
    sim.apply_settings(base.updated(**player.reset_values()))
    sim.reset(seed=seed)
    if sensors is not None:
        sensors.reset(seed)
    sim.apply_settings(player.settings_for_block(0, base))


def scenario_settings(player, k, settings):
    """Settings for block k: ``settings`` with the scenario's values, or None when nothing changes."""
    new = player.settings_for_block(k, settings)
    return None if new.values == settings.values else new


def check_fault_components(model, setting_names):
    """Raise SettingError naming the first fault setting whose component (fault.<component>.<x>) ``model`` lacks."""
    from .settings import SettingError
    names = [name for name in setting_names if name.startswith('fault.')]
    if not names:
        return
    components = {'gear'} | {m.name for m in model.bearings} | {w.name for w in model.wheel_rail}
    for name in names:
        if name.split('.')[1] not in components:
            raise SettingError(f'{name}: no component {name.split(".")[1]!r} in this machine')


def fault_schedule_scenario(duration_s, initial, faults, name='command line'):
    """A Scenario from constant settings and (setting, value, onset_s) faults: the legacy options' run.
    ScenarioError naming the setting when an onset (s) is not within [0, duration_s]."""
    from ..config.limits import number_in_range
    from .scenario import ScenarioError, parse_scenario
    for setting, _value, onset in faults:
        number_in_range(f'{setting}: onset', onset, lo=0, hi=duration_s, unit='s', note=' (within the run)',
                        error=ScenarioError)
    events = [{'at_s': onset, 'set': {setting: value}} for setting, value, onset in sorted(faults, key=lambda f: f[2])]
    return parse_scenario({'name': name, 'duration_s': duration_s, 'initial': initial, 'events': events})


def level_values(values):
    """Diagnostic key/values as strings, the way the live node formats them."""
    return {k: (f'{v:.9g}' if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v))
            for k, v in values.items()}


def truth_statuses(settings, block, player=None, k=0, loop_pass=0, looping=False, node=NODE_NAME,
                   hardware_id=None):
    """The ground-truth statuses as dicts {level, name, hardware_id, message, values}: faults (+ scenario).

    settings/block: those of the block just simulated; k: the index of the block that follows it (the
    scenario status describes the time at the block's end, its stamp).
    """
    hw = hardware_id or f'/{node}'
    message, values = ground_truth(settings, block)
    out = [{'level': 0, 'name': f'{node}: faults', 'hardware_id': hw, 'message': message,
            'values': level_values(values)}]
    if player is not None:
        message, values = player.status(k, loop_pass, looping)
        out.append({'level': 0, 'name': f'{node}: scenario', 'hardware_id': hw, 'message': message,
                    'values': level_values(values)})
    return out


def run_offline(sim, scenario, sink, *, block_size=1000, seed=0, start_time_ns=0, progress=None,
                diagnostics_period_s=DIAGNOSTICS_PERIOD_S, scenario_status=True):
    """Play ``scenario`` on ``sim`` as fast as possible into ``sink``; returns a summary dict.

    sink: ``write_block(stamp_ns, end_ns, block)`` and ``write_statuses(stamp_ns, statuses)`` (status
    dicts as ``truth_statuses`` makes them). progress: callable(done_s, total_s, wall_s) or None.
    scenario_status: add the '<node>: scenario' status (False for a run built from command-line options).
    Diagnostics are stamped with the end of the block after which a period of simulation time is due.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError('scenario: a loco_vib.sim.scenario.Scenario')
    fs = sim.sample_rate_hz
    player = ScenarioPlayer(scenario, sim.settings, fs, block_size)
    sensors = SensorChain.for_simulator(sim, seed)    # accelerometers + DAQ after the model, as in the node
    start_run(sim, player, seed, sensors=sensors)
    n_blocks = player.n_blocks
    total_s = n_blocks * block_size / fs
    next_diag = 0.0
    wall0 = time.perf_counter()
    for k in range(n_blocks):
        new = scenario_settings(player, k, sim.settings) if k else None
        if new is not None:
            sim.apply_settings(new)
        blk = sensors.measure(sim.step_block(block_size), sim.settings)
        stamp = block_stamp_ns(start_time_ns, k, block_size, fs)
        end = block_stamp_ns(start_time_ns, k + 1, block_size, fs)
        sink.write_block(stamp, end, blk)
        t_end = (k + 1) * block_size / fs
        if t_end >= next_diag - 1e-12:
            next_diag += diagnostics_period_s
            wall = time.perf_counter() - wall0
            realtime = {'level': 0, 'name': f'{NODE_NAME}: realtime', 'hardware_id': f'/{NODE_NAME}',
                        'message': 'offline run (loco-vib simulate), as fast as possible',
                        'values': level_values({'target_real_time_factor': 0.0,
                                                'achieved_real_time_factor': t_end / max(wall, 1e-9),
                                                'sample_rate_hz': fs, 'block_size': block_size})}
            sink.write_statuses(end, [realtime] + truth_statuses(sim.settings, blk, player if scenario_status else None, k + 1))
        if progress is not None:
            progress(t_end, total_s, time.perf_counter() - wall0)
    wall = time.perf_counter() - wall0
    return {'duration_s': total_s, 'blocks': n_blocks, 'wall_s': wall,
            'real_time_factor': total_s / max(wall, 1e-9)}
