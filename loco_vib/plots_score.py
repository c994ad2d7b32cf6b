"""Matplotlib (Agg) figure of a score: per point, the true severity of each injected fault against the
pipeline's state for that fault kind over time (no pyplot state)."""
from loco_vib.plots import _figure, save_figure  # noqa: F401 - one figure/PNG path for every plot
from loco_vib.score.mapping import STATE_RANK


def score_timeline_figure(truth, verdicts, title=None):
    """One row per point: the states (ok/warn/alarm, steps) of every fault kind that is injected or ever
    leaves ok, and on the right axis the true severity of the injected faults (dashed, same colour)."""
    points = sorted(verdicts.timelines)
    fig = _figure(figsize=(11, 1.9 + 1.9 * len(points)), layout='constrained')
    axes = fig.subplots(len(points), 1, sharex=True, squeeze=False)[:, 0]
    injected = {e.kind for e in truth.episodes}
    kinds = sorted({k for lines in verdicts.timelines.values() for k, ln in lines.items()
                    if k in injected or any(s != 'ok' for s in ln.states)})
    colours = {k: f'C{i % 10}' for i, k in enumerate(kinds)}
    for ax, point in zip(axes, points):
        sev_ax = None
        for i, kind in enumerate(kinds):
            line = verdicts.timelines[point].get(kind)
            if line is None or not line.times_s:
                continue
            y = [STATE_RANK[s] + 0.06 * (i - len(kinds) / 2) for s in line.states]
            ax.step(line.times_s + [truth.end_s], y + y[-1:], where='post', color=colours[kind], label=kind)
        for ep in truth.episodes:
            if not ep.times_s:
                continue
            if sev_ax is None:
                sev_ax = ax.twinx()
                sev_ax.set_ylabel('true severity')
            end = truth.end_s if ep.end_s is None else ep.end_s
            ts = [ep.onset_s] + ep.times_s + [end]
            vs = [0.0] + ep.severities + [ep.severity_at(end) if end >= ep.times_s[-1] else ep.severities[-1]]
            sev_ax.plot([truth.start_s] + ts, [0.0] + vs, '--', color=colours.get(ep.kind, 'k'),
                        label=f'{ep.location} {ep.kind} ({ep.unit})')
            sev_ax.set_ylim(bottom=0)
            ax.axvline(ep.onset_s, color='0.5', lw=0.8, ls=':')
        ax.set_yticks([0, 1, 2], ['ok', 'warn', 'alarm'])
        ax.set_ylim(-0.4, 2.4)
        ax.set_title(point, loc='left', fontsize=10)
        ax.grid(alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        if sev_ax is not None:
            h2, l2 = sev_ax.get_legend_handles_labels()
            handles, labels = handles + h2, labels + l2
        if handles:
            ax.legend(handles, labels, fontsize=7, loc='upper left', ncol=3)
    axes[-1].set_xlabel('time since the simulator start (s)')
    fig.suptitle(title or f'{verdicts.source}: pipeline state vs ground truth')
    return fig
