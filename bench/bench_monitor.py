"""Condition monitor: detection probability versus SNR per fault type at the set false-alarm
probability, measured false alarms on healthy windows, and CPU cost of the streaming pipeline.

Detection: independent synthetic signals (loco_vib.monitor.synthetic), motor 3200 rpm, 20 kHz,
1 s windows (non-overlapping, so the per-window decisions are independent), P_fa = 1e-3 per band
and window. SNR = fault power / white-noise power over the full band (0–10 kHz) on the analysed
axis; the gear mesh background (2.0/0.8/0.4 m/s²) comes on top. P_d is the fraction of windows in
which the fault's band is `detected` (single window, before persistence).
Baseline, same data and P_fa: the one-day pipeline — envelope spectrum of a fixed 500–5000 Hz
band, no order tracking, no removal of the gear content, peak within ±5 % of the expected
frequency over the local median, its threshold set empirically on the healthy windows.

CPU: 4 points × 3 axes at 20 kHz in 1000-sample blocks, window 1 s, update period 0.5 s (the node's
defaults), with spectra for publishing; % of one core = CPU time / data time. Baseline: one rfft of
each axis' window per update (the irreducible spectrum cost).
Run: python -m bench.bench_monitor
"""
import math
import time

import numpy as np
from scipy import fft as sfft

from loco_vib.monitor import CatalogueInputs, MonitorSettings, PointMonitor
from loco_vib.monitor.synthetic import Fault, synthesize

FS = 20000.0
RPM = 3200.0
PFA = 1e-3
SNRS_DB = (-20.0, -17.5, -15.0, -12.5, -10.0, -7.5, -5.0)
# the gear and wheel tests look at lines, not at envelopes: they reach further down
SNRS_LINES_DB = (-35.0, -32.5, -30.0, -27.5, -25.0, -22.5, -20.0)
FAULTS = (('outer_race', 0.3), ('inner_race', 0.3), ('roller', 0.3), ('gear_crack', 0.2), ('wheel_flat', 0.3))
WINDOWS_PER_POINT = 20
HEALTHY_WINDOWS = 600
CPU_SECONDS = 20.0
CPU_BUDGET_PCT = 10.0


def _windows(sig, n_windows, pfa=PFA, collect=None):
    """Per-window reports of a non-overlapping stream (update period = window)."""
    mon = PointMonitor(CatalogueInputs(), FS, settings=MonitorSettings(false_alarm_probability=pfa,
                                                                       update_period_s=1.0))
    out = []
    for t0, blk, sp in sig.blocks(5000):
        mon.push(t0, blk, sp)
        if mon.ready:
            r = mon.update(want_spectra=False)
            out.append(r)
            if collect is not None:
                n = int(FS)
                collect.append(np.array(sig.accel[int(round((r.t_s - sig.t[0]) * FS)) - n + 1:
                                                  int(round((r.t_s - sig.t[0]) * FS)) + 1, 2]))
        if len(out) >= n_windows:
            break
    return out


def _naive_stat(x, f_expected):
    """Fixed 500–5000 Hz band, Hilbert envelope, envelope-spectrum peak within ±5 % over the median."""
    n = x.size
    X = sfft.rfft(x - x.mean())
    f = np.arange(X.size) * FS / n
    X[(f < 500) | (f > 5000)] = 0
    analytic = sfft.ifft(np.concatenate((X, np.zeros(n - X.size))) * 2, n)
    env = np.abs(analytic) ** 2
    E = np.abs(sfft.rfft(env - env.mean()))
    fe = np.arange(E.size) * FS / n
    win = (fe >= 0.95 * f_expected) & (fe <= 1.05 * f_expected)
    ref = (fe >= f_expected - 50) & (fe <= f_expected + 50)
    return float(E[win].max() / max(np.median(E[ref]), 1e-300))


def _snrs(kind):
    return SNRS_LINES_DB if kind in ('gear_crack', 'wheel_flat') else SNRS_DB


def detection_curves():
    inputs = CatalogueInputs()
    axle_hz = RPM / 60 * inputs.axle_per_motor
    b = inputs.bearing
    expected = {'outer_race': b.bpfo_order * axle_hz, 'inner_race': b.bpfi_order * axle_hz,
                'roller': 2 * b.bsf_order * axle_hz, 'gear_crack': RPM / 60 * 14, 'wheel_flat': axle_hz}
    # healthy windows: measured false alarms of ours, threshold of the naive baseline
    healthy_x = []
    healthy = _windows(synthesize(HEALTHY_WINDOWS + 1.0, FS, RPM, seed=900), HEALTHY_WINDOWS, collect=healthy_x)
    fa = {}
    for r in healthy:
        for name, band in r.bands.items():
            if band.evaluated:
                c = fa.setdefault(name, [0, 0])
                c[0] += band.detected
                c[1] += 1
    naive_thr = {}
    for kind, _ in FAULTS:
        stats_h = np.sort([_naive_stat(x, expected[kind]) for x in healthy_x])
        naive_thr[kind] = float(np.quantile(stats_h, 1 - PFA)) if stats_h.size else float('inf')
    rows = []
    for kind, severity in FAULTS:
        for snr in _snrs(kind):
            xs = []
            sig = synthesize(WINDOWS_PER_POINT + 1.0, FS, RPM, faults=[Fault(kind, severity, mean_slip=0.0)],
                             snr_db=snr, seed=int(1000 + 10 * snr) + len(kind))
            band = sig.truth['faults'][0]['band']
            reps = _windows(sig, WINDOWS_PER_POINT, collect=xs)
            pd = float(np.mean([r.bands[band].detected for r in reps]))
            if kind == 'gear_crack':
                pd_naive = float('nan')          # the envelope baseline has no gear test
            else:
                pd_naive = float(np.mean([_naive_stat(x, expected[kind]) > naive_thr[kind] for x in xs]))
            rows.append({'name': f'pd_{kind}', 'fault': kind, 'band': band, 'snr_db': snr, 'pd': pd,
                         'pd_baseline': pd_naive, 'windows': len(reps), 'pfa': PFA})
    fa_rows = [{'name': f'false_alarms_{n}', 'band': n, 'detections': d, 'windows': w, 'rate': d / w,
                'pfa': PFA} for n, (d, w) in fa.items()]
    return rows, fa_rows


def cpu_cost(seconds=CPU_SECONDS, points=4, axis_all=False):
    sig = synthesize(seconds + 1.0, FS, RPM, faults=[Fault('outer_race', 0.3)], snr_db=-10, seed=77)
    blocks = list(sig.blocks(1000))
    axes = (0, 1, 2) if axis_all else (2,)
    mons = [PointMonitor(CatalogueInputs(), FS, settings=MonitorSettings(axis=a), point=f'p{i}')
            for i in range(points) for a in axes]
    # warm-up (threshold caches, FFT plans) on the first 1.5 s, not timed
    warm = int(1.5 * FS / 1000)
    for t0, blk, sp in blocks[:warm]:
        for m in mons:
            m.push(t0, blk, sp)
            if m.ready:
                m.update()
    cpu0 = time.process_time()
    wall_max = 0.0
    updates = 0
    for t0, blk, sp in blocks[warm:]:
        for m in mons:
            m.push(t0, blk, sp)
            if m.ready:
                w0 = time.perf_counter()
                m.update()
                wall_max = max(wall_max, time.perf_counter() - w0)
                updates += 1
    cpu = time.process_time() - cpu0
    data_s = (len(blocks) - warm) * 1000 / FS
    # baseline: one rfft per axis window per update
    x = np.ascontiguousarray(sig.accel[:int(FS), :].T)
    n_fft = updates * (3 if not axis_all else 3) // len(axes)
    c0 = time.process_time()
    for _ in range(n_fft):
        sfft.rfft(x[_ % 3])
    base = time.process_time() - c0
    return {'name': 'cpu_all_axes' if axis_all else 'cpu_vertical_axis', 'points': points,
            'axes_analysed': len(axes), 'sample_rate_hz': FS, 'window_s': 1.0, 'update_period_s': 0.5,
            'cpu_s': cpu, 'data_s': data_s, 'core_pct': 100.0 * cpu / data_s, 'budget_pct': CPU_BUDGET_PCT,
            'updates': updates, 'ms_per_update': 1e3 * cpu / max(updates, 1), 'max_update_wall_s': wall_max,
            'baseline': 'one rfft per axis window per update', 'baseline_cpu_s': base,
            'ratio_vs_baseline': cpu / base if base > 0 else None}


def run():
    results = []
    t0 = time.time()
    cpu_v = cpu_cost()
    cpu_a = cpu_cost(axis_all=True)
    results += [cpu_v, cpu_a]
    for r in (cpu_v, cpu_a):
        print(f"{r['name']:<18} {r['points']} points x 3 axes at {r['sample_rate_hz'] / 1e3:.0f} kHz, "
              f"{r['axes_analysed']} axis/axes analysed per point: {r['core_pct']:5.2f} % of one core "
              f"(budget {r['budget_pct']:.0f} %), {r['ms_per_update']:.2f} ms/update, slowest update "
              f"{r['max_update_wall_s'] * 1e3:.1f} ms (update period 500 ms); "
              f"{r['ratio_vs_baseline']:.1f}x the cost of {r['baseline']}")
    rows, fa_rows = detection_curves()
    results += rows + fa_rows
    print(f'\nDetection probability per 1 s window at P_fa = {PFA:g} per band and window, motor {RPM:.0f} rpm '
          f'({WINDOWS_PER_POINT} windows per point); in brackets the one-day baseline at the same P_fa')
    for kind, _ in FAULTS:
        if kind in ('outer_race', 'gear_crack'):
            print('SNR dB       ' + ''.join(f'{s:>12.1f}' for s in _snrs(kind)))
        cells = []
        for s in _snrs(kind):
            r = next(x for x in rows if x['fault'] == kind and x['snr_db'] == s)
            base = '  -  ' if math.isnan(r['pd_baseline']) else f"{r['pd_baseline']:.2f}"
            cells.append(f"{r['pd']:5.2f}({base})")
        print(f'{kind:<13}' + ''.join(f'{c:>12}' for c in cells))
    print(f'\nFalse alarms on {HEALTHY_WINDOWS} healthy windows at P_fa = {PFA:g} (expected {HEALTHY_WINDOWS * PFA:.1f} '
          'per band; the calibration at P_fa = 0.05 is in test_monitor_pipeline):')
    print('  ' + ', '.join(f"{r['band']} {r['detections']}" for r in fa_rows
                           if r['band'] not in ('gear_mesh', 'gear_mesh_2x', 'gear_mesh_3x')))
    print(f'(bench time {time.time() - t0:.0f} s)')
    return results


if __name__ == '__main__':
    run()
