"""`loco-vib simulate`: run the nonlinear model offline as fast as it can and write a rosbag2 MCAP bag."""
import os
import sys
import time

from ..cli import CommandError
from ..sim.settings import FAULT_SEVERITY_SPECS, SPECS_BY_NAME, fault_kind

HELP = 'simulate offline and write a rosbag2 MCAP bag with the live node\'s topics'

# kind -> last part of its parameter name, e.g. 'outer_race' -> 'outer_race_depth_mm' (from the settings table)
FAULT_KINDS = {fault_kind(s.name): s.name.rsplit('.', 1)[1] for s in FAULT_SEVERITY_SPECS}


def register(p):
    p.add_argument('--config', help='machine YAML (default: config/crh_default.yaml)')
    p.add_argument('--scenario', metavar='FILE',
                   help='scenario YAML (drive cycle, fault growth, track sections; see config/scenarios/); '
                        'sets the duration and seed unless --duration/--seed are given')
    p.add_argument('--duration', type=float, help='simulated time, s (required without --scenario)')
    p.add_argument('--speed-rpm', type=float, help='motor speed, rpm (default: the config\'s)')
    p.add_argument('--torque', type=float, help='motor torque, N·m')
    p.add_argument('--random-force', type=float, help='random wheel-rail force amplitude F in F·rand, N')
    p.add_argument('--track', choices=('none', 'german_low', 'german_high'), help='vertical track irregularity')
    p.add_argument('--fault', action='append', default=[], metavar='KIND@POINT:SEVERITY[@ONSET_S]',
                   help='inject a fault, e.g. outer_race@bearing_left:0.1 (mm), tooth_crack@gear:0.5, '
                        'flat@wheel_left:40 (mm), polygon@wheel_left:0.03 (mm; order N: '
                        '--set fault.wheel_left.polygon_order=N); optional onset time in s. Kinds: '
                        + ', '.join(FAULT_KINDS))
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE[@ONSET_S]', dest='settings',
                   help='any run-time setting of the simulator node, e.g. sensor.bearing_left.spike_rate_hz=50@1 '
                        '(sensor/data faults: sensor.<point>.<kind>); optional time in s from which it holds')
    p.add_argument('--seed', type=int, default=None, help='random seed (default: the scenario\'s, else 0)')
    p.add_argument('--block-size', type=int, default=1000)
    p.add_argument('--sample-rate', type=float, default=20000.0, help='output sample rate, Hz')
    p.add_argument('--out', required=True, help='bag directory to create (e.g. bags/run1)')
    p.add_argument('--start-time-ns', type=int, default=None,
                   help='stamp of the first sample (default: now, like a live recording)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')


def parse_fault(text):
    """'KIND@POINT:SEVERITY[@ONSET]' → (setting name, value, onset_s)."""
    try:
        kind, rest = text.split('@', 1)
        point, rest = rest.split(':', 1)
        sev, _, onset = rest.partition('@')
        value = float(sev)
        onset_s = float(onset) if onset else 0.0
    except ValueError:
        raise CommandError(f'--fault {text!r}: expected KIND@POINT:SEVERITY[@ONSET_S], '
                           f'e.g. outer_race@bearing_left:0.1') from None
    if kind not in FAULT_KINDS:
        raise CommandError(f'--fault {text!r}: unknown kind {kind!r} (one of {", ".join(FAULT_KINDS)})')
    return f'fault.{point}.{FAULT_KINDS[kind]}', value, onset_s


def parse_set(text):
    """'NAME=VALUE[@ONSET]' → (setting name, value, onset_s); true/false → bool, numbers → float, or int for an
    integer setting of the table (``fault.wheel_left.polygon_order=22``)."""
    name, sep, rest = text.partition('=')
    if not sep or not name:
        raise CommandError(f'--set {text!r}: expected NAME=VALUE[@ONSET_S], e.g. sensor.wheel_left.dropout=true@2')
    value, _, onset = rest.rpartition('@') if '@' in rest else (rest, '', '')
    try:
        onset_s = float(onset) if onset else 0.0
    except ValueError:
        raise CommandError(f'--set {text!r}: onset {onset!r} is not a number of seconds') from None
    if value.lower() in ('true', 'false'):
        return name, value.lower() == 'true', onset_s
    if _is_integer_setting(name):
        try:
            return name, int(value), onset_s
        except ValueError:
            raise CommandError(f'--set {text!r}: {name} is an integer, got {value!r}') from None
    try:
        return name, float(value), onset_s
    except ValueError:
        return name, value, onset_s


def _is_integer_setting(name):
    """Whether ``name`` is a setting of the table whose values are integers (not bool)."""
    spec = SPECS_BY_NAME.get(name)
    return spec is not None and type(spec.default) is int


def _progress(done, total, wall):
    width = 30
    frac = done / total if total else 1.0
    bar = '#' * int(width * frac)
    sys.stderr.write(f'\r[{bar:<{width}}] {100 * frac:5.1f}%  {done:6.2f}/{total:.2f} s  '
                     f'{done / max(wall, 1e-9):5.2f}x real time')
    sys.stderr.flush()


OPERATING_OPTIONS = (('speed_rpm', 'speed_rpm'), ('torque_nm', 'torque'),
                     ('excitation.random_force_n', 'random_force'), ('excitation.track_irregularity', 'track'))


def _scenario(args, sim):
    """(Scenario, seed, from_file): the --scenario file, or one built from the operating options."""
    from ..sim.run import check_fault_components, fault_schedule_scenario
    from ..sim.scenario import ScenarioError, load_scenario
    from ..sim.settings import SettingError

    if args.scenario:
        for setting, option in OPERATING_OPTIONS + ((None, 'fault'), (None, 'settings')):
            if getattr(args, option):
                flag = 'set' if option == 'settings' else option.replace('_', '-')
                raise CommandError(f'--{flag}: cannot be combined with --scenario '
                                   '(put it under initial: or events: in the scenario file)')
        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as exc:
            raise CommandError(str(exc)) from None
        if args.duration is not None:
            try:
                scenario = scenario.with_duration(args.duration)
            except ScenarioError as exc:
                raise CommandError(str(exc)) from None
        seed = args.seed if args.seed is not None else (scenario.seed or 0)
        return scenario, seed, True
    if args.duration is None:
        raise CommandError('--duration: required without --scenario')
    from ..config import limits
    limits.SIMULATE_DURATION_S.check('--duration', args.duration)
    initial = {name: getattr(args, option) for name, option in OPERATING_OPTIONS
               if getattr(args, option) is not None}
    faults = [parse_fault(f) for f in args.fault] + [parse_set(text) for text in args.settings]
    try:
        check_fault_components(sim.model, [name for name, _, _ in faults])
        sim.settings.updated(**{**initial, **{name: value for name, value, _ in faults}})
        return fault_schedule_scenario(args.duration, initial, faults), args.seed or 0, False
    except (SettingError, ScenarioError) as exc:
        raise CommandError(str(exc)) from None


def run(args):
    from ..sim.offline_bag import simulate_bag
    from ..config import ConfigError, default_config_path, load_config
    from ..model.static import StaticConvergenceError
    from ..sim.blas import limit_blas_threads
    from ..sim.integrator import TransmissionSimulator
    from ..sim.scenario import ScenarioError
    from ..sim.settings import SettingError

    from ..config import limits
    limits.BLOCK_SIZE.check('--block-size', args.block_size)
    limits.SAMPLE_RATE_HZ.check('--sample-rate', args.sample_rate)
    if args.seed is not None:
        limits.SEED.check('--seed', args.seed)
    if args.start_time_ns is not None:
        limits.START_TIME_NS.check('--start-time-ns', args.start_time_ns)
    from ..bag import BagError
    from ..bag.writer import check_new_bag_directory
    try:                                   # before the model is built (seconds)
        check_new_bag_directory(args.out)
    except BagError as exc:
        raise CommandError(f'--out {exc}') from None
    limit_blas_threads()
    try:
        cfg = load_config(args.config or default_config_path())
        sim = TransmissionSimulator(cfg, sample_rate_hz=args.sample_rate, seed=args.seed or 0)
    except (ConfigError, StaticConvergenceError) as exc:
        raise CommandError(str(exc)) from None
    scenario, seed, from_file = _scenario(args, sim)
    limits.SIMULATE_DURATION_S.check('--duration' if args.duration is not None else f'{args.scenario}: duration_s',
                                     scenario.duration_s)
    start = args.start_time_ns if args.start_time_ns is not None else time.time_ns()
    try:
        summary = simulate_bag(cfg, args.out, scenario=scenario, seed=seed, sample_rate_hz=sim.sample_rate_hz,
                               block_size=args.block_size, start_time_ns=start, sim=sim, scenario_status=from_file,
                               progress=None if args.quiet else _progress)
    except (ScenarioError, SettingError) as exc:   # a ramp's rate checked against the config's own defaults
        raise CommandError(str(exc)) from None
    except BagError as exc:                        # a write failed (disk full)
        raise CommandError(str(exc)) from None
    if not args.quiet:
        sys.stderr.write('\n')
    print(f'wrote {args.out}: {summary["duration_s"]:.2f} s simulated, {summary["messages"]} messages, '
          f'{summary["wall_s"]:.1f} s wall ({summary["real_time_factor"]:.2f}x real time)'
          + (f', scenario {scenario.name} seed {seed}' if from_file else ''))
    for f in summary['files']:                 # as the user named the bag (the writer holds absolute paths)
        print(f'  {os.path.join(args.out, os.path.basename(f))}')
    return 0
