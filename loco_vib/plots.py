"""Matplotlib (Agg) figures of the analyses: Campbell diagram and FRF.

Figures are built on matplotlib.figure.Figure directly (no pyplot state), so they are safe in
threads and never need a display.
"""
import os

import numpy as np


def _figure(**kw):
    from matplotlib.figure import Figure
    return Figure(**kw)


def save_figure(fig, path, dpi=120):
    """Write a figure as PNG (or the format its suffix names, as matplotlib reads it) at ``path``;
    returns ``path``. OutputError (one line naming the path) when it cannot be written."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from loco_vib.outputs import OutputError, output_file
    FigureCanvasAgg(fig)
    fmt = os.path.splitext(path)[1][1:].lower() or 'png'
    try:
        with output_file(path) as tmp:      # the suffix of tmp is not the format: name it
            fig.savefig(tmp, dpi=dpi, format=fmt)
    except ValueError as exc:               # matplotlib: an unsupported format
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f'{path}: cannot write: {exc}') from None
    return path


_WHIRL_STYLE = {'forward': '-', 'backward': '--', 'none': ':', '': ':'}


def campbell_figure(cd, title='Campbell diagram'):
    """Tracked natural frequencies (Hz) vs motor speed (rad/s), 1x and mesh lines, crossings marked."""
    fig = _figure(figsize=(10.5, 6), layout='constrained')
    ax = fig.add_subplot()
    s = cd.speeds_rad_s
    fmax = 0.0
    for i, ln in enumerate(cd.lines):
        whirl = max(set(ln.whirl), key=ln.whirl.count) if ln.whirl else 'none'
        ax.plot(s, ln.frequencies_hz, _WHIRL_STYLE.get(whirl, '-'), lw=1.4, color=f'C{i % 10}',
                label=f'{i}: {ln.kind}' + (f' {whirl}' if whirl not in ('', 'none') else ''))
        if np.isfinite(ln.frequencies_hz).any():
            fmax = max(fmax, np.nanmax(ln.frequencies_hz))
    top = 1.1 * fmax if fmax > 0 else None
    for ex in cd.excitations:
        ax.plot(s, ex.frequencies_hz, color='k', lw=1.0, alpha=0.6)
        # label each excitation line where it leaves the plot or at its end
        end = len(s) - 1
        if top is not None and ex.frequencies_hz[-1] > top:
            end = int(np.argmax(ex.frequencies_hz > top))
        y = min(ex.frequencies_hz[end], 0.97 * top) if top is not None else ex.frequencies_hz[end]
        ax.annotate(ex.name, (s[end], y), fontsize=8, alpha=0.8, ha='right', va='top' if y < ex.frequencies_hz[end] else 'bottom')
    if cd.crossings:
        ax.plot([c.speed_rad_s for c in cd.crossings], [c.frequency_hz for c in cd.crossings], 'o', mfc='none',
                mec='r', ms=7, label='critical speeds')
    ax.set_xlim(s[0], s[-1])
    if top is not None:
        ax.set_ylim(0, top)
    ax.set_xlabel('motor speed Ω (rad/s)')
    ax.set_ylabel('natural frequency (Hz)')
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    return fig


def frf_figure(r, title=None):
    """Magnitude (log) and phase of an FrfResult, modal superposition and direct solve overlaid."""
    fig = _figure(figsize=(9, 6.5), layout='constrained')
    ax_m, ax_p = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    f = r.frequencies_hz
    ax_m.semilogy(f, np.abs(r.direct), 'k-', lw=1.6, label='direct solve')
    ax_m.semilogy(f, np.abs(r.modal), 'C1--', lw=1.2,
                  label='modal superposition (' + ('all modes' if r.modes is None else f'{r.modes} modes') + ')')
    ax_p.plot(f, np.degrees(np.angle(r.direct)), 'k-', lw=1.2)
    ax_p.plot(f, np.degrees(np.angle(r.modal)), 'C1--', lw=1.0)
    ax_m.set_ylabel(f'|H| ({r.units})')
    ax_p.set_ylabel('phase (deg)')
    ax_p.set_ylim(-180, 180)
    ax_p.set_yticks([-180, -90, 0, 90, 180])
    ax_p.set_xlabel('frequency (Hz)')
    ax_m.set_title(title or f'FRF {r.output_label} / {r.input_label} at Ω = {r.speed:g} rad/s')
    ax_m.legend(fontsize=8)
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3, which='both')
    return fig
