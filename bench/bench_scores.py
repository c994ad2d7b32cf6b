"""The reference monitor's public benchmark: `loco-vib score --reference` over simulator runs.

    python -m bench.bench_scores [BAG ...] [--json FILE] [--out DIR] [--duration S] [--healthy-duration S]
    python -m bench.bench_scores --scenarios [NAME ...] --out DIR [--seed-offset N] [--json FILE]
    ... [--long-record-windows N]    the monitor's long_record.windows (0: off; a before/after on the same bags)
    ... [--long-record-shaft-lines K]    its long_record.shaft_lines (0: the inner race's catalogue lines alone)

With bags (any truth bags: scenario runs, recordings), each is scored. Without, it first simulates
the constant-speed fault runs (motor 3200 rpm, 2000 N·m, default excitation): one per fault kind,
healthy for ONSET_S and then faulty, plus a longer healthy run for the false-alarm rate, and two
compounds: an outer-race spall with an inner-race or a roller spall in the same box.

With --scenarios, it plays each shipped scenario (config/scenarios/*.yaml, or the names given) in
full with `loco-vib simulate --scenario` at its own seed, and a healthy twin of it: the same file
with every fault.* setting taken out of its events, at the seed + HEALTHY_SEED_STEP. Each run is
scored as `loco-vib score RUN --reference --healthy TWIN` does (baseline learnt from the twin, never
from the run being scored). --seed-offset N moves every seed by N: a separate set of runs for tuning
the monitor, so that the scored runs are never the ones it was tuned on.

Every bag is scored as `loco-vib score BAG --reference` does: the monitor's core with
demod_band=resonance and a baseline from a healthy twin (same speeds and excitation, another
seed; one twin per distinct operating point, shared between bags). Printed per bag and injected
fault, on the point at the fault: the warn and alarm delays and the severity at detection; and the
false alarms over all points and fault kinds: entries into warn-or-worse and into alarm per hour of
healthy running of one point and kind (sum of entries / sum of healthy time), with the kinds that
raised them.
"""
import argparse
import json
import os
import sys
import tempfile
import time

ONSET_S = 4.0
DURATION_S = 12.0
HEALTHY_DURATION_S = 60.0
FAULT_RUNS = (            # (name, --fault): moderate severities, each kind on its own component
    ('outer_race', 'outer_race@bearing_left:0.1'),
    ('inner_race', 'inner_race@bearing_left:0.1'),
    ('roller', 'roller@bearing_left:0.1'),
    ('tooth_crack', 'tooth_crack@gear:0.5'),
    ('flat', 'flat@wheel_left:40'),
    # compounds: a second spall in the box of an outer-race spall, both from the onset
    ('outer_inner', ('outer_race@bearing_left:0.1', 'inner_race@bearing_left:0.1')),
    ('outer_roller', ('outer_race@bearing_left:0.1', 'roller@bearing_left:0.1')),
    ('polygon', 'polygon@wheel_left:0.01'),        # order 20 (the default): 10 µm, a moderate polygon (seed 29)
)


def generate(out_dir, duration_s=DURATION_S, healthy_s=HEALTHY_DURATION_S, onset_s=ONSET_S, seed=21):
    """Simulate the healthy run and the constant-speed fault runs into out_dir; returns the bag paths."""
    runs = [('healthy', (), healthy_s)] + [(name, (faults,) if isinstance(faults, str) else faults, duration_s)
                                            for name, faults in FAULT_RUNS]
    paths = []
    for i, (name, faults, dur) in enumerate(runs):
        argv = ['simulate', '--duration', f'{dur:g}', '--seed', str(seed + i)]
        for fault in faults:
            argv += ['--fault', f'{fault}@{onset_s:g}']
        paths.append(_simulate(argv, os.path.join(out_dir, name)))
    return paths


HEALTHY_SEED_STEP = 1000
SCENARIO_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config', 'scenarios')
FAULT_PREFIX = 'fault.'


def _scenario_paths(names=None):
    files = sorted(f for f in os.listdir(SCENARIO_DIR) if f.endswith('.yaml'))
    paths = {f[:-5]: os.path.join(SCENARIO_DIR, f) for f in files}
    unknown = [n for n in names or () if n not in paths]
    if unknown:
        raise SystemExit(f'--scenarios: unknown {", ".join(unknown)} (shipped: {", ".join(paths)})')
    return [(n, paths[n]) for n in (names or paths)]


def healthy_scenario(path, out_path):
    """Write the scenario at ``path`` with every fault.* setting taken out (initial and events) to out_path."""
    from loco_vib.config.loader import yaml_load
    import yaml
    with open(path, encoding='utf-8') as f:
        data = yaml_load(f)
    data['name'] = f'{data["name"]}_healthy'
    data['description'] = f'healthy twin of {data["name"][:-8]}: its events without the fault settings'
    data['initial'] = {k: v for k, v in (data.get('initial') or {}).items() if not k.startswith(FAULT_PREFIX)}
    events = []
    for ev in data.get('events') or []:
        for kind in ('set', 'ramp'):
            if kind in ev:
                ev[kind] = {k: v for k, v in ev[kind].items() if not k.startswith(FAULT_PREFIX)}
                if not ev[kind]:
                    del ev[kind]
        if 'set' in ev or 'ramp' in ev:
            if 'ramp' not in ev:
                ev.pop('over_s', None), ev.pop('law', None), ev.pop('growth', None)
            events.append(ev)
    data['events'] = events
    with open(out_path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(data, f, sort_keys=False)
    return out_path


def _simulate(argv, path):
    from loco_vib.cli import main as cli_main
    import shutil
    if os.path.isdir(path):                      # reused: the runs are deterministic in their seed
        return path
    t0 = time.perf_counter()
    partial = path + '.partial'                  # an interrupted run is never taken for a finished one
    shutil.rmtree(partial, ignore_errors=True)
    if cli_main(argv + ['--quiet', '--out', partial, '--start-time-ns', '1700000000000000000']) != 0:
        raise RuntimeError(f'simulate {" ".join(argv)} failed')
    os.rename(partial, path)
    print(f'simulated {path} ({time.perf_counter() - t0:.0f} s wall)', flush=True)
    return path


def generate_scenarios(out_dir, names=None, seed_offset=0):
    """Simulate each scenario and its healthy twin into out_dir; returns [(run path, twin path)]."""
    from loco_vib.sim.scenario import load_scenario
    pairs = []
    for name, path in _scenario_paths(names):
        seed = (load_scenario(path).seed or 0) + seed_offset
        run_path = _simulate(['simulate', '--scenario', path, '--seed', str(seed)], os.path.join(out_dir, name))
        twin_yaml = healthy_scenario(path, os.path.join(out_dir, f'{name}_healthy.yaml'))
        twin_path = _simulate(['simulate', '--scenario', twin_yaml, '--seed', str(seed + HEALTHY_SEED_STEP)],
                              os.path.join(out_dir, f'{name}_healthy'))
        pairs.append((run_path, twin_path))
    return pairs


def score_with_healthy(path, healthy_path, settings=None):
    """The score document of one truth bag, baseline learnt from the healthy bag (score --reference --healthy)."""
    from loco_vib.score import read_truth, score
    from loco_vib.score.reference import baseline_from_bag, reference_verdicts
    truth = read_truth(path)
    verdicts = reference_verdicts(truth, baseline_from_bag(healthy_path, settings), settings)
    return score(truth, verdicts, pipeline='reference monitor core')


def score_bag(path, baseline_cache, settings=None):
    """The score document of one truth bag for the reference monitor (twin baselines cached by operating point)."""
    from loco_vib.score import read_truth, score
    from loco_vib.score.reference import reference_verdicts, twin_baseline
    truth = read_truth(path)
    key = json.dumps(truth.operating_points(), sort_keys=True)
    if key not in baseline_cache:
        baseline_cache[key] = twin_baseline(truth, settings)
    verdicts = reference_verdicts(truth, baseline_cache[key], settings)
    return score(truth, verdicts, pipeline='reference monitor core')


def summary(doc):
    """Per bag: the at-location detections and the pooled false alarms."""
    chosen = []
    for ep in doc['truth']['faults']:
        rows = [r for r in doc['detections'] if r['mapped'] and (r['location'], r['fault'], r['onset_s']) ==
                (ep['location'], ep['fault'], ep['onset_s'])]
        at = [r for r in rows if r['at_location']]
        # a fault away from any measurement point (the gear): the point that warns first
        first = sorted(rows, key=lambda r: (r['warn']['delay_s'] is None, r['warn']['delay_s'] or 0.0))
        chosen += at or first[:1]
    dets = [{'fault': r['fault'], 'point': r['point'], 'onset_s': r['onset_s'],
             'severity': r['severity_at_onset'], 'unit': r['unit'],
             'warn_delay_s': r['warn']['delay_s'], 'alarm_delay_s': r['alarm']['delay_s'],
             'severity_at_warn': r['warn']['severity_at_detection'],
             'severity_at_alarm': r['alarm']['severity_at_detection']} for r in chosen]
    from loco_vib.score.mapping import mechanical_fault_kinds
    mechanical = set(mechanical_fault_kinds())
    fa = [r for r in doc['false_alarms'] if r['fault'] in mechanical]
    sensor_fa = [r for r in doc['false_alarms'] if r['fault'] not in mechanical]
    healthy_s = sum(r['healthy_s'] for r in fa)
    sensor_healthy_s = sum(r['healthy_s'] for r in sensor_fa)
    by_kind = {}
    for r in doc['false_alarms']:
        if r['count']:
            by_kind[r['fault']] = by_kind.get(r['fault'], 0) + r['count']
    return {'bag': doc['truth']['bag'], 'detections': dets,
            'healthy_s_per_point_kind': healthy_s / max(len(fa), 1),
            'false_warn_per_hour': sum(r['count'] for r in fa) / healthy_s * 3600 if healthy_s else None,
            'false_alarm_per_hour': sum(r['alarm_count'] for r in fa) / healthy_s * 3600 if healthy_s else None,
            'wrong_state_fraction': sum(r['wrong_state_s'] for r in fa) / healthy_s if healthy_s else None,
            'sensor_false_warn_per_hour': (sum(r['count'] for r in sensor_fa) / sensor_healthy_s * 3600
                                           if sensor_healthy_s else None),
            'false_warns_by_kind': by_kind}


def _f(v, fmt):
    return '-' if v is None else fmt.format(v)


def format_summaries(rows):
    lines = [f'{"bag":<14} {"fault @ point":<26} {"severity":>9} {"warn delay":>10} {"alarm delay":>11}  '
             f'{"FA warn+/h":>10} {"FA alarm/h":>10} {"wrong %":>7} {"sensor FA/h":>11}  false warns by kind']
    for s in rows:
        name = os.path.basename(str(s['bag']).rstrip('/'))
        fa = (f'{_f(s["false_warn_per_hour"], "{:.0f}"):>10} {_f(s["false_alarm_per_hour"], "{:.0f}"):>10} '
              f'{_f(s["wrong_state_fraction"] and 100 * s["wrong_state_fraction"], "{:.1f}"):>7} '
              f'{_f(s.get("sensor_false_warn_per_hour"), "{:.0f}"):>11}  '
              + (', '.join(f'{k} {n}' for k, n in sorted(s['false_warns_by_kind'].items())) or 'none'))
        if not s['detections']:
            lines.append(f'{name:<14} {"(no fault)":<26} {"":>9} {"":>10} {"":>11}  {fa}')
        for d in s['detections']:
            sev = f'{d["severity"]:g} {"" if d["unit"] == "1" else d["unit"]}'.strip()
            lines.append(f'{name:<14} {d["fault"] + " @ " + d["point"]:<26} {sev:>9} '
                         f'{_f(d["warn_delay_s"], "{:.2f} s"):>10} {_f(d["alarm_delay_s"], "{:.2f} s"):>11}  {fa}')
    return '\n'.join(lines)


def run(bags=None, out_dir=None, json_path=None, duration_s=DURATION_S, healthy_s=HEALTHY_DURATION_S,
        scenarios=None, seed_offset=0, long_record_windows=None, long_record_shaft_lines=None):
    """Score the bags given, or the constant-speed runs, or (scenarios: a list, [] = all) the scenario runs.
    long_record_windows, long_record_shaft_lines: the monitor's long_record.windows (0: off, the 1 s
    windows alone) and long_record.shaft_lines (None: their defaults)."""
    from loco_vib.monitor.long_record import LongRecordSettings
    from loco_vib.score.reference import reference_settings
    chosen = {k: v for k, v in (('windows', long_record_windows), ('shaft_lines', long_record_shaft_lines))
              if v is not None}
    settings = reference_settings(long_record=LongRecordSettings(**chosen)) if chosen else None
    t0 = time.perf_counter()
    tmp = None
    if not bags and out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix='bench_scores_')
        out_dir = tmp.name
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    if scenarios is not None:
        pairs = generate_scenarios(out_dir, scenarios, seed_offset)
        docs = [score_with_healthy(b, h, settings) for b, h in pairs]
    else:
        bags = bags or generate(out_dir, duration_s, healthy_s, seed=21 + seed_offset)
        cache = {}
        docs = [score_bag(b, cache, settings) for b in bags]
    rows = [summary(d) for d in docs]
    print(format_summaries(rows))
    print(f'({len(docs)} bags, {time.perf_counter() - t0:.0f} s)')
    if json_path:
        with open(json_path, 'w') as f:
            json.dump({'summaries': rows, 'scores': docs}, f, indent=1, default=str)
    if tmp is not None:
        tmp.cleanup()
    return {'summaries': rows}


def main(argv=None):
    p = argparse.ArgumentParser(prog='python -m bench.bench_scores', description=__doc__.splitlines()[0])
    p.add_argument('bags', nargs='*', help='truth bags to score (default: simulate the constant-speed fault runs)')
    p.add_argument('--scenarios', nargs='*', metavar='NAME',
                   help='play the shipped scenarios (all, or these) and their healthy twins, and score them')
    p.add_argument('--seed-offset', type=int, default=0, help='add this to every seed (a separate tuning set)')
    p.add_argument('--out', help='keep the simulated runs here (reused when present)')
    p.add_argument('--json', help='write the summaries and full score documents here')
    p.add_argument('--duration', type=float, default=DURATION_S, help='fault run length, s')
    p.add_argument('--healthy-duration', type=float, default=HEALTHY_DURATION_S, help='healthy run length, s')
    p.add_argument('--long-record-windows', type=int, metavar='N',
                   help="the monitor's long_record.windows (default: its default; 0: off, for a before/after)")
    p.add_argument('--long-record-shaft-lines', type=int, metavar='K',
                   help="the monitor's long_record.shaft_lines (default: its default; 0: none)")
    a = p.parse_args(argv)
    if a.scenarios is not None and a.bags:
        p.error('--scenarios simulates its own runs: no BAG with it')
    run(a.bags, a.out, a.json, a.duration, a.healthy_duration, a.scenarios, a.seed_offset, a.long_record_windows,
        a.long_record_shaft_lines)
    return 0


if __name__ == '__main__':
    sys.exit(main())
