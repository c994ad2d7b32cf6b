"""Fixed-length windows of a bag's accelerations, labelled with the faults in effect over each window.

A window is ``n = round(window_s * fs)`` consecutive samples of every measurement point, starting
every ``hop_s`` from the bag's first sample; windows that cross a gap (a dropped block) are left out.
Each window carries:
  accel            (W, P, n, 3) float32, m/s² (axial, lateral, vertical) per point
  t_start_ns/t_end_ns (W,) int64, stamps of its first sample and of the sample after its last
  shaft_speed_rad_s (W, S), mean of the JointState speeds stamped inside the window (else interpolated)
  severity         (W, F), each fault parameter's value over the window farthest from 0 (the largest for
                   a growing fault; signed: a bias or time offset may be negative), 0 while healthy
  active_fraction  (W, F), the share of the window during which that fault was present
  fault_kind / fault_location (W,), '+'-joined over the faults present (active_fraction > 0; 'none' / ''
                   when healthy), so a fault whose value is 0 (a dead channel's gain) is named too
The fault parameters F are the severity parameters of the settings table (fault.<location>.<kind>),
plus any other fault the bag's ground truth names; the ground truth is ``loco_vib.score.truth``'s
reading of the bag (onsets exact, severities between its 1 Hz samples interpolated, an end at the
first status without the fault).
"""
import numpy as np

from ..bag import open_bag
from ..config.limits import EXPORT_BYTES, at_least_one_sample, number_in_range
from ..outputs import output_file
from ..topics import cdr
from ..topics.recorded import NoAccelerationTopics, recorded_streams
from ..score.truth import TruthError, read_truth
from ..sim.settings import FAULT_SEVERITY_SPECS, fault_kind

NS = 1_000_000_000


class ExportError(ValueError):
    """The bag lacks what a windowed export needs (accelerations, a consistent sample rate, ...)."""


def fault_parameters():
    """Names of the settings table's fault-severity parameters, in table order."""
    return [s.name for s in FAULT_SEVERITY_SPECS]


def _read(path, warn=None):
    """Accel blocks per point and the (stamp ns, {shaft: rad/s}) speed samples of the bag; ``warn(text)``
    gets the bag reader's warnings (truncated file, damaged chunk), default ``warnings.warn``."""
    blocks, speeds = {}, []
    with open_bag(path, warn=warn) as bag:
        try:
            accel_topics, speed_topics = recorded_streams(bag.topics, path)
        except NoAccelerationTopics as exc:
            raise ExportError(str(exc)) from None
        kinds = {}
        for name, (_prefix, point) in accel_topics.items():
            if point in blocks:
                raise ExportError(f'{path}: two accel topics for point {point!r} (several simulators?)')
            kinds[name] = point
            blocks[point] = []
        kinds.update(dict.fromkeys(speed_topics))
        for topic, _type, log_ns, raw in bag.messages(topics=list(kinds)):
            point = kinds[topic]
            try:
                decoded = cdr.decode_accel_block(raw) if point is not None else cdr.decode_joint_state(raw)
            except ValueError as exc:
                raise ExportError(f'{path}: {topic}: message logged at {log_ns} ns: {exc}') from None
            if point is not None:
                stamp, _frame, t_rel, accel = decoded
                blocks[point].append((stamp, t_rel, accel))
            elif len(decoded['velocity']) == len(decoded['name']):
                speeds.append((decoded['stamp_ns'], dict(zip(decoded['name'], decoded['velocity']))))
    return blocks, speeds


def _sample_rate(blocks):
    """Hz: the rate the blocks' own sample times give (``monitor.stream.block_rate_hz``, the monitor's
    and analyze's rule), one for every block; for 1-sample blocks, the median of samples over stamp
    step between consecutive blocks. Not the stamps' overall span: a lost block (a gap, which the
    windows skip) lowers that."""
    from ..monitor.stream import MalformedBlock, block_rate_hz, same_rate
    rates = []
    for point, bl in blocks.items():
        for stamp, t_rel, _accel in bl:
            try:
                rate = block_rate_hz(t_rel)
            except MalformedBlock as exc:
                raise ExportError(f'{point}: block stamped {stamp} ns: {exc}') from None
            if rate is not None:
                rates.append(rate)
    if not rates:      # 1-sample blocks: the step between consecutive stamps, gaps being the exception
        steps = [(b[0] - a[0]) / a[2].shape[0] for bl in blocks.values() for a, b in zip(bl, bl[1:])]
        steps = [s for s in steps if s > 0]
        if not steps:
            raise ExportError('sample rate: cannot tell it from single-sample blocks without two stamps')
        rates = [round(NS / float(np.median(steps)), 3)]
    distinct = []
    for r in rates:
        if not any(same_rate(r, d) for d in distinct):
            distinct.append(r)
    if len(distinct) != 1:
        raise ExportError(f'sample rate: expected one rate over all accel blocks, found {sorted(distinct)} Hz')
    return distinct[0]


def _signals(blocks, fs):
    """(t0_ns, {point: (N, 3) float32 with NaN where no block arrived})."""
    t0 = min(bl[0][0] for bl in blocks.values() if bl)
    ends = [int(round((s - t0) * fs / NS)) + a.shape[0] for bl in blocks.values() for s, _, a in bl]
    n_total = max(ends)
    out = {}
    for point, bl in blocks.items():
        x = np.full((n_total, 3), np.nan, dtype=np.float32)
        for stamp, _t, accel in bl:
            i = int(round((stamp - t0) * fs / NS))
            x[i:i + accel.shape[0]] = accel
        out[point] = x
    return t0, out


def _window_samples(window_s, hop_s, fs):
    """(window, hop) in samples at ``fs`` Hz; each of window_s, hop_s (s) must be at least one sample."""
    for field, value in (('window_s', window_s), ('hop_s', hop_s)):
        at_least_one_sample(field, value, fs, where="the bag's ", error=ExportError)
    return int(round(window_s * fs)), int(round(hop_s * fs))


def _check_export_size(windows, points, samples):
    """ExportError when the (windows, points, samples, 3) float32 array would exceed EXPORT_BYTES."""
    size = windows * points * samples * 3 * 4
    if size > EXPORT_BYTES.hi:
        raise ExportError(f'hop_s: {windows} windows of {samples} samples x {points} points would hold '
                          f'{size / 1e9:.3g} GB of accelerations; must be <= {EXPORT_BYTES.hi / 1e9:g} GB '
                          f'({EXPORT_BYTES.what}): raise hop_s or shorten window_s')


def _farthest_from_zero(values):
    """The value of largest magnitude (signed: a negative bias or time offset is a fault too)."""
    return max(values, key=abs)


def _episode_labels(episode, t0_s, t1_s, bag_end_s):
    """(severity farthest from 0, fraction of [t0_s, t1_s) with the fault present) of one FaultEpisode."""
    lo, hi = max(episode.onset_s, t0_s), min(bag_end_s if episode.end_s is None else episode.end_s, t1_s)
    if hi <= lo:
        return 0.0, 0.0
    inside = [episode.severity_at(t) for t in (lo, hi - 1e-12)]
    inside += [v for t, v in zip(episode.times_s, episode.severities) if lo <= t < hi]
    return _farthest_from_zero(inside), (hi - lo) / (t1_s - t0_s)


def _labels(path, ts, te):
    """(parameters, severity (W, F), active_fraction (W, F)) from the bag's ground truth (NaN without one)."""
    params = fault_parameters()
    try:
        truth = read_truth(path, warn=lambda text: None)
    except TruthError:
        nan = np.full((len(ts), len(params)), np.nan)
        return params, nan, nan.copy()
    params += sorted({e.parameter for e in truth.episodes} - set(params))
    severity = np.zeros((len(ts), len(params)))
    active = np.zeros_like(severity)
    for e in truth.episodes:
        j = params.index(e.parameter)
        for w in range(len(ts)):
            sev, frac = _episode_labels(e, (ts[w] - truth.origin_ns) * 1e-9, (te[w] - truth.origin_ns) * 1e-9,
                                        truth.end_s)
            severity[w, j] = _farthest_from_zero((severity[w, j], sev))
            active[w, j] = min(1.0, active[w, j] + frac)
    return params, severity, active


def bag_windows(path, window_s=1.0, hop_s=None, warn=None):
    """Windows of the bag at ``path`` (see the module docstring); returns a dict of numpy arrays.
    ``warn(text)``: receives the bag reader's warnings (default ``warnings.warn``)."""
    window_s = number_in_range('window_s', window_s, lo=0, lo_open=True, unit='s', error=ExportError)
    hop_s = window_s if hop_s is None else number_in_range('hop_s', hop_s, lo=0, lo_open=True, unit='s',
                                                           error=ExportError)
    blocks, speeds = _read(path, warn)
    fs = _sample_rate(blocks)
    t0, signals = _signals(blocks, fs)
    points = sorted(signals)
    n, hop = _window_samples(window_s, hop_s, fs)
    n_total = min(x.shape[0] for x in signals.values())
    candidates = range(0, max(n_total - n + 1, 0), hop)
    _check_export_size(len(candidates), len(points), n)     # before the gap scan, which is as costly
    starts = [i for i in candidates if not any(np.isnan(signals[p][i:i + n]).any() for p in points)]
    if not starts:
        raise ExportError(f'window_s: {window_s} s is longer than the bag\'s gap-free stretches '
                          f'({n_total / fs:.3f} s of samples)')
    starts = np.array(starts)
    ts = t0 + np.round(starts * NS / fs).astype(np.int64)
    te = t0 + np.round((starts + n) * NS / fs).astype(np.int64)
    accel = np.stack([np.stack([signals[p][i:i + n] for p in points]) for i in starts])
    shafts = sorted({name for _, sp in speeds for name in sp})
    speed_t = np.array([s for s, _ in speeds], dtype=np.int64)
    speed = np.full((len(starts), len(shafts)), np.nan)
    for j, shaft in enumerate(shafts):
        ok = np.array([shaft in sp for _, sp in speeds], dtype=bool)
        t, v = speed_t[ok], np.array([sp[shaft] for _, sp in speeds if shaft in sp])
        for w in range(len(starts)):
            inside = (t >= ts[w]) & (t < te[w])
            speed[w, j] = v[inside].mean() if inside.any() else np.interp(0.5 * (ts[w] + te[w]), t, v)
    params, severity, active = _labels(path, ts, te)
    kind, location = [], []
    for w in range(len(starts)):
        # present: by the time it was in force, not by its severity, which may be 0 or below (a dead
        # channel's gain 0, a negative bias or clock offset)
        present = [params[j].split('.', 2) for j in range(len(params)) if active[w, j] > 0]
        unknown = np.isnan(severity[w]).all()
        kind.append('unknown' if unknown else '+'.join(fault_kind(k) for _, _, k in present) or 'none')
        location.append('+'.join(loc for _, loc, _ in present))
    return {'accel': accel, 'points': np.array(points), 'sample_rate_hz': np.float64(fs),
            'window_s': np.float64(n / fs), 'hop_s': np.float64(hop / fs), 't_start_ns': ts, 't_end_ns': te,
            'shafts': np.array(shafts), 'shaft_speed_rad_s': speed, 'fault_parameters': np.array(params),
            'severity': severity, 'active_fraction': active, 'fault_kind': np.array(kind),
            'fault_location': np.array(location)}


def parquet_available():
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def write_windows(windows, out_path):
    """Write ``bag_windows`` output to ``out_path``: .npz (numpy) or .parquet (pyarrow, one row per window).
    Written under a temporary name and renamed: OutputError (one line) when the path cannot be written."""
    if not out_path.endswith(('.npz', '.parquet')):
        raise ExportError(f'--out {out_path}: must end in .npz or .parquet')
    with output_file(out_path) as tmp:
        if out_path.endswith('.npz'):
            with open(tmp, 'wb') as f:          # a file object: numpy would append .npz to the name
                np.savez_compressed(f, **windows)
        else:
            _write_parquet(windows, tmp)


def _write_parquet(windows, out_path):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ExportError(f'--out {out_path}: Parquet needs pyarrow (pip install loco_vib[parquet])') from None
    accel = windows['accel']
    n_win, _, n, _ = accel.shape
    cols = {'window': np.arange(n_win), 't_start_ns': windows['t_start_ns'], 't_end_ns': windows['t_end_ns'],
            'fault_kind': windows['fault_kind'].tolist(), 'fault_location': windows['fault_location'].tolist()}
    for j, shaft in enumerate(windows['shafts']):
        cols[f'speed.{shaft}_rad_s'] = windows['shaft_speed_rad_s'][:, j]
    for j, param in enumerate(windows['fault_parameters']):
        cols[str(param)] = windows['severity'][:, j]
        cols[f'active_fraction.{param}'] = windows['active_fraction'][:, j]
    for i, point in enumerate(windows['points']):
        for a, axis in enumerate(('ax', 'ay', 'az')):
            flat = pa.array(np.ascontiguousarray(accel[:, i, :, a]).ravel(), type=pa.float32())
            cols[f'accel.{point}.{axis}'] = pa.FixedSizeListArray.from_arrays(flat, n)
    meta = {'sample_rate_hz': str(float(windows['sample_rate_hz'])), 'window_s': str(float(windows['window_s'])),
            'hop_s': str(float(windows['hop_s'])), 'accel_unit': 'm/s^2', 'speed_unit': 'rad/s'}
    table = pa.table(cols).replace_schema_metadata(meta)
    pq.write_table(table, out_path)
