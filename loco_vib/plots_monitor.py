"""Matplotlib (Agg) figures of the condition monitor: spectrum, envelope spectrum and spectrogram
of a measurement point, with the monitored bands marked. Figures are built on
matplotlib.figure.Figure directly (no pyplot state)."""
import numpy as np

from loco_vib.monitor.bands import band_specs

_STATE_COLOUR = {'ok': '0.55', 'warn': 'tab:orange', 'alarm': 'tab:red'}


from loco_vib.plots import _figure, save_figure  # noqa: F401 - one figure/PNG path for every plot


def _common_grid(reports, fkey, vkey, fmax=None):
    rows = [(getattr(r, fkey), getattr(r, vkey)) for r in reports if getattr(r, vkey) is not None]
    rows = [(f, v) for f, v in rows if f is not None and f.size > 1]
    if not rows:
        return None, None
    top = min(f[-1] for f, _ in rows) if fmax is None else fmax
    grid = np.linspace(0, top, 2000)
    vals = np.array([np.interp(grid, f, v) for f, v in rows])
    return grid, vals


def spectrum_figure(point, reports, inputs, fmax_hz=None, title=None):
    """Power-averaged amplitude spectrum over the windows; mesh harmonics and the resonance band marked."""
    grid, vals = _common_grid(reports, 'spectrum_hz', 'spectrum', fmax_hz)
    fig = _figure(figsize=(10, 4.8), layout='constrained')
    ax = fig.add_subplot()
    if grid is None:
        ax.text(0.5, 0.5, 'no spectra', transform=ax.transAxes, ha='center')
        return fig
    amp = np.sqrt(np.mean(vals ** 2, axis=0))
    ax.semilogy(grid, amp, lw=0.8, color='C0')
    last = reports[-1]
    for name in ('gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x'):
        b = last.bands[name]
        if np.isfinite(b.freq_hz) and b.freq_hz < grid[-1]:
            ax.axvline(b.freq_hz, color=_STATE_COLOUR[b.state], ls='--', lw=1)
            ax.text(b.freq_hz, ax.get_ylim()[1], f' {name}', rotation=90, va='top', fontsize=8)
    fr, bw = inputs.bearing_resonance_hz, inputs.resonance_bandwidth_hz
    ax.axvspan(fr - bw / 2, fr + bw / 2, color=_STATE_COLOUR[last.bands['bearing_resonance'].state], alpha=0.12,
               label='bearing resonance band')
    if last.demod_band_hz:
        ax.axvspan(*last.demod_band_hz, color='tab:green', alpha=0.08, label='demodulation band (last window)')
    ax.set_xlim(0, grid[-1])
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel('amplitude (m/s²)')
    ax.legend(loc='upper right', fontsize=8)
    ax.set_title(title or f'{point}: spectrum, {len(reports)} windows, {np.median([r.speed_rpm for r in reports]):.0f} rpm')
    return fig


def envelope_figure(point, reports, inputs, title=None):
    """Averaged squared-envelope spectrum; bearing fault frequencies (3 harmonics) and the wheel rate marked."""
    grid, vals = _common_grid(reports, 'envelope_hz', 'envelope')
    fig = _figure(figsize=(10, 4.8), layout='constrained')
    ax = fig.add_subplot()
    if grid is None:
        ax.text(0.5, 0.5, 'no envelope spectra', transform=ax.transAxes, ha='center')
        return fig
    ax.plot(grid, np.mean(vals, axis=0), lw=0.8, color='C0')
    last = reports[-1]
    specs = band_specs(inputs)
    styles = {'bearing_outer_race': 'C1', 'bearing_inner_race': 'C2', 'bearing_roller': 'C3', 'bearing_cage': 'C4',
              'wheel_flat': 'C5'}
    for name, colour in styles.items():
        b = last.bands[name]
        f0 = specs[name].order * last.axle_hz
        lw = 2.0 if b.state != 'ok' else 0.8
        for h in (1, 2, 3):
            if h * f0 < grid[-1]:
                ax.axvline(h * f0, color=colour, ls='--' if b.state == 'ok' else '-', lw=lw, alpha=0.8,
                           label=f'{name} ({b.state})' if h == 1 else None)
    ax.set_xlim(0, grid[-1])
    ax.set_xlabel('cyclic frequency α (Hz)')
    ax.set_ylabel('squared envelope ((m/s²)²)')
    ax.legend(loc='upper right', fontsize=8)
    band = f'{last.demod_band_hz[0]:.0f}–{last.demod_band_hz[1]:.0f} Hz' if last.demod_band_hz else ''
    ax.set_title(title or f'{point}: squared-envelope spectrum, demodulation band {band}')
    return fig


def spectrogram_figure(point, reports, fmax_hz=None, title=None):
    """Window spectra versus time (dB), with the mesh-harmonic tracks from the measured speed."""
    rows = [r for r in reports if r.spectrum is not None]
    fig = _figure(figsize=(10, 5), layout='constrained')
    ax = fig.add_subplot()
    if not rows:
        ax.text(0.5, 0.5, 'no spectra', transform=ax.transAxes, ha='center')
        return fig
    top = fmax_hz or min(r.spectrum_hz[-1] for r in rows)
    grid = np.linspace(0, top, 1000)
    img = np.array([np.interp(grid, r.spectrum_hz, r.spectrum) for r in rows])
    t = np.array([r.t_s for r in rows])
    t = t - t[0]
    db = 20 * np.log10(np.maximum(img, 1e-9))
    extent = (t[0], t[-1] if t[-1] > t[0] else t[0] + 1, 0, top)
    m = ax.imshow(db.T, origin='lower', aspect='auto', extent=extent, cmap='viridis',
                  vmin=np.percentile(db, 5), vmax=db.max())
    fig.colorbar(m, ax=ax, label='amplitude (dB re 1 m/s²)')
    for name in ('gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x'):
        f = np.array([r.bands[name].freq_hz for r in rows])
        ax.plot(t, f, color='w', lw=0.6, ls=':')
    ax.set_ylim(0, top)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('frequency (Hz)')
    ax.set_title(title or f'{point}: spectrogram (1 window per update), mesh harmonics dotted')
    return fig
