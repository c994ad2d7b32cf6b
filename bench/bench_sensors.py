"""The sensor check against injected sensor and data faults (issue 14).

One healthy record of the FE simulator (3200 rpm, default config, true accelerations) is taken once;
each trial runs it through the sensor chain of the shipped config (IEPE + DAQ, its own seed) with
one sensor fault switched on at ONSET_S on one point, and through the monitor of all four points
(one MonitorSession, as the node and `analyze` use it). Measured per fault, over TRIALS trials:
- detection probability: the expected finding (sensor_check.EXPECTED_FINDING) reported on the
  faulty point in some window ending after the onset, within the run; its delay (first such window
  end − onset), median;
- wrong-point rate: windows of the three healthy points that report any sensor fault after the onset;
- the mechanical bands' false-alarm rate on the faulty point while the fault is active (every band
  is healthy): windows with any band state warn|alarm, with the check disabled (before) and enabled
  (after; withheld bands keep their last trusted state);
and over every window of every point that ends before the onset: the check's false-alarm rate on
healthy data (monitor P_fa = 1e-3 per band and window, baseline/reference over the first 4 windows).
Also the chain's CPU per simulated second (4 points) against step_block's, in the same run.

Then the other way round: MECHANICAL faults switched on in the FE simulator at ONSET_S with every
sensor fine (MECH_TRIALS chain seeds each), all four points monitored: the windows lying wholly
after the onset in which the check reports gain, noise or any sensor finding, with the gain rule
before (broadband RMS against the reference, main at a7af5b4: ``_broadband_gain_check``) and after
(every judged octave band by one factor, ``SensorCheck``), in the same run on the same records.
The rules' own numbers beside it (``_rule_numbers``): the largest deviation of a judged band's ratio
from the bands' median (``common_band_factor``) over every healthy axis-window, and its smallest
value on each mechanical fault wherever the median moved beyond ±3 dB (what the ±gain_spread_db
limit has to separate); the axis-windows in which the noise rule's floor condition holds, with the
high band's kurtosis there, on the mechanical faults and on extra_noise (what noise_max_kurtosis
separates). These use windows every 0.05 s: the monitor's 0.5 s grid is one alignment of many.
The spikes rule likewise, before (isolated single-sample outliers of the second difference, main at
397918e: ``_outlier_spike_count``) and after (one displaced sample, ``spike_count``): the
mechanical rows' "before" pass uses it, the spike_rate_hz fault is run with it too, and
``_spike_shares`` gives what the rule separates: the neighbours' share of −r at each sample the
old rule flags, on the mechanical faults (true FE signal and through the chain) and on the spikes.
The spikes rule's local σ (n26) likewise: spike_rate_hz and extra_noise_m_s2 also with the rule of
3f32eda (the pattern against the window's σ alone, ``_window_sigma_spike_rule``), and
``_pattern_local_ratios``: |r| over the local σ at every sample in the pattern against the window σ
(the noise's onset and the chain's spikes), what the local condition separates.
Then the same away from that point (``run_operating_points``, ``python -m bench.bench_sensors
operating``): OPERATING_POINTS (other speeds, a lower and a higher torque, two speed ramps; each
its own FE record, OP_TRIALS chain seeds) with the FAULTS and OP_MECHANICAL: per point the healthy
windows with a sensor finding, each sensor fault's detection and delay, the mechanical faults'
windows with a sensor finding, and which speed bins the sensor reference was learnt in against
the bins judged after the onset (the reference is keyed on 5 % motor-speed bins and looked up in
the window's bin or a neighbour; a bin without one is not judged for gain, and for noise only across
points; polarity is not keyed on speed since n36, see bench_polarity).
The drive-cycle round (n29): ``_vouched_learning_check`` is the per-bin learning that was tried
(each bin learns its own reference from windows a learnt bin nearby vouches for) and kept out of the
monitor: it failed its measurements (docs/sensor_check.md). Its numbers: ``TRIED_RULES`` against the monitor as it
is on the ramps (``run_operating_points(rules=TRIED_RULES)``), on recorded drive cycles
(``run_drive_cycle``: ``loco-vib simulate --scenario config/scenarios/acceleration_run.yaml`` bags
through ``analyze_bag``, the path of ``loco-vib analyze``), and how the judged quantities change
from one speed bin to the next on healthy ramps (``_bin_step_numbers``, ``_bin_step_table``).
The cross-point round (n31, ``cross``): the gain judged across one axle's points (each point's
octave-band levels against the other points', ``cross_point_ratios``) measured on FE records
(``run_cross_point_records``) and drive-cycle bags (``run_cross_point_drive_cycle``, with the rule
that was tried, ``_cross_point_tried``, kept out of the monitor: the ratios move with speed as the
transfer functions do), and the noise judged across points that went into the monitor
(``sensor_check.cross_point_noise``), before and after on the operating axis (``cross-noise``,
``run_cross_noise_operating``).
The transmissibility round (n35, ``transfer``, ``transfer-drive``): the gain judged across points by
frequency where no bin has a reference (``transfer_check.TransferGainCheck``, in the monitor), before
(``_without_transfer_gain``: the monitor of e2ad42c) and after on the ramps (``run_transfer_gain_operating``)
and on acceleration_run bags (``run_transfer_gain_drive_cycle``), with the rule's own quantities on
the healthy runs (``_shift_summary``).
Run: python -m bench.bench_sensors [operating | drive BAG [BAG …] | cross [BAG[@ONSET_S] …] | cross-noise |
transfer | transfer-drive BAG[@ONSET_S] …]
"""
import time

import numpy as np

RECORD_S = 9.0
ONSET_S = 4.0
TRIALS = 6
FS = 20000.0
BLOCK = 1000
POINT = 'bearing_left'
FAULTS = [
    ('dropout', True), ('block_loss_probability', 0.05), ('stuck', True), ('spike_rate_hz', 10.0),
    ('gain', 0.5), ('gain', 2.0), ('bias_m_s2', 2.0), ('extra_noise_m_s2', 1.0), ('time_offset_ms', 1.0), ('sign_flip', True),
]
SEVERITY_TEXT = {'spike_rate_hz': '10 Hz of 200 m/s² spikes'}
# the demo's spall, a smaller one, an inner-race spall, the tooth_crack_growth and
# braking_wheel_flat scenarios' severities
MECHANICAL = [('fault.bearing_left.outer_race_depth_mm', 0.1), ('fault.bearing_left.outer_race_depth_mm', 0.02),
              ('fault.bearing_left.inner_race_depth_mm', 0.1), ('fault.gear.tooth_crack_loss', 0.5),
              ('fault.wheel_left.flat_length_mm', 50.0)]
MECH_TRIALS = 6
# (label, motor speed rpm at the start, torque N·m, ramp rpm/s from the start towards 4500 rpm, 0:
# constant speed); the first is the point every figure above is measured at. The ramps: the
# acceleration_run scenario's rate (4500 rpm over 75 s) at its traction torque, and the
# simulator's default speed_ramp_rpm_per_s (a set-point change through the parameter service).
DEFAULT_OP = ('3200 rpm, 2000 N·m', 3200.0, 2000.0, 0.0)
OPERATING_POINTS = [DEFAULT_OP, ('1600 rpm', 1600.0, 2000.0, 0.0), ('2400 rpm', 2400.0, 2000.0, 0.0),
                    ('4500 rpm', 4500.0, 2000.0, 0.0), ('3200 rpm, 500 N·m', 3200.0, 500.0, 0.0),
                    ('3200 rpm, 4500 N·m', 3200.0, 4500.0, 0.0),
                    ('ramp 2000 rpm + 60 rpm/s, 4500 N·m', 2000.0, 4500.0, 60.0),
                    ('ramp 1600 rpm + 500 rpm/s', 1600.0, 2000.0, 500.0)]
OP_MECHANICAL = [MECHANICAL[0], MECHANICAL[2], MECHANICAL[3], MECHANICAL[4]]
OP_TRIALS = 3


def _record(mechanical=None, op=DEFAULT_OP):
    """The FE record (cfg, simulator, blocks, its settings before ONSET_S) at operating point ``op``
    (OPERATING_POINTS); mechanical: (parameter, value) switched on at ONSET_S, or None (healthy)."""
    from loco_vib.config import default_config_path, load_config
    from loco_vib.sim.integrator import TransmissionSimulator, config_settings
    cfg = load_config(default_config_path())
    _, rpm, torque, ramp = op
    start = config_settings(cfg).updated(speed_rpm=rpm, torque_nm=torque)
    sim = TransmissionSimulator(cfg, sample_rate_hz=FS, seed=3, settings=start)
    if ramp:
        sim.apply_settings(start.updated(speed_rpm=4500.0, speed_ramp_rpm_per_s=ramp))
        sim.step_block(1)       # the ramp's set-point in force from the start (one sample, dropped)
    healthy = sim.settings
    blocks = []
    for k in range(int(RECORD_S * FS / BLOCK)):
        if mechanical and k == int(round(ONSET_S * FS / BLOCK)):
            sim.apply_settings(healthy.updated(**{mechanical[0]: mechanical[1]}))
        blocks.append(sim.step_block(BLOCK))
    return cfg, sim, blocks, healthy


def _step_cpu(sim):
    """step_block's CPU per simulated second (s/s)."""
    c0 = time.process_time()
    for _ in range(20):
        sim.step_block(BLOCK)
    return (time.process_time() - c0) / (20 * BLOCK / FS)


def _sensor_fault(healthy, kind, value):
    """The settings with sensor fault ``kind`` = value on POINT."""
    return healthy.updated(**{f'sensor.{POINT}.{kind}': value,
                              **({f'sensor.{POINT}.spike_amplitude_m_s2': 200.0} if kind == 'spike_rate_hz' else {})})


def _trial(cfg, sim, blocks, healthy, faulty, seed, check_enabled, points, sessions=None):
    """The monitor's rows {point: [(window end s, SensorStatus, any band not ok | None)]} of the
    record ``blocks`` through a sensor chain (seed) with the sensor settings ``healthy`` before
    ONSET_S and ``faulty`` from it on. sessions: a list the MonitorSession is appended to, or None."""
    from loco_vib.monitor import MonitorSettings, SensorCheckSettings
    from loco_vib.monitor.session import MonitorSession, catalogue_for
    from loco_vib.sim.sensors import SensorChain
    chain = SensorChain(sim.points, cfg.sensors, FS, seed)
    settings = MonitorSettings(baseline_windows=4, sensor=SensorCheckSettings(enabled=check_enabled))
    session = MonitorSession(settings, lambda p: catalogue_for('', p))
    t0_ns = 1_700_000_000_000_000_000
    rows = {p: [] for p in points}
    if sessions is not None:
        sessions.append(session)
    for k, blk in enumerate(blocks):
        t = k * BLOCK / FS
        m = chain.measure(blk, faulty if t >= ONSET_S - 1e-9 else healthy)
        stamp = t0_ns + int(round(t * 1e9))
        session.on_speed(stamp, ['motor_shaft', 'axle'], [blk.shaft_speed_rad_s['motor_shaft'][0],
                                                          blk.shaft_speed_rad_s['axle'][0]],
                         [blk.shaft_angle_rad['motor_shaft'][0], blk.shaft_angle_rad['axle'][0]])
        for p in points:
            if not m.published[p]:
                continue
            session.push(p, stamp + m.stamp_offset_ns[p], np.arange(BLOCK) / FS, m.accel[p])
            mon = session.monitors.get(p)
            if mon is None:
                continue
            while mon.ready:
                r = mon.update(want_spectra=False)
                if r is not None:
                    rows[p].append((r.t_s, r.sensor, any(b.state != 'ok' for b in r.bands.values())))
        # silence (dropout) and timing, judged at the block rate as analyze does on its grid
        if (k + 1) % 10 == 0:
            for p in points:
                st = session.sensor_status(p)
                if st is not None and not (rows[p] and abs(rows[p][-1][0] - (t + BLOCK / FS)) < 1e-6):
                    rows[p].append((t + BLOCK / FS - 1.0 / FS, st, None))
    return rows


def run():
    from loco_vib.sim.sensors import SensorChain
    cfg, sim, blocks, _ = _record()
    step_cpu = _step_cpu(sim)
    chain = SensorChain(sim.points, cfg.sensors, FS, 0)
    c0 = time.process_time()
    for blk in blocks:
        chain.measure(blk, sim.settings)
    chain_cpu = (time.process_time() - c0) / (len(blocks) * BLOCK / FS)
    print(f'   sensor chain (4 points, IEPE+DAQ): {100 * chain_cpu:.1f} % of one core per simulated second; '
          f'step_block {100 * step_cpu:.1f} % (ratio {chain_cpu / step_cpu:.2f})')
    results = {'chain_cpu_percent': 100 * chain_cpu, 'step_block_cpu_percent': 100 * step_cpu, 'faults': []}
    healthy_windows = healthy_flagged = 0
    for kind, value in FAULTS:
        row, n_healthy, n_flagged = _fault_row(cfg, sim, blocks, kind, value)
        healthy_windows += n_healthy
        healthy_flagged += n_flagged
        results['faults'].append(row)
    with _old_spike_rule():
        row, _, _ = _fault_row(cfg, sim, blocks, 'spike_rate_hz', 10.0, ' (spikes rule of 397918e)')
    results['spike_rate_hz_old_rule'] = row
    with _window_sigma_spike_rule():
        for kind, value in (('spike_rate_hz', 10.0), ('extra_noise_m_s2', 1.0)):
            row, _, _ = _fault_row(cfg, sim, blocks, kind, value, ' (spikes rule of 3f32eda: window σ)')
            results[f'{kind}_window_sigma_rule'] = row
    results['local_sigma_ratios'] = {}
    for kind, value in (('extra_noise_m_s2', 1.0), ('spike_rate_hz', 10.0)):
        ratios = _local_ratio_row(cfg, sim, blocks, kind, value, [100 + t for t in range(TRIALS)])
        results['local_sigma_ratios'][kind] = (min(ratios), max(ratios), len(ratios)) if ratios else None
        print(f'   {kind}={value} on {POINT}: samples in the displaced-sample pattern against the window σ, '
              f'|r| over the local σ: ' + (f'{min(ratios):.1f} … {max(ratios):.1f} ({len(ratios)} samples)'
                                           if ratios else 'none'), flush=True)
    shares = _spike_share_row(cfg, sim, blocks, sim.settings, _sensor_fault(sim.settings, 'spike_rate_hz', 10.0),
                              [100 + t for t in range(TRIALS)])[POINT]['chain']
    results['spike_rate_hz_shares'] = (min(shares), max(shares), len(shares)) if shares else None
    print(f"   spike_rate_hz=10.0 on {POINT}: samples the old spikes rule flags, their neighbours' share of -r: "
          f"{_share_text(shares)}")
    results['healthy_false_alarm_rate'] = healthy_flagged / max(healthy_windows, 1)
    results['healthy_windows'] = healthy_windows
    print(f'   healthy windows with a sensor finding: {healthy_flagged}/{healthy_windows} '
          f'({results["healthy_false_alarm_rate"]:.4f})')
    spreads = [r for trial in range(TRIALS) for r in _rule_numbers(cfg, sim, blocks, sim.settings, sim.settings, 100 + trial)]
    results['healthy_band_spread_db_max'] = float(np.nanmax([r[2] for r in spreads]))
    results['healthy_band_spread_n'] = len(spreads)
    print(f'   gain rule, healthy: largest deviation of a judged band from the bands\' median '
          f'{results["healthy_band_spread_db_max"]:.2f} dB over {len(spreads)} axis-windows '
          f'(limit {_check_settings().gain_spread_db:g} dB)')
    noisy = [r for trial in range(TRIALS) for r in _rule_numbers(
        cfg, sim, blocks, sim.settings, _sensor_fault(sim.settings, 'extra_noise_m_s2', 1.0), 100 + trial, 0.05)
        if r[0] - 1.0 >= ONSET_S and r[3]]
    results['extra_noise_floor_up_axis_windows'] = len(noisy)
    results['extra_noise_hf_kurtosis_max'] = max(r[4] for r in noisy) if noisy else None
    print(f'   noise rule, extra_noise 1.0 on {POINT}: {len(noisy)} axis-windows (every 0.05 s) with the floor '
          f'condition, HF kurtosis at most {results["extra_noise_hf_kurtosis_max"]} (limit '
          f'{_check_settings().noise_max_kurtosis:g})')
    results['mechanical'] = [_mechanical_row(parameter, value) for parameter, value in MECHANICAL]
    return results


def _fault_row(cfg, sim, blocks, kind, value, label='', trials=TRIALS, bands=True, healthy_findings=None):
    """The row of one sensor fault over ``trials`` chain seeds (see the module docstring), with the
    healthy windows (before the onset, every point) and how many of them had a sensor finding.
    bands False: the band false alarms are not measured (no run with the check disabled);
    healthy_findings: a dict counting the healthy windows per finding name, or None."""
    from loco_vib.monitor.sensor_check import EXPECTED_FINDING
    healthy_windows = healthy_flagged = 0
    expected = EXPECTED_FINDING[kind]
    detected, delays, wrong, wrong_n, before, after, active_n = 0, [], 0, 0, 0, 0, 0
    for trial in range(trials):
        seed = 100 + trial
        faulty = _sensor_fault(sim.settings, kind, value)
        rows = _trial(cfg, sim, blocks, sim.settings, faulty, seed, True, sim.points)
        plain = _trial(cfg, sim, blocks, sim.settings, faulty, seed, False, [POINT])[POINT] if bands else []
        first = None
        for p, rs in rows.items():
            for t, st, _ in rs:
                if t < ONSET_S:
                    healthy_windows += 1
                    healthy_flagged += bool(st.faults)
                    for f in st.faults if healthy_findings is not None else ():
                        healthy_findings[f] = healthy_findings.get(f, 0) + 1
                elif p == POINT:
                    if expected and expected in st.faults and first is None:
                        first = t
                else:
                    wrong_n += 1
                    wrong += bool(st.faults)
        if first is not None:
            detected += 1
            delays.append(first - ONSET_S)
        # band false alarms while active: windows that lie wholly after the onset
        win = [r for r in rows[POINT] if r[2] is not None and r[0] - 1.0 >= ONSET_S]
        win_plain = [r for r in plain if r[2] is not None and r[0] - 1.0 >= ONSET_S]
        after += sum(r[2] for r in win)
        before += sum(r[2] for r in win_plain)
        active_n += max(len(win_plain), 1)
    row = {'fault': f'sensor.{POINT}.{kind}', 'value': value, 'expected': expected or 'not detectable',
           'p_detect': detected / trials if expected else None,
           'delay_s_median': float(np.median(delays)) if delays else None,
           'wrong_point_rate': wrong / max(wrong_n, 1),
           'band_fa_before': before / active_n, 'band_fa_after': after / active_n, 'trials': trials}
    if not bands:
        row['band_fa_before'] = row['band_fa_after'] = None
    fa = f"{row['band_fa_before']:.2f} -> {row['band_fa_after']:.2f}" if bands else 'not measured'
    print(f"   {row['fault']}={value}{label}: expect {row['expected']}, P_d {row['p_detect']}, delay "
          f"{row['delay_s_median']}, wrong point {row['wrong_point_rate']:.3f}, band false alarms {fa}", flush=True)
    return row, healthy_windows, healthy_flagged


def _check_settings():
    from loco_vib.monitor import SensorCheckSettings
    return SensorCheckSettings()


def _rule_numbers(cfg, sim, blocks, healthy, faulty, seed, hop_s=0.5):
    """The gain and noise rules' numbers on the record through a sensor chain (seed; sensor settings
    ``healthy`` before ONSET_S, ``faulty`` from it on). The reference is the first 4 windows (1 s,
    every 0.5 s, as the monitor learns it); then per point, axis and window ending every hop_s
    (windows on other grids than the monitor's: the data's start need not be on its grid) a row
    (window end s, common factor, band spread dB, floor condition of the noise rule, HF kurtosis
    where that condition holds, else nan, judged bands): factor and spread wherever ≥ 3 bands are
    judged (the rule of 3f32eda; the rule now needs gain_min_bands, the last column tells)."""
    from loco_vib.monitor.sensor_check import _levels, common_band_factor, hf_kurtosis, median_levels
    from loco_vib.sim.sensors import SensorChain
    st = _check_settings()
    chain = SensorChain(sim.points, cfg.sensors, FS, seed)
    accel = {p: [] for p in sim.points}
    for k, blk in enumerate(blocks):
        m = chain.measure(blk, faulty if k * BLOCK / FS >= ONSET_S - 1e-9 else healthy)
        for p in sim.points:
            accel[p].append(m.accel[p])
    out = []
    n = int(FS)
    for p, parts in accel.items():
        x = np.concatenate(parts).T
        ref = [_levels(x[:, e - n:e], FS, st) for e in (n, 3 * n // 2, 2 * n, 5 * n // 2)]
        ref_rms, ref_hf, ref_bands = median_levels(ref)
        for e in np.arange(3.0, x.shape[1] / FS + 1e-9, hop_s):
            w = x[:, int(round(e * FS)) - n:int(round(e * FS))]
            rms, hf, bands = _levels(w, FS, st)
            floor_up = hf / ref_hf > st.noise_ratio * np.maximum(rms / ref_rms, 1.0)
            for axis in range(3):
                c = common_band_factor(bands[axis], ref_bands[axis], st.gain_band_min_share, 3)
                kurt = hf_kurtosis(w[axis], FS, st) if floor_up[axis] else float('nan')
                out.append((float(e), c[0] if c else float('nan'), c[1] if c else float('nan'),
                            bool(floor_up[axis]), kurt, c[2] if c else 0))
    return out


def _broadband_gain_check():
    """SensorCheck with the gain and noise rules of main at a7af5b4, the "before" of the mechanical
    rows: noise = the high-frequency floor condition alone (no kurtosis); on the other axes gain =
    broadband RMS ratio against the reference outside [1/gain_ratio, gain_ratio]. Kept here, as a
    baseline, not in the monitor."""
    from loco_vib.monitor.sensor_check import SensorCheck

    class BroadbandGainCheck(SensorCheck):
        def _judge_levels(self, a, fs, speed_bin, levels, ref, found):
            st = self.settings
            rms, hf, _ = levels
            g = rms / np.maximum(ref[0], 1e-300)
            h = hf / np.maximum(ref[1], 1e-300)
            for axis in range(3):
                if h[axis] > st.noise_ratio * max(g[axis], 1.0):
                    found.setdefault('noise', f'axis {axis}: high-frequency floor ×{h[axis]:.2f}')
                elif g[axis] > st.gain_ratio or g[axis] < 1.0 / st.gain_ratio:
                    found.setdefault('gain', f'axis {axis}: level ×{g[axis]:.2f} of the reference')
    return BroadbandGainCheck


def _outlier_spikes(x, k):
    """The spikes rule of main at 397918e, the "before": the samples of x (n,) with |r| > k·σ that
    are ≥ 2× (the halves beside them excepted) and 3× further out every |r| within ±6. Returns
    (indices, r, σ)."""
    from loco_vib.monitor.sensor_check import second_difference_outliers
    r, sigma, cand = second_difference_outliers(x, k)
    a = np.abs(r)
    return [i for i in cand if max(a[i - 1], a[i + 1]) <= 0.5 * a[i] * 1.05 and
            max(a[i - 6:i - 1].max(), a[i + 2:i + 7].max()) <= a[i] / 3], r, sigma


def _outlier_spike_count(x, k, tolerance=None):
    """``spike_count`` with the rule of 397918e (tolerance unused). Returns (count, σ)."""
    found, _, sigma = _outlier_spikes(x, k)
    return len(found), sigma


def _old_spike_rule():
    from unittest import mock

    from loco_vib.monitor import sensor_check
    return mock.patch.object(sensor_check, 'spike_count', _outlier_spike_count)


def _window_sigma_spike_rule():
    """The spikes rule of 3f32eda (the neighbour pattern against the window's σ alone, no local σ):
    ``spike_count`` with local_half_width 0, patched into the monitor."""
    import functools
    from unittest import mock

    from loco_vib.monitor import sensor_check
    return mock.patch.object(sensor_check, 'spike_count', functools.partial(sensor_check.spike_count, local_half_width=0))


def _rules_of_3f32eda():
    """The sensor check with the rules of 3f32eda patched into the monitor (the "before" of the
    operating-point axis): spikes against the window's σ alone (``_window_sigma_spike_rule``), gain
    judged on ≥ 3 octave bands, polarity against the reference of the window's 5 % speed bin or a
    neighbour's (``_speed_bin_polarity_check``)."""
    import contextlib
    from unittest import mock

    from loco_vib.monitor import sensor_check, session
    stack = contextlib.ExitStack()
    stack.enter_context(_window_sigma_spike_rule())
    factor = sensor_check.common_band_factor
    stack.enter_context(mock.patch.object(sensor_check, 'common_band_factor',
                                          lambda bands, ref, share, min_bands=3: factor(bands, ref, share, 3)))
    stack.enter_context(mock.patch.object(session, 'PolarityCheck', _speed_bin_polarity_check()))
    return stack


def _speed_bin_polarity_check():
    """PolarityCheck with the reference lookup of 3f32eda: the windows learnt in the window's 5 % speed
    bin, else a neighbouring bin's. Kept here, as a baseline, not in the monitor."""
    import math

    from bench.polarity_correlation import PolarityCheck
    from loco_vib.monitor.sensor_check import speed_bin

    class SpeedBinPolarityCheck(PolarityCheck):
        def check(self, windows, rpm):
            st = self.settings
            if len(windows) < 3 or not st.reference_windows or not (rpm and math.isfinite(rpm) and rpm > 0):
                return {}
            if self._count < st.reference_windows:
                return super().check(windows, rpm)
            b = speed_bin(rpm, st.speed_step)
            bins = {}
            for s, d in self._reference:
                bins.setdefault(speed_bin(s, st.speed_step), []).append(d)
            near = bins.get(b) or bins.get(b - 1) or bins.get(b + 1)
            if not near:
                return {}
            saved = self._reference          # judge against exactly those windows, at this window's speed
            self._reference = [(rpm, d) for d in near]
            try:
                return super().check(windows, rpm)
            finally:
                self._reference = saved
    return SpeedBinPolarityCheck


def _vouched_learning_check(reach_bins=1, learn_db=1.5):
    """The design tried in the drive-cycle round (n29) and kept out of the monitor (it failed its
    measurements, docs/sensor_check.md "The sensor check away from one operating point"): after the first
    ``reference_windows`` windows (learnt as in the monitor), each 5 % speed bin learns its own
    reference, up to ``reference_windows`` windows, from windows that the check judged against the
    nearest learnt bin within ±reach_bins and that vouch for themselves: no finding, no lost blocks,
    and consistent with that reference — on each axis the bands' common factor
    (``common_band_factor``, or the broadband RMS ratio where gain is not judged) within ±learn_db
    (dB, amplitude) and the noise rule's floor condition on none (the window that straddles a gain
    step's onset raises no finding, its bands no longer being one factor; without the consistency
    condition it was learnt and the gain absorbed). A SensorCheck subclass for the bench only."""
    import math

    from loco_vib.monitor.sensor_check import SensorCheck, common_band_factor, median_levels

    class VouchedLearningCheck(SensorCheck):
        def _reference_levels(self, speed_bin):
            for d in range(reach_bins + 1):
                ref = self._reference.get(speed_bin - d) or self._reference.get(speed_bin + d)
                if ref:
                    return median_levels(ref)
            return None

        def _judge_levels(self, a, fs, speed_bin, levels, ref, found):
            super()._judge_levels(a, fs, speed_bin, levels, ref, found)     # the monitor's gain and noise rules
            st = self.settings
            b = speed_bin
            g = levels[0] / np.maximum(ref[0], 1e-300)
            h = levels[1] / np.maximum(ref[1], 1e-300)
            consistent = True
            for axis in range(3):
                common = common_band_factor(levels[2][axis], ref[2][axis], st.gain_band_min_share, st.gain_min_bands)
                factor = common[0] if common else g[axis]
                consistent = consistent and abs(20 * math.log10(max(factor, 1e-300))) <= learn_db \
                    and not h[axis] > st.noise_ratio * max(g[axis], 1.0)
            if consistent and not found and not self._gaps and \
                    len(self._reference.get(b, ())) < st.reference_windows:
                self._reference.setdefault(b, []).append(levels)
    return VouchedLearningCheck


def _vouched_rule(reach_bins=1, learn_db=1.5):
    """``_vouched_learning_check`` patched into the monitor (the bench's "tried" rows)."""
    from unittest import mock

    from loco_vib.monitor import streaming
    return lambda: mock.patch.object(streaming, 'SensorCheck', _vouched_learning_check(reach_bins, learn_db))


RULES = {'after': None, 'before (3f32eda)': _rules_of_3f32eda}
# the drive-cycle round (n29): the monitor as it is against the tried per-bin learning, reach ±1 bin
# (the monitor's lookup) and ±4 bins, consistency ±1.5 dB and ±3 dB (the gain rule's own limit)
TRIED_RULES = {'as it is (4208355)': None, 'tried ±1 bin, 1.5 dB': _vouched_rule(1, 1.5),
               'tried ±4 bins, 3 dB': _vouched_rule(4, 3.0), 'tried ±8 bins, 3 dB': _vouched_rule(8, 3.0)}
# the sensor faults whose finding the n26 rule changes touch (the other rows are run once, as it is)
CHANGED_RULE_FAULTS = ('spike_rate_hz', 'gain', 'extra_noise_m_s2', 'sign_flip')


def _spike_shares(x, k):
    """At each sample (index, axis) that the old rule counts in some 1-s window ending every 0.05 s
    (x (n, 3) m/s², windows wholly after ONSET_S): the smaller of its two neighbours' r as a share
    of −r (0.5 for one displaced sample). Returns the list of shares, one per distinct sample."""
    n, hop = int(FS), int(0.05 * FS)
    shares = {}
    for start in range(int(ONSET_S * FS), x.shape[0] - n + 1, hop):
        for axis in range(3):
            found, r, _ = _outlier_spikes(x[start:start + n, axis], k)
            for i in found:
                shares[(start + i, axis)] = float(min(-r[i - 1] / r[i], -r[i + 1] / r[i]))
    return list(shares.values())


def _spike_share_row(cfg, sim, blocks, healthy, faulty, seeds):
    """Per point: the shares (``_spike_shares``) on the true signal and through the chain (seeds),
    sensor settings ``healthy`` before ONSET_S and ``faulty`` from it on. {point: {'true': [..],
    'chain': [..]}}."""
    from loco_vib.sim.sensors import SensorChain
    k = _check_settings().spike_k
    out = {p: {'true': _spike_shares(np.concatenate([b.accel[p] for b in blocks]), k), 'chain': []}
           for p in sim.points}
    for seed in seeds:
        chain = SensorChain(sim.points, cfg.sensors, FS, seed)
        ms = [chain.measure(b, faulty if i * BLOCK / FS >= ONSET_S - 1e-9 else healthy) for i, b in enumerate(blocks)]
        for p in sim.points:
            out[p]['chain'] += _spike_shares(np.concatenate([m.accel[p] for m in ms]), k)
    return out


def _pattern_local_ratios(x, k):
    """At each sample (index, axis) that passes the spikes rule without its local-σ condition in some
    1-s window ending every 0.05 s from ONSET_S on (x (n, 3) m/s²): its |r| over the local σ
    (``sensor_check.local_sigma``). Returns the list of ratios, one per distinct sample."""
    from loco_vib.monitor.sensor_check import displaced_sample, local_sigma, second_difference_outliers
    st = _check_settings()
    n, hop = int(FS), int(0.05 * FS)
    ratios = {}
    for start in range(int(ONSET_S * FS) - n + hop, x.shape[0] - n + 1, hop):
        for axis in range(3):
            r, _, cand = second_difference_outliers(x[start:start + n, axis], k)
            for i in cand:
                if displaced_sample(r, i, st.spike_neighbour_tolerance):
                    ratios[(start + i, axis)] = float(abs(r[i]) / max(local_sigma(r, i, _local_half_width()), 1e-300))
    return list(ratios.values())


def _local_half_width():
    from loco_vib.monitor.sensor_check import SPIKE_LOCAL_HALF_WIDTH
    return SPIKE_LOCAL_HALF_WIDTH


def _local_ratio_row(cfg, sim, blocks, kind, value, seeds):
    """``_pattern_local_ratios`` of POINT through the chain (seeds) with sensor fault ``kind`` =
    value from ONSET_S on (windows across and after the onset)."""
    from loco_vib.sim.sensors import SensorChain
    faulty = _sensor_fault(sim.settings, kind, value)
    out = []
    for seed in seeds:
        chain = SensorChain(sim.points, cfg.sensors, FS, seed)
        ms = [chain.measure(b, faulty if i * BLOCK / FS >= ONSET_S - 1e-9 else sim.settings) for i, b in enumerate(blocks)]
        out += _pattern_local_ratios(np.concatenate([m.accel[POINT] for m in ms]), _check_settings().spike_k)
    return out


def _share_text(shares):
    return f'{len(shares)} samples, share {min(shares):.3f} … {max(shares):.3f}' if shares else 'no samples'


def _mechanical_row(parameter, value):
    """Sensor findings on a mechanical fault with every sensor fine: per point and rule (before:
    broadband gain, after: band gain), over the windows wholly after the onset (MECH_TRIALS chain
    seeds, one FE record): how many, how many with any sensor finding, and the count per finding."""
    from contextlib import nullcontext
    from unittest import mock

    from loco_vib.monitor import streaming
    cfg, sim, blocks, healthy = _record((parameter, value))
    row = {'fault': parameter, 'value': value, 'trials': MECH_TRIALS, 'points': {}}
    st = _check_settings()
    numbers = [r for trial in range(MECH_TRIALS) for r in _rule_numbers(cfg, sim, blocks, healthy, healthy, 200 + trial, 0.05)
               if r[0] - 1.0 >= ONSET_S]
    moved = [r[2] for r in numbers if r[5] >= st.gain_min_bands and not 1.0 / st.gain_ratio <= r[1] <= st.gain_ratio]
    floor_up = [r[4] for r in numbers if r[3]]
    row.update(axis_windows=len(numbers), moved_axis_windows=len(moved),
               moved_band_spread_db_min=min(moved) if moved else None,
               floor_up_axis_windows=len(floor_up), floor_up_hf_kurtosis_min=min(floor_up) if floor_up else None)
    for rule in ('before', 'after'):
        with mock.patch.object(streaming, 'SensorCheck', _broadband_gain_check()) if rule == 'before' \
                else nullcontext(), _old_spike_rule() if rule == 'before' else nullcontext():
            counts = _mechanical_findings(cfg, sim, blocks, healthy, MECH_TRIALS)
        for p, c in counts.items():
            row['points'].setdefault(p, {})[rule] = c
    print(f"   {parameter}={value}: of {len(numbers)} axis-windows (every 0.05 s), {len(moved)} with the bands' median "
          f"beyond ±3 dB, their smallest band spread {row['moved_band_spread_db_min']} dB; {len(floor_up)} with the "
          f"noise rule's floor condition, their smallest HF kurtosis {row['floor_up_hf_kurtosis_min']}")
    shares = _spike_share_row(cfg, sim, blocks, healthy, healthy, [200 + t for t in range(MECH_TRIALS)])
    row['spike_shares'] = {p: {w: (min(v), max(v), len(v)) if v else None for w, v in d.items()} for p, d in shares.items()}
    for p, d in shares.items():
        if d['true'] or d['chain']:
            print(f"   {parameter}={value} {p}: samples the old spikes rule flags, their neighbours' share of -r: "
                  f"true signal {_share_text(d['true'])}; through the chain {_share_text(d['chain'])}")
    for p, r in row['points'].items():
        b, a = r['before'], r['after']
        print(f"   {parameter}={value} {p}: windows {a['windows']}, gain {b['findings'].get('gain', 0)} -> "
              f"{a['findings'].get('gain', 0)}, spikes {b['findings'].get('spikes', 0)} -> {a['findings'].get('spikes', 0)}, noise {b['findings'].get('noise', 0)} -> {a['findings'].get('noise', 0)}, "
              f"any sensor finding {b['any']} -> {a['any']} (before {b['findings']}, after {a['findings']})")
    return row


def _polarity_turn_speeds(cfg, sim, blocks, healthy, seed, hop_s=0.1):
    """How close in speed the machine's own vertical correlations turn sign, on a healthy record
    through a chain (seed): 1-s windows every hop_s, each with its mean motor speed and the pair
    correlations of the former rule (``bench.polarity_correlation``); over every two windows and pair
    with |r| ≥ MIN_R in the first and the opposite sign at ≥ half that size in the second (what that
    rule counted as turned), the smallest relative speed difference. Returns (that fraction or None,
    the largest |Δr| between windows within ±SPEED_TOLERANCE of each other)."""
    from bench.polarity_correlation import MIN_R, SPEED_TOLERANCE, PolarityCheck, correlation_turned
    from loco_vib.sim.sensors import SensorChain
    st = _check_settings()
    chain = SensorChain(sim.points, cfg.sensors, FS, seed)
    ms = [chain.measure(b, healthy) for b in blocks]
    x = {p: np.concatenate([m.accel[p] for m in ms]).T for p in sim.points}
    rpm = np.repeat(_motor_rpm(blocks), BLOCK)
    pc = PolarityCheck(st, FS)
    n = int(FS)
    wins = []
    for e in np.arange(1.0, len(blocks) * BLOCK / FS + 1e-9, hop_s):
        k = int(round(e * FS))
        wins.append((float(np.mean(rpm[k - n:k])), pc._correlations({p: v[:, k - n:k] for p, v in x.items()})))
    turn, near = None, 0.0
    for i, (si, ri) in enumerate(wins):
        for sj, rj in wins[i + 1:]:
            d = abs(sj - si) / si
            for key, v in ri.items():
                if d <= SPEED_TOLERANCE:
                    near = max(near, abs(rj[key] - v))
                if abs(v) >= MIN_R and correlation_turned(rj[key], v):
                    turn = d if turn is None else min(turn, d)
    return turn, near


def _bin_step_numbers(cfg, sim, blocks, healthy, seeds, max_bins=4):
    """How the quantities the gain and noise rules judge change from one speed bin to the next on a
    healthy ramp (what lets a learnt bin vouch for a neighbour's windows): per point, 1-s windows on
    the monitor's 0.5 s grid through a chain (each seed), each with its mean motor speed and 5 % bin;
    for every two windows d = 1 … max_bins bins apart, per axis, the later window judged against the
    earlier one alone (``common_band_factor``: |median band ratio| dB and spread where ≥
    gain_min_bands bands are judged; the noise rule's floor ratio over max(broadband ratio, 1)).
    Returns [(d, earlier window's rpm, |median| dB or nan, spread dB or nan, floor ratio)]."""
    from loco_vib.monitor.sensor_check import SensorCheck, _levels, common_band_factor
    from loco_vib.sim.sensors import SensorChain
    st = _check_settings()
    speed_bin = SensorCheck(st)._speed_bin
    rpm = np.repeat(_motor_rpm(blocks), BLOCK)
    n = int(FS)
    out = []
    for seed in seeds:
        chain = SensorChain(sim.points, cfg.sensors, FS, seed)
        ms = [chain.measure(b, healthy) for b in blocks]
        for p in sim.points:
            x = np.concatenate([m.accel[p] for m in ms]).T
            wins = []
            for e in np.arange(1.0, len(blocks) * BLOCK / FS + 1e-9, 0.5):
                k = int(round(e * FS))
                s = float(np.mean(rpm[k - n:k]))
                wins.append((s, speed_bin(s), _levels(x[:, k - n:k], FS, st)))
            for i, (si, bi, li) in enumerate(wins):
                for sj, bj, lj in wins[i + 1:]:
                    d = abs(bj - bi)
                    if not 1 <= d <= max_bins:
                        continue
                    g = lj[0] / np.maximum(li[0], 1e-300)
                    h = lj[1] / np.maximum(li[1], 1e-300)
                    for axis in range(3):
                        c = common_band_factor(lj[2][axis], li[2][axis], st.gain_band_min_share, st.gain_min_bands)
                        out.append((d, si, abs(20 * np.log10(c[0])) if c else float('nan'),
                                    c[1] if c else float('nan'), float(h[axis] / max(g[axis], 1.0))))
    return out


def _bin_step_table(rows, edges=(0, 300, 1000, 2500, 5000)):
    """``_bin_step_numbers`` rows summarised per bin distance and speed band: {(d, lo, hi): (pairs,
    pairs with ≥ gain_min_bands judged bands, the largest |median| dB among those within the spread
    limit, how many of those a gain finding (|median| beyond ±gain_ratio), the largest floor ratio,
    how many beyond noise_ratio)}: what a healthy window judged against a bin d away would raise."""
    st = _check_settings()
    limit_db = 20 * np.log10(st.gain_ratio)
    out = {}
    for d in sorted({r[0] for r in rows}):
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = [r for r in rows if r[0] == d and lo <= r[1] < hi]
            if not sel:
                continue
            judged = [r for r in sel if np.isfinite(r[2])]
            tight = [r[2] for r in judged if r[3] <= st.gain_spread_db]
            floor = [r[4] for r in sel]
            out[(d, lo, hi)] = (len(sel), len(judged), max(tight) if tight else float('nan'),
                                sum(m > limit_db for m in tight), max(floor), sum(f > st.noise_ratio for f in floor))
    return out


def _motor_rpm(blocks):
    """Motor speed (rpm) at each block's first sample."""
    return np.array([b.shaft_speed_rad_s['motor_shaft'][0] * 30 / np.pi for b in blocks])


def _reference_bins(cfg, sim, blocks, healthy, seed):
    """The speed bins the sensor reference of POINT was learnt in (one healthy trial) and the bins of
    the windows that end after ONSET_S, each with whether a reference was found for it (its own bin
    or a neighbour): (learnt {bin: windows}, [(bin, judged)])."""
    sessions = []
    rows = _trial(cfg, sim, blocks, healthy, healthy, seed, True, [POINT], sessions)
    check = sessions[0].monitors[POINT].sensor
    rpm = _motor_rpm(blocks)
    judged = []
    for t, _, bands in rows[POINT]:
        if bands is None or t < ONSET_S:
            continue
        k = int(round(t * FS / BLOCK))
        b = check._speed_bin(float(np.mean(rpm[max(k - int(FS / BLOCK), 0):k])))
        judged.append((b, check._reference_levels(b) is not None))
    return {b: len(v) for b, v in check._reference.items()}, judged


def _mechanical_findings(cfg, sim, blocks, healthy, trials):
    """Sensor findings with every sensor fine on the record ``blocks`` (a mechanical fault from
    ONSET_S): per point, over the windows wholly after the onset of ``trials`` chain seeds,
    {'windows': n, 'any': windows with a finding, 'findings': {name: windows}}."""
    counts = {p: {'windows': 0, 'any': 0, 'findings': {}} for p in sim.points}
    for trial in range(trials):
        rows = _trial(cfg, sim, blocks, healthy, healthy, 200 + trial, True, sim.points)
        for p, rs in rows.items():
            for t, st, bands in rs:
                if bands is None or t - 1.0 < ONSET_S:
                    continue
                c = counts[p]
                c['windows'] += 1
                c['any'] += bool(st.faults)
                for f in st.faults:
                    c['findings'][f] = c['findings'].get(f, 0) + 1
    return counts


def _op_rule_numbers(cfg, sim, blocks, healthy, trials, hop_s):
    """The gain rule's numbers at a constant-speed point (``_rule_numbers``, reference over the first
    1 s): the largest band spread over healthy axis-windows before ONSET_S and the smallest where the
    bands' median moved beyond ±3 dB after it, with the count of such axis-windows; the noise rule's
    floor condition after ONSET_S: axis-windows and the smallest HF kurtosis there."""
    st = _check_settings()
    rows = [r for trial in range(trials) for r in _rule_numbers(cfg, sim, blocks, healthy, healthy, 200 + trial, hop_s)]
    before = [r for r in rows if r[0] <= ONSET_S]
    after = [r for r in rows if r[0] - 1.0 >= ONSET_S]
    moved = [r for r in after if np.isfinite(r[1]) and not 1.0 / st.gain_ratio <= r[1] <= st.gain_ratio]
    judged = [r[2] for r in moved if r[5] >= st.gain_min_bands]
    three = [r[2] for r in moved if r[5] < st.gain_min_bands]
    floor = [r[4] for r in after if r[3]]
    return {'spread_db_max_before_onset': float(np.nanmax([r[2] for r in before])) if before else None,
            'moved_axis_windows': len(judged), 'moved_spread_db_min': min(judged) if judged else None,
            'moved_3_band_axis_windows': len(three), 'moved_3_band_spread_db_min': min(three) if three else None,
            'axis_windows': len(after), 'floor_up_axis_windows': len(floor),
            'floor_up_kurtosis_min': min(floor) if floor else None}


def run_operating_points(points=None, trials=OP_TRIALS, rules=None):
    """The sensor check away from the bench's one operating point (see the module docstring): per
    operating point (OPERATING_POINTS, or ``points``) a dict with the speeds, the reference's bins,
    the gain rule's numbers (constant speed) and, per rule set (RULES, or ``rules``: names
    to context factories, None for the monitor as it is), the healthy windows with a finding, each
    FAULTS row (the "before" sets: the CHANGED_RULE_FAULTS rows only) and each OP_MECHANICAL fault's
    findings, on the same records."""
    from contextlib import nullcontext
    rules = RULES if rules is None else rules
    out = []
    for op in points or OPERATING_POINTS:
        cfg, sim, blocks, healthy = _record(op=op)
        mech = {m: _record(m, op) for m in OP_MECHANICAL}
        rpm = _motor_rpm(blocks)
        on = int(round(ONSET_S * FS / BLOCK))
        res = {'op': op[0], 'rpm_start': float(rpm[0]), 'rpm_onset': float(rpm[on]), 'rpm_end': float(rpm[-1]),
               'rules': {}}
        learnt, judged = _reference_bins(cfg, sim, blocks, healthy, 100)
        res.update(reference_bins=learnt, windows_after_onset=len(judged),
                   windows_after_onset_judged=sum(j for _, j in judged))
        print(f'== {op[0]}: motor {rpm[0]:.0f} -> {rpm[on]:.0f} (onset) -> {rpm[-1]:.0f} rpm; sensor reference '
              f'learnt in bins {learnt}; windows after the onset with a reference (bin or neighbour) '
              f'{res["windows_after_onset_judged"]}/{len(judged)} (bins {sorted({b for b, _ in judged})})', flush=True)
        if op[3]:
            res['polarity_turn'] = _polarity_turn_speeds(cfg, sim, blocks, healthy, 100)
            print(f'   [{op[0]}] healthy: the machine\'s vertical correlations turned sign (as the polarity rule counts '
                  f'it) {res["polarity_turn"][0]} apart in speed (fraction); largest change within ±'
                  f'0.005 of the speed {res["polarity_turn"][1]:.2f}', flush=True)
        if not op[3]:
            res['healthy_rule_numbers'] = _op_rule_numbers(cfg, sim, blocks, healthy, trials, 0.5)
            res['mechanical_rule_numbers'] = {m[0]: _op_rule_numbers(*mech[m], trials, 0.25) for m in OP_MECHANICAL}
            print(f'   [{op[0]}] gain rule: healthy largest band spread '
                  f'{res["healthy_rule_numbers"]["spread_db_max_before_onset"]:.2f} dB (reference the first 1 s, '
                  f'windows every 0.5 s); mechanical (every 0.25 s): ' + '; '.join(
                      f"{m.split('.')[-1]} {r['moved_axis_windows']} moved, smallest spread {r['moved_spread_db_min']} "
                      f"(3 bands: {r['moved_3_band_axis_windows']}, {r['moved_3_band_spread_db_min']}), "
                      f"floor-up {r['floor_up_axis_windows']} (kurtosis >= {r['floor_up_kurtosis_min']})"
                      for m, r in res['mechanical_rule_numbers'].items()), flush=True)
        for name, factory in rules.items():
            rr = {'faults': [], 'mechanical': [], 'healthy_findings': {}}
            with factory() if factory else nullcontext():
                n_healthy = n_flagged = 0
                for kind, value in FAULTS if factory is None else [f for f in FAULTS if f[0] in CHANGED_RULE_FAULTS]:
                    row, nh, nf = _fault_row(cfg, sim, blocks, kind, value, f' [{op[0]}; {name}]', trials, False,
                                             rr['healthy_findings'])
                    n_healthy += nh
                    n_flagged += nf
                    rr['faults'].append(row)
                rr.update(healthy_windows=n_healthy, healthy_flagged=n_flagged)
                print(f'   [{op[0]}; {name}] healthy windows with a sensor finding: {n_flagged}/{n_healthy} '
                      f'{rr["healthy_findings"]}', flush=True)
                for (parameter, value), (mcfg, msim, mblocks, mhealthy) in mech.items():
                    counts = _mechanical_findings(mcfg, msim, mblocks, mhealthy, trials)
                    rr['mechanical'].append({'fault': parameter, 'value': value, 'points': counts})
                    text = ', '.join(f"{p} {c['any']}/{c['windows']}{' ' + str(c['findings']) if c['findings'] else ''}"
                                     for p, c in counts.items())
                    print(f'   [{op[0]}; {name}] {parameter}={value}: windows with a sensor finding: {text}', flush=True)
            res['rules'][name] = rr
        out.append(res)
    return out


DRIVE_CYCLE_BASELINE_WINDOWS = 4


def run_drive_cycle(bags, rules=None, fault_onset_s=None, baseline_windows=DRIVE_CYCLE_BASELINE_WINDOWS):
    """The sensor check over recorded drive cycles (``loco-vib simulate --scenario …`` bags, e.g.
    acceleration_run) through ``analyze_bag``, the path of ``loco-vib analyze --baseline-windows``:
    per bag and rule set (RULES, or ``rules``), per point the windows after the reference's learning
    period, how many of them were judged against a reference (one found for the window's bin), the
    speed bins learnt, and the windows per finding on the sensor grid; fault_onset_s: {bag: s} for
    the first time ≥ the onset that each finding appeared on POINT. Returns {bag: {rule: {...}}}."""
    from contextlib import nullcontext
    from unittest import mock

    from loco_vib.monitor import MonitorSettings, sensor_check
    from loco_vib.monitor.bag_analysis import analyze_bag
    rules = RULES if rules is None else rules
    out = {}
    for bag in bags:
        out[bag] = {}
        for name, factory in rules.items():
            judged, checks = {}, []
            on_window, init = sensor_check.SensorCheck.on_window, sensor_check.SensorCheck.__init__

            def counting_on_window(self, t_end_s, a, fs, rpm, _on_window=on_window):
                was_learning = self.learning
                _on_window(self, t_end_s, a, fs, rpm)
                b = self._speed_bin(rpm)
                if not (was_learning or b is None or set(self._window) & set(sensor_check.WITHHOLDING)
                        or self._reference_levels(b) is None):
                    judged[id(self)] = judged.get(id(self), 0) + 1

            def keeping_init(self, *a, _init=init, **k):
                _init(self, *a, **k)
                checks.append(self)
            with factory() if factory else nullcontext(), \
                    mock.patch.object(sensor_check.SensorCheck, 'on_window', counting_on_window), \
                    mock.patch.object(sensor_check.SensorCheck, '__init__', keeping_init):
                res = analyze_bag(bag, settings=MonitorSettings(baseline_windows=baseline_windows))
            rr = {}
            for point, entry in res.items():
                findings, first = {}, {}
                for t, st in entry['sensor']:
                    for f in st.faults:
                        findings[f] = findings.get(f, 0) + 1
                        onset = (fault_onset_s or {}).get(bag)
                        if onset is not None and t >= onset and f not in first:
                            first[f] = t
                rr[point] = {'windows': len(entry['summaries']), 'findings': findings, 'first_after_onset': first}
            rr['_judged_per_check'] = sorted(judged.get(id(c), 0) for c in checks)
            rr['_bins_per_check'] = sorted(len([b for b, v in c._reference.items() if v]) for c in checks)
            out[bag][name] = rr
            print(f'== {bag} [{name}]: windows judged per point {rr["_judged_per_check"]} (of about '
                  f'{max(v["windows"] for k, v in rr.items() if not k.startswith("_"))}), bins learnt per point '
                  f'{rr["_bins_per_check"]}; ' + '; '.join(
                      f'{p} {v["findings"]} first after onset {v["first_after_onset"]}'
                      for p, v in rr.items() if not p.startswith('_')), flush=True)
    return out



# -- the cross-point round (n31): gain judged across one axle's points, tried, kept out of the monitor --
CROSS_POINT_GAIN_DB = 20 * np.log10(1.41)     # the gain rule's ±3 dB (SensorCheckSettings.gain_ratio)
CROSS_POINT_SPREAD_DB = 3.3                   # and its one-factor limit (gain_spread_db)
GAIN_MIN_BANDS_CROSS = 4                      # judged cells needed, as the gain rule's gain_min_bands


def cross_point_ratios(levels):
    """The cross-point quantity of one window set: ``levels`` {point: ``sensor_check._levels`` of
    its window} (≥ 2 points). Returns (points sorted, D (P, 3, n_bands) dB, share (P, 3, n_bands)):
    D = each point's octave-band power (dB) minus the mean of the other points' on the same axis
    and band (a sensitivity error g on one point moves its D by 20·log10 g in every band and every
    other point's by −20·log10 g / (P − 1); anything that scales every point alike cancels), share
    = each band's fraction of its axis's total power."""
    names = sorted(levels)
    power = np.array([levels[p][2] for p in names], dtype=float)
    db = 10.0 * np.log10(np.maximum(power, 1e-300))
    others = (db.sum(axis=0, keepdims=True) - db) / (len(names) - 1)
    return names, db - others, power / np.maximum(power.sum(axis=2, keepdims=True), 1e-300)


def cross_point_shift(d, ref_d, judged):
    """Per point, how its cross-point ratios moved against a reference: d and ref_d (P, 3, n_bands)
    dB (``cross_point_ratios``), judged (3, n_bands) bool. Returns (shift (P,), spread (P,)) dB:
    the median over the judged (axis, band) cells of d − ref_d, and the largest deviation of a
    judged cell from that median (a pure gain on one point: its shift the gain, spread what the
    machine changed)."""
    delta = (np.asarray(d) - np.asarray(ref_d))[:, judged]
    shift = np.median(delta, axis=1)
    return shift, np.max(np.abs(delta - shift[:, None]), axis=1)


def cross_point_judged(ref_share, min_share=1e-3):
    """The (axis, band) cells a cross-point reference judges: those holding ≥ min_share of the axis's
    reference power on every point (the gain rule's ``gain_band_min_share``); (3, n_bands) bool."""
    return np.all(np.asarray(ref_share) >= min_share, axis=0)


def _cross_point_tried(rows, reference_windows=4, spread_db=CROSS_POINT_SPREAD_DB, limit_db=CROSS_POINT_GAIN_DB):
    """The cross-point gain rule that was tried (n31), on window sets ``rows`` [(t_end s, rpm,
    {point: levels})]: the reference is the median cross-point ratio over the first
    ``reference_windows`` sets with a speed (as the monitor learns its own, one reference for every
    speed: a ratio that did not depend on speed would need no bins); a point is a gain finding where
    its shift is beyond ±limit_db, every judged cell within ±spread_db of it (None: not required)
    and the other points' shifts at most half its size (a gain on one of P points moves the others
    by 1/(P − 1) of it). Returns ([(t, rpm, point, shift dB, spread dB)], the judged cells)."""
    with_speed = [(t, lv) for t, rpm, lv in rows if rpm > 0]
    if len(with_speed) <= reference_windows:
        return [], None
    ref = [cross_point_ratios(lv) for _, lv in with_speed[:reference_windows]]
    names = ref[0][0]
    ref_d = np.median([r[1] for r in ref], axis=0)
    judged = cross_point_judged(np.median([r[2] for r in ref], axis=0))
    if np.count_nonzero(judged) < GAIN_MIN_BANDS_CROSS:
        return [], judged
    rpm_at = {t: rpm for t, rpm, _ in rows}
    out = []
    for t, lv in with_speed[reference_windows:]:
        shift, spread = cross_point_shift(cross_point_ratios(lv)[1], ref_d, judged)
        for i, p in enumerate(names):
            others = np.delete(np.abs(shift), i)
            if abs(shift[i]) > limit_db and (spread_db is None or spread[i] <= spread_db) and \
                    others.max() <= 0.5 * abs(shift[i]):
                out.append((t, rpm_at[t], p, float(shift[i]), float(spread[i])))
    return out, judged


def _cross_point_step_numbers(rows, seconds_apart=(1.0, 2.0), torque_phases=None):
    """How a healthy machine's cross-point ratios move between two window sets ``seconds_apart`` (s)
    and how far apart in 5 % speed bins (``rows`` [(t_end, rpm, {point: levels})], sets with a
    speed): per point the |shift| and spread of the later set against the earlier one alone
    (``cross_point_shift``, cells judged on the earlier), beside the gain rule's absolute quantity
    (per point and axis, |``common_band_factor``| of the later window's bands against the earlier's).
    torque_phases: {name: (t_from, t_to)} to keep pairs within one phase (None: the whole record).
    Returns {(phase, 'bins', d) or (phase, 'seconds', s): {'cross': [|shift|], 'spread': [...],
    'absolute': [|dB|]}}."""
    from loco_vib.monitor.sensor_check import common_band_factor, speed_bin
    st = _check_settings()
    sets = [(t, rpm, cross_point_ratios(lv), lv) for t, rpm, lv in rows if rpm > 0]
    phases = torque_phases or {'all': (-np.inf, np.inf)}
    out = {}
    for name, (lo, hi) in phases.items():
        inside = [s for s in sets if lo <= s[0] - 1.0 and s[0] <= hi]
        for i, (ti, si, (names, di, sh), lvi) in enumerate(inside):
            for tj, sj, (_, dj, _), lvj in inside[i + 1:]:
                keys = [(name, 'bins', min(abs(speed_bin(sj, st.speed_step) - speed_bin(si, st.speed_step)), 99))]
                keys += [(name, 'seconds', s) for s in seconds_apart if abs(tj - ti - s) < 1e-6]
                judged = cross_point_judged(sh, st.gain_band_min_share)
                if np.count_nonzero(judged) < GAIN_MIN_BANDS_CROSS:
                    continue
                shift, spread = cross_point_shift(dj, di, judged)
                absolute = []
                for p in names:
                    for axis in range(3):
                        c = common_band_factor(lvj[p][2][axis], lvi[p][2][axis], st.gain_band_min_share, st.gain_min_bands)
                        if c:
                            absolute.append(abs(20 * np.log10(c[0])))
                for key in keys:
                    acc = out.setdefault(key, {'cross': [], 'spread': [], 'absolute': []})
                    acc['cross'] += list(np.abs(shift))
                    acc['spread'] += list(spread)
                    acc['absolute'] += absolute
    return out


def _grid_window_sets(cfg, sim, blocks, healthy, seed):
    """The window sets of an FE record through a chain (seed, sensor settings ``healthy``): 1-s
    windows on the monitor's 0.5 s grid, [(t_end s, mean motor rpm, {point: levels})]."""
    from loco_vib.monitor.sensor_check import _levels
    from loco_vib.sim.sensors import SensorChain
    st = _check_settings()
    chain = SensorChain(sim.points, cfg.sensors, FS, seed)
    ms = [chain.measure(b, healthy) for b in blocks]
    x = {p: np.concatenate([m.accel[p] for m in ms]).T for p in sim.points}
    rpm = np.repeat(_motor_rpm(blocks), BLOCK)
    n = int(FS)
    out = []
    for e in np.arange(1.0, len(blocks) * BLOCK / FS + 1e-9, 0.5):
        k = int(round(e * FS))
        out.append((float(e), float(np.mean(rpm[k - n:k])), {p: _levels(v[:, k - n:k], FS, st) for p, v in x.items()}))
    return out


# the cross-point round's records: the operating axis's points and ramps, a 2000 N·m and a 4500 N·m
# row at 1600, 3200 and 4500 rpm, and the start of acceleration_run (from 30 rpm at 60 rpm/s)
CROSS_POINT_OPS = OPERATING_POINTS + [('1600 rpm, 4500 N·m', 1600.0, 4500.0, 0.0),
                                      ('4500 rpm, 4500 N·m', 4500.0, 4500.0, 0.0),
                                      ('ramp 30 rpm + 60 rpm/s, 4500 N·m', 30.0, 4500.0, 60.0)]


def _percentiles(v):
    v = np.asarray(v, dtype=float)
    return (f'p50 {np.percentile(v, 50):.2f}, p95 {np.percentile(v, 95):.2f}, max {v.max():.2f} dB (n {v.size})'
            if v.size else 'none')


def run_cross_point_records(ops=None, seeds=(100, 101)):
    """The cross-point measurement on FE records (CROSS_POINT_OPS, or ``ops``): for every ordered
    pair of constant-speed points, the reference (first 4 windows of the first seed) judged on the
    other point's windows (second seed): the largest |cross-point shift| (the quantity the tried rule
    compares with ±3 dB), the median and smallest band spread, and the gain rule's largest absolute
    |common factor|; on each ramp the per-bin-distance table (``_cross_point_step_numbers``).
    Returns {'pairs': {(ref op, judged op): (...)}, 'ramps': {op: {key: percentiles}}}."""
    st = _check_settings()
    sets = {}
    for op in ops or CROSS_POINT_OPS:
        cfg, sim, blocks, healthy = _record(op=op)
        sets[op] = [_grid_window_sets(cfg, sim, blocks, healthy, s) for s in seeds]
        print(f'   [cross-point] recorded {op[0]}', flush=True)
    out = {'pairs': {}, 'ramps': {}}
    steady = [op for op in sets if not op[3]]
    for a in steady:
        ref = [cross_point_ratios(lv) for _, _, lv in sets[a][0][:4]]
        ref_d = np.median([r[1] for r in ref], axis=0)
        judged = cross_point_judged(np.median([r[2] for r in ref], axis=0), st.gain_band_min_share)
        ref_bands = {p: np.median([lv[p][2] for _, _, lv in sets[a][0][:4]], axis=0) for p in ref[0][0]}
        for b in steady:
            rows = sets[b][1][4:] if a == b else sets[b][1]
            shifts, spreads, absolute = [], [], []
            for _, _, lv in rows:
                shift, spread = cross_point_shift(cross_point_ratios(lv)[1], ref_d, judged)
                shifts += list(np.abs(shift))
                spreads += list(spread)
                absolute += _absolute_factors(lv, ref_bands, st)
            out['pairs'][(a[0], b[0])] = (max(shifts), float(np.median(spreads)), min(spreads), max(absolute))
            print(f'   [cross-point] reference {a[0]} -> {b[0]}: |shift| max {max(shifts):.1f} dB, spread median '
                  f'{np.median(spreads):.1f} / least {min(spreads):.1f} dB; absolute |factor| max {max(absolute):.1f} dB',
                  flush=True)
    for op in sets:
        if not op[3]:
            continue
        table = {}
        for seed_sets in sets[op]:
            for key, acc in _cross_point_step_numbers(seed_sets).items():
                for q, v in acc.items():
                    table.setdefault(key, {'cross': [], 'spread': [], 'absolute': []})[q] += v
        out['ramps'][op[0]] = table
        rpm = [r[1] for r in sets[op][0]]
        for key in sorted(table, key=lambda k: (k[1], k[2])):
            acc = table[key]
            print(f'   [cross-point] {op[0]} ({rpm[0]:.0f}-{rpm[-1]:.0f} rpm), {key[2]} {key[1]} apart: cross '
                  f'|shift| {_percentiles(acc["cross"])}; spread {_percentiles(acc["spread"])}; absolute '
                  f'|factor| {_percentiles(acc["absolute"])}', flush=True)
    return out


def _absolute_factors(levels, ref_bands, st):
    """The gain rule's |common factor| (dB) of every point and axis of one window set against
    reference band powers {point: (3, n_bands)} (where ≥ gain_min_bands bands are judged)."""
    from loco_vib.monitor.sensor_check import common_band_factor
    out = []
    for p, bands in ref_bands.items():
        for axis in range(3):
            c = common_band_factor(levels[p][2][axis], bands[axis], st.gain_band_min_share, st.gain_min_bands)
            if c:
                out.append(abs(20 * np.log10(c[0])))
    return out


def _drive_cycle_window_sets(bag, onset_s=None):
    """``run_drive_cycle`` on one bag (the monitor as it is), with every grid window set the session
    checks recorded: (its result, [(t_end s, rpm, {point: levels})])."""
    from unittest import mock

    from loco_vib.monitor import session
    from loco_vib.monitor.sensor_check import _levels
    st = _check_settings()
    rows = []
    cross_point_checks = session.MonitorSession._cross_point_checks

    def recording(self, _orig=cross_point_checks):
        k = self._cross_point_k
        _orig(self)
        if self._cross_point_k != k:
            same = {p: m.last_window for p, m in self.monitors.items()
                    if m.last_window is not None and m.last_window[0] == self._cross_point_k}
            mon = next(iter(self.monitors.values()))
            rpms = [w[2] for w in same.values() if w[2] == w[2]]
            rows.append((self._cross_point_k * self.settings.update_period_s, float(np.median(rpms)) if rpms else 0.0,
                         {p: _levels(w[1], mon.fs, st) for p, w in same.items()}))
    with mock.patch.object(session.MonitorSession, '_cross_point_checks', recording):
        res = run_drive_cycle([bag], {'as it is': None}, {bag: onset_s} if onset_s is not None else None)
    return res[bag]['as it is'], [r for r in rows if len(r[2]) == 4]


# the drive cycle's torque phases (acceleration_run: traction 4500 N·m while accelerating, 1500 N·m
# cruising at 4500 rpm, 0 N·m coasting down)
ACCELERATION_RUN_PHASES = {'accelerating, 4500 N·m': (2.0, 77.0), 'cruise, 1500 N·m': (77.0, 120.0),
                           'coasting, 0 N·m': (120.0, 180.0)}


def run_cross_point_drive_cycle(bags, phases=ACCELERATION_RUN_PHASES):
    """The cross-point measurement on recorded drive cycles, ``bags`` [(bag, fault onset s or None
    for a healthy one)]: the monitor as it is (``run_drive_cycle``: windows judged, findings, the
    first after the onset), the healthy ones' per-phase table of how the cross-point ratios move
    (``_cross_point_step_numbers``), and the tried rule (``_cross_point_tried``, with and without
    its one-factor condition) on every bag: its findings before and after the onset, on POINT and
    elsewhere; the noise quantity across points (each point's high-frequency floor against the
    median of the others', dB, largest over the axes). Returns {bag: {...}}."""
    out = {}
    for bag, onset in bags:
        monitor, rows = _drive_cycle_window_sets(bag, onset)
        res = {'monitor': monitor, 'window_sets': len(rows)}
        if onset is None:
            table = _cross_point_step_numbers(rows, torque_phases=phases)
            res['steps'] = {k: {q: (float(np.percentile(v, 50)), float(np.percentile(v, 95)), float(max(v)), len(v))
                                for q, v in acc.items() if v} for k, acc in table.items()}
            for key in sorted(table, key=lambda k: (k[0], k[1], k[2])):
                if key[1] == 'bins' and key[2] not in (0, 1, 2, 4, 8, 16, 32):
                    continue
                acc = table[key]
                print(f'   [cross-point] {bag} {key[0]}, {key[2]} {key[1]} apart: cross |shift| '
                      f'{_percentiles(acc["cross"])}; spread {_percentiles(acc["spread"])}; absolute |factor| '
                      f'{_percentiles(acc["absolute"])}', flush=True)
        for label, spread in (('one factor (spread ≤ 3.3 dB)', CROSS_POINT_SPREAD_DB), ('shift alone', None)):
            found, judged = _cross_point_tried(rows, spread_db=spread)
            after = [f for f in found if onset is not None and f[0] - 1.0 >= onset]
            on_point = [f for f in after if f[2] == POINT]
            n_after = sum(1 for r in rows if onset is not None and r[0] - 1.0 >= onset)
            res[label] = {'findings': len(found), 'sets': len(rows), 'after_onset_on_point': len(on_point),
                          'sets_after_onset': n_after,
                          'before_onset_or_elsewhere': len(found) - len(on_point),
                          'first_on_point_s': on_point[0][0] if on_point else None,
                          'judged_cells': int(np.count_nonzero(judged)) if judged is not None else 0}
            print(f'   [cross-point] {bag} tried rule, {label}: {len(found)} findings over {len(rows)} window sets; '
                  f'on {POINT} in {len(on_point)}/{n_after} sets wholly after the onset (first '
                  f'{res[label]["first_on_point_s"]}); elsewhere or before {len(found) - len(on_point)}; judged cells '
                  f'{res[label]["judged_cells"]}', flush=True)
        floor = _cross_point_floor(rows)
        res['floor_db'] = {p: (float(np.min(v)), float(np.max(v))) for p, v in floor.items()}
        after_floor = _cross_point_floor([r for r in rows if onset is not None and r[0] - 1.0 >= onset])
        res['floor_db_after_onset'] = {p: (float(np.min(v)), float(np.max(v))) for p, v in after_floor.items()}
        print(f'   [cross-point] {bag} high-frequency floor against the median of the other points (dB, over the '
              f'axes the largest): ' + '; '.join(f'{p} {lo:+.1f} … {hi:+.1f}' for p, (lo, hi) in res['floor_db'].items())
              + ('; wholly after the onset: ' + '; '.join(f'{p} {lo:+.1f} … {hi:+.1f}' for p, (lo, hi)
                                                        in res['floor_db_after_onset'].items()) if onset else ''),
              flush=True)
        out[bag] = res
    return out


def _cross_point_floor(rows):
    """Per point, over window sets [(t, rpm, {point: levels})] with a speed: its high-frequency floor
    (``_levels``) against the median of the other points' on the same axis, dB, the largest of the
    three axes; {point: [dB per set]}."""
    out = {}
    for _, rpm, lv in rows:
        if not rpm > 0:
            continue
        names = sorted(lv)
        hf = np.array([20 * np.log10(np.maximum(lv[p][1], 1e-300)) for p in names])
        for i, p in enumerate(names):
            out.setdefault(p, []).append(float(np.max(hf[i] - np.median(np.delete(hf, i, axis=0), axis=0))))
    return out



def _without_cross_point_noise():
    """The monitor of f235b7c for the noise rule (no judgement across points where a window's speed
    has no reference): ``cross_point_noise`` patched out of the session."""
    from unittest import mock

    from loco_vib.monitor import session
    return mock.patch.object(session, 'cross_point_noise', lambda *a, **k: {})


CROSS_NOISE_RULES = {'after': None, 'before (f235b7c)': _without_cross_point_noise}
CROSS_NOISE_OPS = OPERATING_POINTS + [CROSS_POINT_OPS[-1]]       # and the ramp from 30 rpm


def run_cross_noise_operating(ops=None, trials=2, rules=None):
    """The cross-point noise judgement on the operating axis (CROSS_NOISE_OPS, or ``ops``), before
    and after on the same records and seeds: per operating point the ``extra_noise_m_s2`` 1.0 row
    (``_fault_row``: detection, delay, wrong-point rate; the healthy windows before its onset, every
    point, with a finding) and, on the ramps (where windows lack a reference), the OP_MECHANICAL
    faults' windows with a noise or any sensor finding (``_mechanical_findings``). Returns
    {op: {rule: {...}}}."""
    from contextlib import nullcontext
    rules = CROSS_NOISE_RULES if rules is None else rules
    out = {}
    for op in ops or CROSS_NOISE_OPS:
        cfg, sim, blocks, healthy = _record(op=op)
        mech = {m: _record(m, op) for m in OP_MECHANICAL} if op[3] else {}
        out[op[0]] = {}
        for name, factory in rules.items():
            with factory() if factory else nullcontext():
                findings = {}
                row, n_healthy, n_flagged = _fault_row(cfg, sim, blocks, 'extra_noise_m_s2', 1.0, f' [{op[0]}; {name}]',
                                                       trials, False, findings)
                rr = {'noise_row': row, 'healthy_windows': n_healthy, 'healthy_flagged': n_flagged,
                      'healthy_findings': findings, 'mechanical': {}}
                for (parameter, value), rec in mech.items():
                    counts = _mechanical_findings(*rec, trials)
                    rr['mechanical'][parameter] = counts
                    print(f'   [{op[0]}; {name}] {parameter}={value}: windows with a noise finding '
                          f'{sum(c["findings"].get("noise", 0) for c in counts.values())}, any sensor finding '
                          f'{sum(c["any"] for c in counts.values())} of {sum(c["windows"] for c in counts.values())} '
                          f'(4 points) {[c["findings"] for c in counts.values()]}', flush=True)
            print(f'   [{op[0]}; {name}] healthy windows with a sensor finding: {n_flagged}/{n_healthy} {findings}',
                  flush=True)
            out[op[0]][name] = rr
    return out



# -- the transmissibility round (n35): gain judged across points by frequency, where no bin has a reference --
def _without_transfer_gain():
    """The monitor of e2ad42c for the gain rule (nothing judged where a window's speed has no reference):
    ``TransferGainCheck.check`` patched to find nothing."""
    from unittest import mock

    from loco_vib.monitor import transfer_check
    return mock.patch.object(transfer_check.TransferGainCheck, 'check', lambda self, *a, **k: {})


TRANSFER_RULES = {'after': None, 'before (e2ad42c)': _without_transfer_gain}
# the two ramps of the operating table and the ramp from 30 rpm (the start of acceleration_run)
TRANSFER_OPS = [OPERATING_POINTS[6], OPERATING_POINTS[7], CROSS_POINT_OPS[-1]]


def _recording_point_shifts(sink):
    """A context in which every ``transfer_check.pair_shifts`` the monitor computes is appended to
    ``sink`` as its ``point_shifts`` {point: (own dB, others dB, agreeing share, pairs)}."""
    from unittest import mock

    from loco_vib.monitor import transfer_check
    pair_shifts = transfer_check.pair_shifts

    def recording(*a, _orig=pair_shifts, **k):
        out = _orig(*a, **k)
        sink.append(transfer_check.point_shifts(out))
        return out
    return mock.patch.object(transfer_check, 'pair_shifts', recording)


def _shift_summary(sink):
    """Largest |own shift| (dB), largest 'others' and smallest agreeing share over recorded
    ``point_shifts``, and how many (set, point) entries."""
    v = [x for d in sink for x in d.values()]
    if not v:
        return None
    return {'own_db_max': max(abs(x[0]) for x in v), 'others_db_max': float(np.nanmax([x[1] for x in v])),
            'agreeing_min': min(x[2] for x in v), 'n': len(v)}


def _gain_counts(rows, onset_s, point=POINT):
    """From ``_trial`` (or analyze) rows {point: [(t_end s, SensorStatus, bands)]}: the windows on
    ``point`` lying wholly after the onset, those with a gain finding, the first such time, the windows
    of the other points after the onset with any finding, and the windows before the onset (every
    point) with any finding."""
    after = [(t, st) for t, st, b in rows[point] if b is not None and t - 1.0 >= onset_s]
    gained = [t for t, st in after if 'gain' in st.faults]
    first = min((t for t, st, _ in rows[point] if t >= onset_s and 'gain' in st.faults), default=None)
    wrong = [(p, t, st.faults) for p, rs in rows.items() if p != point for t, st, b in rs
             if b is not None and t >= onset_s and st.faults]
    before = [(p, t, st.faults) for p, rs in rows.items() for t, st, b in rs if b is not None and t < onset_s and st.faults]
    return {'after': len(after), 'gain_after': len(gained), 'first_s': first, 'wrong': wrong, 'before_onset': before}


def run_transfer_gain_operating(ops=None, seeds=(100, 101), rules=None):
    """The transmissibility gain rule on the ramps (TRANSFER_OPS, or ``ops``), before and after on the
    same records and chain seeds: per rule a healthy run per seed (every window of every point: those
    with a finding), gain 0.5 and 2.0 on POINT from ONSET_S (``_gain_counts``: P_detect, the first
    finding's delay, the share of the windows wholly after the onset found), and on the ramps with a
    rate the OP_MECHANICAL faults' windows with a sensor finding (``_mechanical_findings``, its own
    seeds 200…); with 'after' also the rule's quantities on the healthy runs (``_shift_summary``).
    Returns {op: {rule: {...}}}."""
    from contextlib import nullcontext
    rules = TRANSFER_RULES if rules is None else rules
    out = {}
    for op in ops or TRANSFER_OPS:
        cfg, sim, blocks, healthy = _record(op=op)
        mech = {m: _record(m, op) for m in OP_MECHANICAL} if op in OPERATING_POINTS else {}
        out[op[0]] = {}
        for name, factory in rules.items():
            rr = {'healthy': [], 'gain': {}, 'mechanical': {}}
            sink = []
            with factory() if factory else _recording_point_shifts(sink):
                for seed in seeds:
                    rows = _trial(cfg, sim, blocks, healthy, healthy, seed, True, sim.points)
                    rr['healthy'].append((sum(b is not None for rs in rows.values() for _, _, b in rs),
                                          [(p, t, st.faults) for p, rs in rows.items() for t, st, b in rs
                                           if b is not None and st.faults]))
                rr['healthy_shifts'] = _shift_summary(sink)
                for value in (0.5, 2.0):
                    rr['gain'][value] = [_gain_counts(_trial(cfg, sim, blocks, healthy,
                                                             _sensor_fault(healthy, 'gain', value), seed, True,
                                                             sim.points), ONSET_S) for seed in seeds]
                for (parameter, value), rec in mech.items():
                    rr['mechanical'][parameter] = _mechanical_findings(*rec, len(seeds))
            out[op[0]][name] = rr
            n_h = sum(n for n, _ in rr['healthy'])
            f_h = [f for _, fs in rr['healthy'] for f in fs]
            print(f'   [transfer; {op[0]}; {name}] healthy windows with a finding {len(f_h)}/{n_h} {f_h[:6]}; '
                  f'rule quantities on the healthy runs {rr["healthy_shifts"]}', flush=True)
            for value, trials in rr['gain'].items():
                found = [c for c in trials if c['first_s'] is not None]
                print(f'   [transfer; {op[0]}; {name}] gain {value}: P_detect {len(found)}/{len(trials)}, delay median '
                      f'{np.median([c["first_s"] - ONSET_S for c in found]) if found else None} s, windows wholly after '
                      f'the onset with gain {sum(c["gain_after"] for c in trials)}/{sum(c["after"] for c in trials)}; '
                      f'other points after the onset with a finding {sum(len(c["wrong"]) for c in trials)} '
                      f'{[w for c in trials for w in c["wrong"]][:4]}; before the onset '
                      f'{sum(len(c["before_onset"]) for c in trials)}', flush=True)
            for parameter, counts in rr['mechanical'].items():
                print(f'   [transfer; {op[0]}; {name}] {parameter}: windows with a sensor finding '
                      f'{sum(c["any"] for c in counts.values())}/{sum(c["windows"] for c in counts.values())} '
                      f'{ {p: c["findings"] for p, c in counts.items() if c["findings"]} }', flush=True)
    return out


def run_transfer_gain_drive_cycle(bags, rules=None, baseline_windows=DRIVE_CYCLE_BASELINE_WINDOWS):
    """The transmissibility gain rule on recorded drive cycles, ``bags`` [(bag, gain onset s on POINT,
    or None for a healthy one)], through ``analyze_bag`` (the path of ``loco-vib analyze
    --baseline-windows 4``), before and after (TRANSFER_RULES): per bag and rule the windows with a
    finding (by name and point; on a faulty bag those before the onset and those on the other
    points), and for a fault ``_gain_counts`` on POINT; with 'after' on a healthy bag the rule's
    quantities (``_shift_summary``). Returns {bag: {rule: {...}}}."""
    from contextlib import nullcontext

    from loco_vib.monitor import MonitorSettings
    from loco_vib.monitor.bag_analysis import analyze_bag
    rules = TRANSFER_RULES if rules is None else rules
    out = {}
    for bag, onset in bags:
        out[bag] = {}
        for name, factory in rules.items():
            sink = []
            with factory() if factory else _recording_point_shifts(sink):
                res = analyze_bag(bag, settings=MonitorSettings(baseline_windows=baseline_windows))
            rows = {p: [(t, st, True) for t, st in e['sensor']] for p, e in res.items()}
            findings = {}
            for p, rs in rows.items():
                for t, st, _ in rs:
                    for f in st.faults:
                        key = (p, f, 'after onset' if onset is not None and t >= onset else 'before onset')
                        findings[key] = findings.get(key, 0) + 1
            rr = {'windows': {p: len(rs) for p, rs in rows.items()}, 'findings': findings}
            if onset is not None:
                rr['gain'] = _gain_counts(rows, onset)
            rr['shifts'] = _shift_summary(sink) if onset is None else None     # a faulty bag's carry the gain
            out[bag][name] = rr
            g = rr.get('gain')
            print(f'   [transfer; {bag}; {name}] windows {rr["windows"]}; findings {findings}' +
                  (f'; gain on {POINT}: windows wholly after the onset {g["gain_after"]}/{g["after"]}, first '
                   f'{g["first_s"]} s' if g else '') + f'; rule quantities {rr["shifts"]}', flush=True)
    return out


if __name__ == '__main__':
    import sys
    if sys.argv[1:] == ['operating']:
        run_operating_points()
    elif sys.argv[1:2] == ['drive']:
        run_drive_cycle(sys.argv[2:], TRIED_RULES)
    elif sys.argv[1:] == ['transfer']:
        run_transfer_gain_operating()
    elif sys.argv[1:2] == ['transfer-drive']:
        # transfer-drive BAG[@ONSET_S] …: acceleration_run bags, healthy or with a gain on POINT from ONSET_S
        run_transfer_gain_drive_cycle([(b.split('@')[0], float(b.split('@')[1]) if '@' in b else None)
                                       for b in sys.argv[2:]])
    elif sys.argv[1:] == ['cross-noise']:
        run_cross_noise_operating()
    elif sys.argv[1:2] == ['cross']:
        # cross [BAG[@ONSET_S] …]: the FE records, then each drive-cycle bag (with a fault from ONSET_S)
        run_cross_point_records()
        run_cross_point_drive_cycle([(b.split('@')[0], float(b.split('@')[1]) if '@' in b else None)
                                     for b in sys.argv[2:]])
    else:
        run()
