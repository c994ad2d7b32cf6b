"""Score a pipeline's verdicts against the ground truth: detections and false alarms.

Detections, per measurement point and injected fault (one spall's impacts reach every point of the
axle, so a machine fault is scored on each point; ``at_location`` marks the point at the fault itself;
a sensor fault is in its own point's channel, and scored there alone):
the first time at or after the onset at which the pipeline's state for that fault kind is warn or
worse, and separately alarm; the delay from the onset; the true severity at that time. A pipeline
already warning at the onset detects with zero delay.

False alarms, per point and fault kind: over the time the pipeline has spoken for that point, the
running that is healthy *for that kind* (no machine fault of that kind injected anywhere, no sensor
fault of that kind on that point, so a warn on one band beside another band's fault, or a sensor
finding on a point beside the faulty sensor, counts against it); the number of entries into warn-or-worse
(``count``) and into alarm (``alarm_count``), both per hour of that healthy running, and the time
spent in a wrong state.
"""
import math

from loco_vib.score.mapping import STATE_RANK

WARN, ALARM = 1, 2


def state_at(line, t_s):
    """State of a Timeline at t_s, None before its first verdict."""
    state = None
    for t, s in zip(line.times_s, line.states):
        if t > t_s:
            break
        state = s
    return state


def first_at_least(line, rank, t0, t1):
    """First time in [t0, t1] at which the Timeline's state ranks >= rank (t0 if it already does), or None."""
    s0 = state_at(line, t0)
    if s0 is not None and STATE_RANK[s0] >= rank:
        return t0
    for t, s in zip(line.times_s, line.states):
        if t0 < t <= t1 and STATE_RANK[s] >= rank:
            return t
    return None


def _detection(ep, line, end_s, rank):
    t1 = end_s if ep.end_s is None else ep.end_s
    t = first_at_least(line, rank, ep.onset_s, t1)
    if t is None:
        return {'detected': False, 't_s': None, 'delay_s': None, 'severity_at_detection': None}
    sev = ep.severity_at(t)
    return {'detected': True, 't_s': t, 'delay_s': t - ep.onset_s,
            'severity_at_detection': None if math.isnan(sev) else sev}


def detection_rows(truth, verdicts):
    """One row per injected fault episode and point."""
    rows = []
    for ep in truth.episodes:
        for point, lines in sorted(verdicts.timelines.items()):
            if not ep.concerns(point):        # a sensor fault is scored on its own point only
                continue
            base = {'point': point, 'fault': ep.kind, 'location': ep.location, 'at_location': point == ep.location,
                    'parameter': ep.parameter, 'unit': ep.unit, 'onset_s': ep.onset_s, 'end_s': ep.end_s,
                    'severity_at_onset': ep.severity_at(ep.onset_s)}
            line = lines.get(ep.kind)
            if line is None or not line.times_s:      # not mapped, or no status of the point held its key: not read
                rows.append(dict(base, mapped=False, detected=None, delay_s=None,
                                 severity_at_detection=None, warn=None, alarm=None))
                continue
            warn, alarm = _detection(ep, line, truth.end_s, WARN), _detection(ep, line, truth.end_s, ALARM)
            rows.append(dict(base, mapped=True, detected=warn['detected'], delay_s=warn['delay_s'],
                             severity_at_detection=warn['severity_at_detection'], warn=warn, alarm=alarm))
    return rows


def _healthy(span, unhealthy):
    """The parts of the interval span=(t0, t1) outside every interval in unhealthy."""
    parts = [span]
    for u0, u1 in unhealthy:
        nxt = []
        for a, b in parts:
            if u1 <= a or u0 >= b:
                nxt.append((a, b))
                continue
            if a < u0:
                nxt.append((a, u0))
            if u1 < b:
                nxt.append((u1, b))
        parts = nxt
    return [(a, b) for a, b in parts if b > a]


def _pieces(line, healthy, end_s):
    """(start, end, rank) of the Timeline's steps cut to the healthy intervals, in time order."""
    out = []
    for i, (t, s) in enumerate(zip(line.times_s, line.states)):
        t_next = line.times_s[i + 1] if i + 1 < len(line.times_s) else end_s
        for a, b in healthy:
            lo, hi = max(t, a), min(t_next, b)
            if hi > lo:
                out.append((lo, hi, STATE_RANK[s]))
    return sorted(out)


def _entries(pieces, rank):
    """How many times the state enters rank-or-worse (a gap in healthy time ends an episode)."""
    count, prev_end, prev_bad = 0, None, False
    for a, b, r in pieces:
        bad = r >= rank
        if bad and not (prev_bad and prev_end is not None and abs(a - prev_end) < 1e-9):
            count += 1
        prev_end, prev_bad = b, bad
    return count


def false_alarm_rows(truth, verdicts):
    """One row per point and mapped fault kind."""
    rows = []
    for point, lines in sorted(verdicts.timelines.items()):
        for kind, line in lines.items():
            if not line.times_s:
                continue
            span = (max(line.times_s[0], truth.start_s), truth.end_s)
            healthy = _healthy(span, truth.unhealthy_intervals(kind, point)) if span[1] > span[0] else []
            pieces = _pieces(line, healthy, truth.end_s)
            healthy_s = sum(b - a for a, b in healthy)
            count, alarms = _entries(pieces, WARN), _entries(pieces, ALARM)
            hours = healthy_s / 3600.0
            rows.append({'point': point, 'fault': kind, 'healthy_s': healthy_s, 'count': count,
                         'per_hour': count / hours if hours > 0 else None, 'alarm_count': alarms,
                         'alarm_per_hour': alarms / hours if hours > 0 else None,
                         'wrong_state_s': sum(b - a for a, b, r in pieces if r >= WARN),
                         'alarm_state_s': sum(b - a for a, b, r in pieces if r >= ALARM)})
    return rows


def score(truth, verdicts, pipeline=''):
    """The score document: truth, detections, false_alarms (see the module docstring)."""
    return {
        'truth': {'bag': truth.path, 'origin_ns': truth.origin_ns, 'start_s': truth.start_s, 'end_s': truth.end_s,
                  'faults': [{'location': e.location, 'fault': e.kind, 'parameter': e.parameter, 'unit': e.unit,
                              'onset_s': e.onset_s, 'end_s': e.end_s,
                              'severity': [[t, v] for t, v in zip(e.times_s, e.severities)]}
                             for e in truth.episodes]},
        'verdicts': {'source': verdicts.source, 'pipeline': pipeline, 'alignment': verdicts.alignment,
                     'statuses': verdicts.statuses, 'points': sorted(verdicts.timelines)},
        'detections': detection_rows(truth, verdicts),
        'false_alarms': false_alarm_rows(truth, verdicts),
    }


# -- the table -----------------------------------------------------------------------------------

def _t(v, fmt='{:.2f}'):
    return '-' if v is None else fmt.format(v)


def _when(d):
    if d is None:
        return 'not read'
    if not d['detected']:
        return 'missed'
    return f'{d["t_s"]:.2f} (+{d["delay_s"]:.2f})'


def format_table(doc):
    tr, vd = doc['truth'], doc['verdicts']
    faults = ', '.join(f'{f["location"]} {f["fault"]} from {f["onset_s"]:.2f} s'
                       + (f' to {f["end_s"]:.2f} s' if f['end_s'] is not None else '') for f in tr['faults'])
    lines = [f'truth {tr["bag"]}: data {tr["start_s"]:.2f}-{tr["end_s"]:.2f} s; '
             + (f'faults: {faults}' if faults else 'no fault injected'),
             f'verdicts {vd["source"]} ({vd["pipeline"]}; {vd["statuses"]} statuses, aligned by {vd["alignment"]})']
    if doc['detections']:
        lines += ['', 'detections (times in s since the simulator start; * = the point at the fault)',
                  f'  {"point":<15} {"fault":<12} {"onset":>7}  {"warn (delay)":>15}  {"alarm (delay)":>15}  '
                  f'{"severity at warn":>17}  {"at alarm":>10}']
        for r in doc['detections']:
            unit = '' if r['unit'] == '1' else r['unit']      # a dimensionless severity (a gain, a loss fraction)
            sev = lambda d: '-' if not d or d['severity_at_detection'] is None else \
                f'{d["severity_at_detection"]:.4g} {unit}'.strip()  # noqa: E731
            name = r['point'] + ('*' if r['at_location'] else '')
            lines.append(f'  {name:<15} {r["fault"]:<12} {r["onset_s"]:7.2f}  {_when(r["warn"]):>15}  '
                         f'{_when(r["alarm"]):>15}  {sev(r["warn"]):>17}  {sev(r["alarm"]):>10}')
    lines += ['', 'false alarms (healthy = no fault of that kind injected)',
              f'  {"point":<15} {"fault":<12} {"healthy s":>9} {"warn+":>6} {"per h":>8} {"alarms":>6} {"per h":>8} '
              f'{"wrong-state s":>13}']
    for r in doc['false_alarms']:
        lines.append(f'  {r["point"]:<15} {r["fault"]:<12} {r["healthy_s"]:9.1f} {r["count"]:6d} '
                     f'{_t(r["per_hour"], "{:.0f}"):>8} {r["alarm_count"]:6d} {_t(r["alarm_per_hour"], "{:.0f}"):>8} '
                     f'{r["wrong_state_s"]:13.1f}')
    return '\n'.join(lines)
