"""Re-basing along a low-speed ramp: the creep damping follows the true speed, so nothing jumps at a switch.

The Kalker creep damping (coefficient / rolling speed) is stiff below ~500 rpm: the wheels' creep motion
settles within one 50 µs sample. A basis holds it at the basis speed; the kernel's creep channels carry
the difference to the true speed (integrator._creep_offsets). Held at the basis speed instead
(creep_follows_speed=False, the method before), each re-basing left one displaced sample on the wheels.
"""
import numpy as np
import pytest

from loco_vib.config import default_config_path, load_config
from loco_vib.monitor.sensor_check import SensorCheckSettings, SPIKE_LOCAL_HALF_WIDTH, displaced_sample, \
    local_sigma
from loco_vib.sim.integrator import TransmissionSimulator

FS = 20000.0
BLOCK = 200


@pytest.fixture(scope='module')
def cfg():
    return load_config(default_config_path())


def _low_speed_ramp(cfg, seconds=0.3, rate=1000.0, **kw):
    """150 rpm settled, then towards 400 rpm at ``rate`` rpm/s under 4500 N·m: (accelerations (n, 12),
    [(sample index, whether the kept modes are as many after as before)] of the re-basings, axis names)."""
    sim = TransmissionSimulator(cfg, seed=1, **kw)
    sim.apply_settings(sim.settings.updated(speed_rpm=150.0, torque_nm=4500.0))
    sim.reset()
    sim.step_block(2000)
    sim.apply_settings(sim.settings.updated(speed_rpm=400.0, speed_ramp_rpm_per_s=rate))
    acc, rebased = [], []
    for k in range(int(seconds * FS / BLOCK)):
        before = sim._basis
        blk = sim.step_block(BLOCK)
        if sim._basis is not before:
            rebased.append((k * BLOCK, len(before['lam']) == len(sim._basis['lam'])))
        acc.append(np.hstack([blk.accel[p] for p in sim.points]))
    return np.vstack(acc), rebased, [f'{p}.{a}' for p in sim.points for a in 'xyz']


def _displaced_at(x, samples, k):
    """[(sample, |r| / local σ)] of the samples (±1) that the sensor check's spikes pattern finds in x."""
    r = np.zeros_like(x)
    r[1:-1] = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    found = []
    for i0 in samples:
        for i in (i0 - 1, i0, i0 + 1):
            ratio = abs(r[i]) / local_sigma(r, i, SPIKE_LOCAL_HALF_WIDTH)
            if 7 <= i < len(x) - 7 and displaced_sample(r, i) and ratio > k:
                found.append((i, round(float(ratio), 1)))
    return found


@pytest.mark.parametrize('follows', [True, False])
def test_no_displaced_sample_on_the_wheels_at_a_low_speed_rebasing(cfg, follows):
    """Through 150-400 rpm (15 re-basings), no wheel axis has the one-displaced-sample pattern of the
    sensor check's spikes rule (neighbours at −r/2, above k = 12 local σ) at a re-basing. With the creep
    damping held at the basis speed it had 9 at these (18-100 local σ, the README's Known limits).
    That includes the re-basing at which a mode enters the kept set (106 -> 107 modes): before the
    entering mode took over its quasi-static share from the static correction (_static_handover), its
    sample was displaced by 0.049 m/s², 13.8 local σ."""
    acc, rebased, axes = _low_speed_ramp(cfg, creep_follows_speed=follows)
    assert len(rebased) >= 10
    assert any(not same for _, same in rebased), 'no re-basing changed the kept modes'
    at = [i for i, _ in rebased if i >= 10]
    k = SensorCheckSettings().spike_k
    found = {a: _displaced_at(acc[:, i], at, k) for i, a in enumerate(axes) if a.startswith('wheel')}
    hits = {a: f for a, f in found.items() if f}
    if follows:
        assert not hits, f'displaced samples at re-basings: {hits}'
    else:                                    # the method before: the test finds what it is meant to find
        assert sum(len(f) for f in hits.values()) >= 5


def test_the_creep_damping_follows_the_true_speed_between_rebasings(cfg):
    """Second method: re-basing at every 1 % of speed keeps the basis speed (creep and gyroscopic terms)
    within 0.5 % of the true speed. With the default step (5 %) and bases 20 % apart (the basis up to 10 %
    off) the wheels' accelerations with the creep damping at the true speed are 8.6 and 5.7 times closer
    to it than held at their basis speed (relative RMS 0.025 % against 0.22 %, 0.067 % against 0.38 %):
    the creep channels carry the difference with the right size and sign. 40 % apart the explicit part is
    clipped at MAX_CREEP_OFFSET (unclipped, 20 % of the stiff creep damping made a transient of 3 times
    the signal) and is still 3 times closer."""
    fine, _, axes = _low_speed_ramp(cfg, seconds=0.2, rebasis_fraction=0.01)
    wheels = [i for i, a in enumerate(axes) if a.startswith('wheel')]

    def error(fraction, **kw):
        coarse, rebased, _ = _low_speed_ramp(cfg, seconds=0.2, rebasis_fraction=fraction, **kw)
        d = coarse[:, wheels] - fine[:, wheels]
        return np.sqrt((d ** 2).mean()) / np.sqrt((fine[:, wheels] ** 2).mean()), len(rebased)

    for fraction, factor in ((0.05, 0.3), (0.2, 0.3), (0.4, 0.5)):
        follows, n_follows = error(fraction)
        held, n_held = error(fraction, creep_follows_speed=False)
        assert n_follows == n_held >= 2
        assert follows < factor * held, (fraction, follows, held)


@pytest.mark.slow
def test_low_speed_ramp_against_the_models_own_equations_with_the_true_speeds_creep(cfg):
    """The independent reference (LSODA on model/dynamics.py, the creep and gyroscopic damping of the true
    speed at each moment, no kernel code) on a 200 -> 300 rpm ramp at 2000 rpm/s, 30 ms, three re-basings
    (about a minute for the reference). Relative RMS error of the 12 accelerations after 10 ms: 0.16 % at
    most with the creep damping following the true speed; held at the basis speed the wheels' lateral axes
    were 12.4 % and 12.7 % off. Bounds 1 % and 5 %."""
    from loco_vib.sim.reference import reference_accelerations, relative_rms_error
    w0, w1, rate, duration, block = 200.0, 300.0, 2000.0, 0.03, 100

    def fresh(**kw):
        sim = TransmissionSimulator(cfg, seed=5, **kw)
        sim.apply_settings(sim.settings.updated(speed_rpm=w0))
        sim.reset()
        return sim
    ref, _ = reference_accelerations(fresh(), duration, method='LSODA', rtol=1e-6, atol_disp=1e-11, atol_vel=1e-8,
                                     target_rpm=w1, ramp_rpm_per_s=rate)
    errors = {}
    for follows in (True, False):
        sim = fresh(creep_follows_speed=follows)
        sim.apply_settings(sim.settings.updated(speed_rpm=w1, speed_ramp_rpm_per_s=rate))
        bases = {id(sim._basis)}
        acc = []
        for _ in range(int(round(duration * FS / block))):
            blk = sim.step_block(block)
            bases.add(id(sim._basis))
            acc.append(np.hstack([blk.accel[p] for p in sim.points]))
        assert len(bases) >= 3
        errors[follows] = relative_rms_error(np.vstack(acc), ref, skip=int(0.01 * FS))
    assert errors[True].max() <= 0.01, f'relative RMS errors {np.round(100 * errors[True], 3)} %'
    assert errors[False].max() >= 0.05, f'relative RMS errors {np.round(100 * errors[False], 3)} %'


def _outputs_now(sim):
    """The output accelerations (m/s²) the simulator's current state gives: Re(Ca z) + Da r (r the newest residual)."""
    kern = sim._basis['kernel']
    return np.real((kern[15].astype(float) + 1j * kern[16]) @ sim._z) + kern[17] @ sim._rh[0]


def test_the_outputs_do_not_jump_when_a_mode_enters_the_kept_set(cfg):
    """The accelerations of one instant do not depend on the basis that holds the state: at each re-basing of
    the 150 -> 400 rpm ramp they agree before and after the install to 0.01 m/s² on all 12 axes, the re-basing
    at which an overdamped creep mode enters the kept set (106 -> 107 modes) included. Before the entering mode
    took over its quasi-static share from the static correction (_static_handover) they jumped by 0.049 m/s²
    there (the mode started at 0 and relaxed within its 17 µs), elsewhere by 0.0001-0.0018 m/s²; now 0.0022 at
    most (what the state loses to the modes left out at the new speed)."""
    sim = TransmissionSimulator(cfg, seed=1)
    sim.apply_settings(sim.settings.updated(speed_rpm=150.0, torque_nm=4500.0))
    sim.reset()
    sim.step_block(2000)
    sim.apply_settings(sim.settings.updated(speed_rpm=400.0, speed_ramp_rpm_per_s=1000.0))
    jumps = []
    for _ in range(15):
        sim._apply_pending()
        before, a0 = sim._basis, _outputs_now(sim)
        sim._update_basis(BLOCK)
        if sim._basis is not before:
            jumps.append((len(before['lam']) != len(sim._basis['lam']), float(np.abs(_outputs_now(sim) - a0).max())))
        sim.step_block(BLOCK)
    assert any(changed for changed, _ in jumps), 'no re-basing changed the kept modes'
    assert max(j for _, j in jumps) < 0.01, jumps
