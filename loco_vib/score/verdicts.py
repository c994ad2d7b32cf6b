"""A pipeline's verdicts over time, read off /diagnostics statuses through a PipelineMapping.

The statuses come from the truth bag itself (a live recording holds both) or from a separate bag
recorded while the truth bag was replayed into the pipeline. Such a bag is put on the truth's data
time by the replayed messages it also holds: the acceleration blocks (by their stamps) and the
simulator's faults statuses (by their header stamps). A bag with neither is taken to share the
truth bag's clock, and the alignment says so.
"""
from dataclasses import dataclass, field

from loco_vib.bag import open_bag
from loco_vib.topics import cdr
from loco_vib.score.truth import ACCEL_TYPE, DIAGNOSTICS_TYPE, FAULTS_STATUS_SUFFIX, LogClock


class VerdictError(ValueError):
    """No verdicts to score (no status the mapping names); the message lists what the bag holds."""


@dataclass
class Timeline:
    """A pipeline's state for one point and fault kind: state[i] holds from times_s[i] (s of data time)
    until times_s[i + 1]; before times_s[0] the pipeline has said nothing."""
    times_s: list = field(default_factory=list)
    states: list = field(default_factory=list)

    def append(self, t_s, state):
        self.times_s.append(t_s)
        self.states.append(state)


@dataclass
class Verdicts:
    """timelines: {point: {kind: Timeline}}; alignment: how the source was put on the truth's clock."""
    source: str
    timelines: dict
    alignment: str
    statuses: int = 0


def timelines_from_statuses(items, mapping):
    """{point: {kind: Timeline}} from (t_s, status dict) items (any order) and a PipelineMapping."""
    out = {}
    count = 0
    for t_s, st in sorted(items, key=lambda it: it[0]):
        point = mapping.point_of(st.get('name', ''))
        if point is None:
            continue
        count += 1
        lines = out.setdefault(point, {kind: Timeline() for kind in mapping.faults})
        for kind, state in mapping.states(st).items():
            if state is not None:
                lines[kind].append(t_s, state)
    return out, count


LOOP_STEP_BACK_NS = 500_000_000    # a replayed stamp this far below an earlier one: the replay started again


def _one_pass(path, pairs_log, pairs_stamp, origin_ns):
    """VerdictError when the replayed truth goes back in data time (``replay --loop``): every pass would be
    laid onto the one run, their verdicts interleaved. A few ms of reordering (best-effort blocks against
    reliable statuses) is not a pass."""
    order = sorted(range(len(pairs_log)), key=pairs_log.__getitem__)
    latest = None
    for i in order:
        if latest is not None and pairs_stamp[i] < latest - LOOP_STEP_BACK_NS:
            raise VerdictError(f'{path}: the replayed truth goes back from {(latest - origin_ns) * 1e-9:.2f} s to '
                               f'{(pairs_stamp[i] - origin_ns) * 1e-9:.2f} s of data time (a looped replay?); '
                               'record one pass of the truth bag per verdicts bag')
        latest = pairs_stamp[i] if latest is None else max(latest, pairs_stamp[i])


def unread_kinds(timelines, mapping, kinds, statuses):
    """A warning per injected fault kind that the mapping names but no status of the pipeline answered
    (its key, or its only_if key, in none of them: a misspelt key reads as 'not read', and says so)."""
    keys = sorted({k for st in statuses if mapping.point_of(st.get('name', '')) is not None
                   for k in st.get('values', {})})
    out = []
    for kind in sorted(kinds & set(mapping.faults)):
        if not any(lines[kind].times_s for lines in timelines.values()):
            fk = mapping.faults[kind]
            key = fk.key if fk.listed_in is None else f'{fk.key} (only_if {fk.listed_in})'
            shown = _first_few(keys, 12, str)
            out.append(f'faults.{kind}.key: no status named {mapping.status_name!r} holds {key}, so the '
                       f'{kind} fault is not read (keys seen: {shown})')
    return out


def _first_few(items, n, show=repr):
    """The first ``n`` of the sorted ``items`` for a message, ' ...' when there are more; 'none' if empty."""
    items = sorted(items)
    return ', '.join(show(v) for v in items[:n]) + (' ...' if len(items) > n else '') if items else 'none'


def read_verdicts(path, mapping, truth, warn=None):
    """Verdicts of the pipeline named by ``mapping`` in the bag at ``path``, on the data time of ``truth``.

    Raises VerdictError when no status matches the mapping, BagError for an unreadable bag."""
    same_bag = str(path) == str(truth.path)
    items, names = [], set()
    pairs_log, pairs_stamp = [], []        # this bag's log time -> truth data stamp (ns)
    with open_bag(path, warn=warn) as bag:
        diag = [n for n, t in bag.topics.items() if t.msg_type == DIAGNOSTICS_TYPE]
        # the first of the truth's clock topics (true stamps: no time_offset fault) that this bag holds
        accel = [n for n in truth.clock_topics if n in bag.topics and bag.topics[n].msg_type == ACCEL_TYPE]
        for topic, _type, log_ns, raw in bag.messages(topics=diag + ([] if same_bag else accel[:1])):
            if topic not in diag:
                try:
                    pairs_log.append(log_ns)
                    pairs_stamp.append(cdr.decode_header(raw)[0] + truth.block_ns)
                except ValueError:
                    pairs_log.pop()
                continue
            try:
                stamp_ns, sts = cdr.decode_diagnostic_array(raw)
            except ValueError:
                continue
            for st in sts:
                names.add(st['name'])
                if mapping.point_of(st['name']) is not None:
                    items.append((log_ns, st))
                elif not same_bag and st['name'].endswith(FAULTS_STATUS_SUFFIX) and stamp_ns in truth.status_log_ns:
                    pairs_log.append(log_ns)
                    pairs_stamp.append(truth.origin_ns + int(round(
                        truth.clock.data_s(truth.status_log_ns[stamp_ns]) * 1e9)))
    if same_bag:
        clock, alignment = truth.clock, 'the truth bag itself'
    elif pairs_log:
        _one_pass(path, pairs_log, pairs_stamp, truth.origin_ns)
        clock = LogClock(pairs_log, pairs_stamp, truth.origin_ns)
        alignment = f'{len(pairs_log)} replayed messages of the truth bag'
    else:
        clock, alignment = truth.clock, 'none found: assumed the clock of the truth bag'
    # a status published before the truth's data starts says nothing about the run (a monitor waiting
    # for its first block reports a stale channel); the ones after it ends fall outside every span
    timed = [(clock.data_s(log), st) for log, st in items]
    timelines, count = timelines_from_statuses([(t, st) for t, st in timed if t >= truth.start_s - 1e-6], mapping)
    if not count:
        raise VerdictError(f'{path}: no status named {mapping.status_name!r} '
                           f'(statuses seen: {_first_few(names - {""}, 6)})')
    if warn is not None and truth.points and not set(timelines) & set(truth.points):
        warn(f'no point of {mapping.status_name!r} is a measurement point of the truth ({", ".join(truth.points)}; '
             f'the statuses name {", ".join(sorted(timelines)[:6])}): no detection is at its fault\'s point')
    if warn is not None:
        for text in unread_kinds(timelines, mapping, {e.kind for e in truth.episodes}, [st for _, st in timed]):
            warn(text)
    return Verdicts(source=str(path), timelines=timelines, alignment=alignment, statuses=count)
