"""Displaced samples at the integrator's re-basings along a low-speed ramp (README, Known limits; docs/known_limits.md).

The first 10 s of ``acceleration_run`` (standstill, then 60 rpm/s from 2 s: 0 -> 480 rpm), seed 1, on the
model's own accelerations (what the ``ideal`` sensor chain passes on unchanged), for the 12 axes of the
four measurement points. A displaced sample is what the sensor check's ``spikes`` rule counts
(monitor.sensor_check.spike_count: |r| above spike_k window σ of the second difference r in the check's
1-s window, the one-sample pattern ``displaced_sample``, above spike_k local σ); the count is per axis and
window, summed, and the samples are matched against the re-basing times (a re-basing acts at a block
start). Two simulators in the same run: the creep damping following the true speed (the default,
``creep_follows_speed``) and held at the basis speed (before).
"""
import numpy as np

from loco_vib.config import default_config_path, load_config
from loco_vib.monitor.sensor_check import SensorCheckSettings, displaced_sample, local_sigma, \
    second_difference_outliers, SPIKE_LOCAL_HALF_WIDTH
from loco_vib.sim.integrator import TransmissionSimulator
from loco_vib.sim.run import scenario_settings, start_run
from loco_vib.sim.scenario import ScenarioPlayer, load_scenario

DURATION_S = 10.0
BLOCK = 1000
SEED = 1


def scenario_record(sim, scenario, duration_s=DURATION_S, block=BLOCK, seed=SEED):
    """(accelerations (n, 12) of sim.points' axes, sample indices at which a basis was installed, the
    number of modes kept before and after each) of the first ``duration_s`` of ``scenario`` played as
    run_offline plays it."""
    player = ScenarioPlayer(scenario, sim.settings, sim.sample_rate_hz, block)
    start_run(sim, player, seed)
    acc, rebased, modes = [], [], []
    for k in range(int(round(duration_s * sim.sample_rate_hz / block))):
        new = scenario_settings(player, k, sim.settings) if k else None
        if new is not None:
            sim.apply_settings(new)
        before = sim._basis
        blk = sim.step_block(block)
        if sim._basis is not before:
            rebased.append(k * block)
            modes.append((len(before['lam']), len(sim._basis['lam'])))
        acc.append(np.hstack([blk.accel[p] for p in sim.points]))
    return np.vstack(acc), np.array(rebased, dtype=int), modes


def displaced_samples(acc, fs, window_s=1.0, k=None):
    """[(axis, sample, |r|, |r| / local σ)] of the sensor check's spikes rule on each axis of acc (n, axes),
    window by window (the check's 1-s windows)."""
    k = SensorCheckSettings().spike_k if k is None else k
    w = int(round(window_s * fs))
    found = []
    for axis in range(acc.shape[1]):
        for start in range(0, acc.shape[0] - w + 1, w):
            r, _, cand = second_difference_outliers(acc[start:start + w, axis], k)
            for i in cand:
                loc = local_sigma(r, i, SPIKE_LOCAL_HALF_WIDTH)
                if displaced_sample(r, i) and abs(r[i]) > k * loc:
                    found.append((axis, start + int(i), float(abs(r[i])), float(abs(r[i]) / loc)))
    return found


def run():
    cfg = load_config(default_config_path())
    scenario = load_scenario('config/scenarios/acceleration_run.yaml')
    rows = []
    for label, follows in (('creep damping at the true speed (default)', True),
                           ('creep damping held at the basis speed (before)', False)):
        sim = TransmissionSimulator(cfg, creep_follows_speed=follows)
        acc, rebased, modes = scenario_record(sim, scenario)
        fs = sim.sample_rate_hz
        axes = [f'{p}.{a}' for p in sim.points for a in 'xyz']
        found = displaced_samples(acc, fs)
        at_rebasing = [f for f in found if np.min(np.abs(rebased - f[1]), initial=10 ** 9) <= 1]
        by_point = {p: sum(1 for f in found if axes[f[0]].startswith(p + '.')) for p in sim.points}
        row = {'variant': label, 'displaced_samples': len(found), 'at_rebasing': len(at_rebasing),
               'by_point': by_point, 're_basings': len(rebased),
               'times_s': [round(f[1] / fs, 4) for f in found],
               'largest_m_s2': max((f[2] for f in found), default=0.0),
               'largest_local_sigma': max((f[3] for f in found), default=0.0)}
        rows.append(row)
        print(f"   {label}: {len(found)} displaced samples on the 12 axes in {DURATION_S:g} s of acceleration_run "
              f"({len(at_rebasing)} within a sample of one of {len(rebased)} re-basings; by point "
              + ', '.join(f'{p} {n}' for p, n in by_point.items())
              + (f"; {min(row['times_s']):.2f}-{max(row['times_s']):.2f} s, up to {row['largest_m_s2']:.2g} m/s², "
                 f"{row['largest_local_sigma']:.0f} local σ" if found else '') + ')')
    return rows


if __name__ == '__main__':
    run()
