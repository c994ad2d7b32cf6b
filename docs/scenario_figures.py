"""README figures of the shipped scenarios, from bags written by `loco-vib simulate --scenario`.

    python docs/scenario_figures.py ACCELERATION_RUN_BAG OUTER_RACE_SPALL_GROWTH_BAG HEALTHY_TWIN_BAG [OUT_DIR]

- scenario_acceleration_run_spectrogram.png: scipy.signal.spectrogram of the left axle box's vertical
  acceleration over the whole run, with the gear-mesh orders z1·n/60 (1x-3x) from the bag's JointState.
- scenario_spall_growth_verdicts.png: the reference monitor (`loco-vib score --reference --healthy
  TWIN`'s core: demod_band=resonance, the bands' baseline from the healthy twin) over the growth run:
  the left box's per-band states per window, under the ground-truth depth read from the bag's faults
  status and the motor speed; it prints each band's warn and alarm windows.
Reads the bags with rosbags (the ecosystem's reader), not loco_vib's own.
"""
import sys
from pathlib import Path

import matplotlib
import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from scipy import signal

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

TS = get_typestore(Stores.ROS2_JAZZY)
DEPTH = 'fault.bearing_left.outer_race_depth_mm'


def read_bag(path, point='bearing_left'):
    """(t, vertical accel) at 20 kHz, (t, motor rpm) per block, [(t, {key: value}) of the faults status]."""
    acc, speed, truth = [], [], []
    with Reader(path) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic not in (f'/loco_vib/accel/{point}', '/loco_vib/shaft_speeds', '/diagnostics'):
                continue
            m = TS.deserialize_cdr(raw, conn.msgtype)
            t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            if conn.topic == '/diagnostics':
                for s in m.status:
                    if s.name.endswith(': faults'):
                        truth.append((t, {kv.key: kv.value for kv in s.values}))
            elif conn.topic == '/loco_vib/shaft_speeds':
                speed.append((t, m.velocity[0] * 30 / np.pi))
            else:
                acc.append(np.frombuffer(m.data.tobytes(), dtype='<f4').reshape(-1, 4)[:, 3])
    return np.concatenate(acc), np.array(speed), truth


def spectrogram(bag, out, z1=14, fs=20000.0):
    a, speed, _ = read_bag(bag)
    f, t, sxx = signal.spectrogram(a, fs=fs, nperseg=8192, noverlap=4096, scaling='spectrum')
    fig, ax = plt.subplots(figsize=(10, 5), layout='constrained')
    db = 10 * np.log10(np.maximum(sxx, 1e-12))
    m = ax.pcolormesh(t, f, db, shading='auto', cmap='viridis', vmin=np.percentile(db, 20), vmax=db.max())
    fig.colorbar(m, ax=ax, label='power (dB re 1 (m/s²)²)')
    for h in (1, 2, 3):
        ax.plot(speed[:, 0] - speed[0, 0], h * z1 * speed[:, 1] / 60, 'w:', lw=0.8)
    ax.set_ylim(0, 3500)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('frequency (Hz)')
    ax.set_title('acceleration_run: left axle box, vertical; gear-mesh orders 1x-3x dotted (from JointState)')
    fig.savefig(out, dpi=110)


def reference_summaries(bag, healthy, point):
    """The reference monitor's window summaries at ``point`` (as `loco-vib score --reference --healthy`):
    demod_band=resonance, the bands judged against a baseline learnt from the healthy twin bag."""
    from loco_vib.monitor import analyze_bag
    from loco_vib.score.reference import baseline_from_bag, reference_settings
    settings = reference_settings()
    baselines = baseline_from_bag(str(healthy), settings)
    res = analyze_bag(str(bag), points={point}, settings=settings, baselines=baselines)[point]
    return res['summaries'], res['t_ref_ns'] * 1e-9


def describe(rows, tw, truth_t, depth):
    """Per band: windows in warn and alarm, and from when the band stays at alarm to the end (the
    figures the README quotes)."""
    from loco_vib.monitor import BAND_NAMES
    for b in BAND_NAMES:
        st = [s['bands'][b]['state'] for s in rows]
        warn, alarm = st.count('warn'), st.count('alarm')
        if not (warn or alarm):
            continue
        k = len(st)
        while k > 0 and st[k - 1] == 'alarm':
            k -= 1
        held = f'alarm from {tw[k]:.1f} s to the end (depth {np.interp(tw[k], truth_t, depth):.4f} mm)' \
            if k < len(st) else 'not at alarm at the end'
        print(f'{b}: {warn} warn, {alarm} alarm windows of {len(st)}; {held}')


def verdicts(bag, out, point='bearing_left', healthy=None):
    from loco_vib.monitor import BAND_NAMES
    _, speed, truth = read_bag(bag, point)
    summaries, t_ref = reference_summaries(bag, healthy, point)
    rows = [s for s in summaries if s['evaluated']]
    t0 = speed[0, 0]
    tw = np.array([s['t_s'] for s in rows]) + (t_ref - t0)     # window ends, s from the first block
    code = {'ok': 0, 'warn': 1, 'alarm': 2}
    bands = [b for b in BAND_NAMES if any(s['bands'][b]['evaluated'] for s in rows)]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, layout='constrained',
                                   gridspec_kw={'height_ratios': [1, 2]})
    td = np.array([t for t, _ in truth]) - t0
    ax1.plot(td, [float(v.get(DEPTH, 0)) for _, v in truth], 'k-', label='outer-race depth (faults status)')
    ax1.set_ylabel('spall depth (mm)')
    ax1b = ax1.twinx()
    ax1b.plot(speed[:, 0] - t0, speed[:, 1], color='tab:gray', lw=0.8, label='motor speed')
    ax1b.set_ylabel('motor speed (rpm)', color='tab:gray')
    ax1.legend(loc='upper left')
    describe(rows, tw, td, np.array([float(v.get(DEPTH, 0)) for _, v in truth]))
    colors = np.array(['#4caf50', '#ffb300', '#e53935'])
    for i, b in enumerate(bands):
        st = np.array([code[s['bands'][b]['state']] if s['bands'][b]['evaluated'] else -1 for s in rows])
        ok = st >= 0
        ax2.scatter(tw[ok], np.full(ok.sum(), i), c=colors[st[ok]], s=6, marker='s')
    ax2.set_yticks(range(len(bands)), bands)
    ax2.set_xlabel('time (s)')
    ax2.set_title(f'monitor verdict per window at {point} (green ok, amber warn, red alarm)')
    fig.savefig(out, dpi=110)


if __name__ == '__main__':
    acc_bag, spall_bag, healthy_bag = sys.argv[1], sys.argv[2], sys.argv[3]
    out = Path(sys.argv[4] if len(sys.argv) > 4 else 'docs/img')
    spectrogram(acc_bag, out / 'scenario_acceleration_run_spectrogram.png')
    verdicts(spall_bag, out / 'scenario_spall_growth_verdicts.png', healthy=healthy_bag)
