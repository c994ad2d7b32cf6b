"""The reference monitor's verdicts on a truth bag, as a user would run it on simulator data.

The monitor's core runs over the bag through the same path as `loco-vib analyze`
(``loco_vib.monitor.bag_analysis.analyze_bag``, one PointMonitor per point in log-time order), with
``demod_band='resonance'`` and a healthy baseline learnt from a *separate* healthy run: a baseline
file, a healthy bag, or a healthy twin simulated here at the truth's speeds and excitation (other
seed). Its windows become the statuses the monitor node would publish, read through
REFERENCE_MAPPING like any other pipeline's.
"""
import os
import tempfile

from loco_vib.monitor.sensor_check import speed_bin
from loco_vib.score.mapping import REFERENCE_FINDINGS_KEY, REFERENCE_MAPPING, REFERENCE_SENSOR_KEY, STATE_RANK
from loco_vib.score.verdicts import Verdicts, timelines_from_statuses

REFERENCE_DEMOD_BAND = 'resonance'
TWIN_DURATION_S = 8.0
TWIN_SEED = 104729          # any seed the scored runs do not use: the baseline must not be the scored run
MAX_TWINS = 8
MIN_TWIN_RPM = 100.0        # standstill and crawling: no baseline to learn
SPEED_STEP = 0.05           # the baseline's speed bins (MonitorSettings.baseline_speed_step)
TWIN_SETTINGS = ('speed_rpm', 'torque_nm', 'excitation.random_force_n', 'excitation.track_irregularity',
                 'excitation.mesh_stiffness_variation')


REFERENCE_SENSOR_WINDOWS = 4  # the sensor check's reference: the scored run's first windows (as bench_sensors)


def reference_settings(**overrides):
    """The reference monitor's MonitorSettings: ``demod_band='resonance'``, and a sensor check that learns
    its gain/noise/polarity reference over the scored run's first REFERENCE_SENSOR_WINDOWS windows
    (unless ``sensor.reference_windows`` is set). The bands' baseline comes from a separate healthy run,
    but a sensor's reference must be its own: its sensitivity and mounting are the installed ones."""
    from dataclasses import replace

    from loco_vib.monitor import MonitorSettings
    from loco_vib.monitor.sensor_check import SensorCheckSettings
    sensor = overrides.pop('sensor', None) or SensorCheckSettings()
    if not sensor.reference_windows:
        sensor = replace(sensor, reference_windows=REFERENCE_SENSOR_WINDOWS)
    return MonitorSettings(demod_band=overrides.pop('demod_band', REFERENCE_DEMOD_BAND), sensor=sensor, **overrides)


def _analyze(path, settings, config=None, baselines=None, points=None, warn=None):
    from loco_vib.monitor import analyze_bag
    return analyze_bag(path, points=points, config=config, settings=settings, baselines=baselines, warn=warn)


def baseline_from_bag(path, settings=None, config=None, points=None, warn=None):
    """{point: baseline dict} learnt from every evaluated window of a healthy bag (as --save-baseline);
    ``warn(text)`` gets the bag reader's warnings (default ``warnings.warn``)."""
    from loco_vib.monitor import frozen_baselines
    result = _analyze(path, settings or reference_settings(), config, points=points, warn=warn)
    return frozen_baselines({point: entry['baseline'] for point, entry in result.items()})


def merge_baselines(parts):
    """One {point: baseline dict} from several (different speeds fill different speed bins)."""
    out = {}
    for part in parts:
        for point, d in part.items():
            merged = out.setdefault(point, {'speed_step': d.get('speed_step', 0.05), 'quantile': d.get('quantile', 0.5),
                                            'bins': {}})
            merged['bins'].update(d.get('bins', {}))
    return out


def simulate_healthy_twin(operating_points, out_dir, config=None, duration_s=TWIN_DURATION_S, seed=TWIN_SEED):
    """Write one healthy bag per operating point (dict of TWIN_SETTINGS values) under out_dir; returns paths."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.offline_bag import simulate_bag
    cfg = load_config(config or default_config_path())
    paths = []
    for i, op in enumerate(operating_points):
        path = os.path.join(out_dir, f'healthy_{i}')
        simulate_bag(cfg, path, duration_s, changes={k: v for k, v in op.items() if k in TWIN_SETTINGS},
                     seed=seed + i, start_time_ns=1_700_000_000_000_000_000)
        paths.append(path)
    return paths


def twin_operating_points(operating, speed_step=SPEED_STEP, max_twins=MAX_TWINS, min_rpm=MIN_TWIN_RPM):
    """One operating point per speed bin of the baseline (5 % steps) the run visits, the first seen in it;
    at most max_twins of them, spread over the bins (a run through many speeds wants --healthy)."""
    by_bin = {}
    for op in operating:
        rpm = op.get('speed_rpm', 0.0)
        if rpm >= min_rpm:
            by_bin.setdefault(speed_bin(rpm, speed_step), op)
    bins = sorted(by_bin)
    if len(bins) > max_twins:
        bins = [bins[round(i * (len(bins) - 1) / (max_twins - 1))] for i in range(max_twins)]
    return [by_bin[b] for b in bins]


def twin_baseline(truth, settings=None, config=None, duration_s=TWIN_DURATION_S, seed=TWIN_SEED):
    """Baseline from healthy twins of the truth run (its speeds, with their torque and excitation)."""
    settings = settings or reference_settings()
    ops = twin_operating_points(truth.operating_points(), settings.baseline_speed_step)
    with tempfile.TemporaryDirectory(prefix='loco_vib_twin_') as tmp:
        paths = simulate_healthy_twin(ops, tmp, config, duration_s, seed)
        return merge_baselines([baseline_from_bag(p, settings, config) for p in paths])


def reference_verdicts(truth, baselines, settings=None, config=None, points=None, warn=None):
    """Verdicts of the reference monitor's core over the truth bag, judged against ``baselines``;
    ``warn(text)`` gets the bag reader's warnings (default ``warnings.warn``)."""
    result = _analyze(truth.path, settings or reference_settings(), config, baselines=baselines, points=points,
                      warn=warn)
    items = []
    for point, entry in result.items():
        t0 = (entry['t_ref_ns'] - truth.origin_ns) * 1e-9
        items += [(t0 + t_s, status) for t_s, status in _point_statuses(point, entry)]
    timelines, count = timelines_from_statuses(items, REFERENCE_MAPPING)
    return Verdicts(source=str(truth.path), timelines=timelines,
                    alignment='window end times', statuses=count)


def _status(point, level, values):
    return {'name': REFERENCE_MAPPING.status_name.format(point=point), 'level': STATE_RANK[level], 'values': values}


def _point_statuses(point, entry):
    """[(t_s, status)] a monitor node would publish for one point of analyze_bag's result: one per window
    (band states, sensor.state and sensor.fault), and, where the point has no window (a dead channel),
    its sensor status on the update grid (sensor values only: the bands say nothing there)."""
    out, window_times = [], set()
    for s in entry['summaries']:
        values = {f'{band}.state': b['state'] for band, b in s['bands'].items()}
        values.update({REFERENCE_SENSOR_KEY: s['sensor']['state'], REFERENCE_FINDINGS_KEY: s['sensor']['fault']})
        out.append((s['t_s'], _status(point, s['level'], values)))
        window_times.add(round(s['t_s'], 6))
    for t_s, sensor in entry.get('sensor', ()):
        if round(t_s, 6) not in window_times:
            out.append((t_s, _status(point, sensor.state, {REFERENCE_SENSOR_KEY: sensor.state,
                                                           REFERENCE_FINDINGS_KEY: sensor.fault_text})))
    return out
