"""Nonlinear time integration: accuracy against solve_ivp, the paper's spectral results, robustness."""
import copy
import math

import numpy as np
import pytest
from scipy.signal import hilbert, butter, sosfiltfilt

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.block import IntegratorDiverged
from loco_vib.sim.integrator import TransmissionSimulator
from loco_vib.sim.kernel import residual
from loco_vib.model.static import solve_static
from loco_vib.sim.reference import reference_accelerations, relative_rms_error

FS = 20000.0
# order 2 while the teeth are apart (non-smooth force), and such blocks are redone at half the step (issue 16).
# Against the independent reference (the model's own equations, LSODA rtol 1e-7) the worst of the 12 accelerations
# is 4.3 % (5.9 % with 2 fixed substeps before the mesh split; 40 % with 1 substep and no redo); against the
# kernel's own residual it was under 3 %. An open accuracy gap of the rattle case, see README.
ACCURACY_WITH_RATTLE = 0.08


@pytest.fixture(scope='module')
def cfg():
    return load_config(default_config_path())


def _run(cfg, seconds, **changes):
    sim = TransmissionSimulator(cfg, seed=3)
    sim.apply_settings(sim.settings.updated(**changes))
    sim.reset()
    blocks = [sim.step_block(1000) for _ in range(int(round(seconds * FS / 1000)))]
    acc = {p: np.vstack([b.accel[p] for b in blocks]) for p in sim.points}
    return sim, blocks, acc


def _spectrum(x, fs=FS):
    x = x - x.mean()
    w = np.hanning(len(x))
    X = np.abs(np.fft.rfft(x * w)) * 2 / w.sum()
    return np.fft.rfftfreq(len(x), 1 / fs), X


@pytest.fixture(scope='module')
def run_3200(cfg):
    return _run(cfg, 1.0, speed_rpm=3200.0, **{'excitation.random_force_n': 0.0})


def test_mesh_frequency_peak_and_harmonics_at_3200_rpm(run_3200):
    sim, _, acc = run_3200
    f, X = _spectrum(acc['bearing_left'][2000:, 2])           # vertical, start-up transient dropped
    df = f[1] - f[0]
    fm = 14 * 3200 / 60                                       # z1·n1/60 = 746.7 Hz (paper §4)
    assert abs(f[np.argmax(X)] - fm) <= df
    for h in (2, 3):                                          # harmonics stand out of the floor
        band = (f > h * fm - 3 * df) & (f < h * fm + 3 * df)
        floor = np.median(X[(f > h * fm - 100) & (f < h * fm + 100)])
        assert X[band].max() > 10 * floor


@pytest.fixture(scope='module')
def run_1600(cfg):
    return _run(cfg, 1.0, speed_rpm=1600.0, **{'excitation.random_force_n': 0.0})


def _mesh_lines(x, rpm, orders=(1, 2, 3)):
    """Amplitudes of the mesh harmonics h·z1·n/60 and their ratio to the median of the 100 Hz–5 kHz floor."""
    f, X = _spectrum(x[2000:])
    fm = 14 * rpm / 60
    lines = np.array([X[np.argmin(np.abs(f - h * fm)) - 1:np.argmin(np.abs(f - h * fm)) + 2].max() for h in orders])
    return lines, lines / np.median(X[(f > 100) & (f < 5000)])


def test_mesh_fundamental_and_multiples_at_both_speeds(run_1600, run_3200):
    """Paper §4 figure 8 (bearing node, 3200 and 1600 rpm): the mesh frequency and its multiples are present
    at both speeds. (The paper's 'smaller at 3200 rpm' and the wheel's energy at 2× mesh, figure 10, depend on
    where the calibrated modes sit against the mesh harmonics; two Table 1 calibrations that are both exact give
    opposite answers, so they are not asserted: README, "The paper".)"""
    for rpm, (_, _, acc) in ((1600, run_1600), (3200, run_3200)):
        _, over_floor = _mesh_lines(acc['bearing_left'][:, 2], rpm)
        assert np.all(over_floor > 10) and over_floor[0] > 1000, (rpm, over_floor)   # 1×, 2×, 3× mesh stand out


def test_wheel_vibrates_more_than_bearing(run_3200):
    _, _, acc = run_3200
    rms = {p: np.sqrt(np.mean(a[2000:, 2] ** 2)) for p, a in acc.items()}
    assert rms['wheel_left'] > rms['bearing_left']            # paper §4.1
    assert rms['wheel_right'] > rms['bearing_right']


def test_random_force_raises_bearing_resonance_band(cfg, run_3200):
    sim, _, quiet = run_3200
    _, _, noisy = _run(cfg, 1.0, speed_rpm=3200.0, **{'excitation.random_force_n': 500.0})
    # the bearing (axle box) natural frequency from the modal model: the rotor mode where the box moves most
    from loco_vib.analysis.modal import modal_analysis
    modes = modal_analysis(sim.model, 3200 * math.pi / 30, count=80)
    dof = sim.model.dof('bearing_left', 'z')
    box = max((m for m in modes if 500 < m.frequency_hz < 3000), key=lambda m: abs(m.shape[dof]))
    fb = box.frequency_hz
    f, Xq = _spectrum(quiet['bearing_left'][2000:, 2])
    _, Xn = _spectrum(noisy['bearing_left'][2000:, 2])
    mesh = [h * 14 * 3200 / 60 for h in range(1, 8)]
    band = (np.abs(f - fb) < 0.1 * fb) & np.all([np.abs(f - m) > 15 for m in mesh], axis=0)
    gain_bearing = np.sqrt(np.mean(Xn[band] ** 2) / np.mean(Xq[band] ** 2))
    gain_wheel = np.sqrt(np.mean(noisy['wheel_left'][2000:, 2] ** 2) / np.mean(quiet['wheel_left'][2000:, 2] ** 2))
    assert gain_bearing > 3.0                                 # a band appears around the box resonance
    rms_gain_bearing = np.sqrt(np.mean(noisy['bearing_left'][2000:, 2] ** 2)
                               / np.mean(quiet['bearing_left'][2000:, 2] ** 2))
    assert rms_gain_bearing > gain_wheel                      # the wheel changes less (paper §4.2)


def test_outer_race_defect_gives_bpfo_in_envelope(cfg):
    sim, blocks, acc = _run(cfg, 1.0, speed_rpm=3200.0,
                            **{'excitation.random_force_n': 0.0, 'fault.bearing_left.outer_race_depth_mm': 0.1})
    bc = next(b for b in sim.model.bearings if b.name == 'bearing_left')
    f_axle = 3200 / 60 * 14 / 63
    bpfo = bc.rollers * bc.cage_ratio() * f_axle              # N·FTF (outer race stationary)
    x = acc['bearing_left'][2000:, 2]
    sos = butter(4, [800, 4000], btype='band', fs=FS, output='sos')
    env = np.abs(hilbert(sosfiltfilt(sos, x))) ** 2
    f, E = _spectrum(env)
    i = np.argmin(np.abs(f - bpfo))
    floor = np.median(E[(f > 20) & (f < 400)])
    assert E[i - 1:i + 2].max() > 10 * floor
    assert any(fl['kind'] == 'outer_race_depth_mm' and fl['point'] == 'bearing_left' for fl in blocks[-1].faults)


@pytest.mark.parametrize('precision', ['float32', 'float64'])
def test_same_seed_same_samples_and_blocks_join_without_jump(cfg, precision):
    a = TransmissionSimulator(cfg, seed=11, precision=precision)
    b = TransmissionSimulator(cfg, seed=11, precision=precision)
    xa = np.vstack([a.step_block(500).accel['bearing_left'] for _ in range(4)])
    xb = np.vstack([b.step_block(500).accel['bearing_left'] for _ in range(4)])
    np.testing.assert_array_equal(xa, xb)                     # same seed, same settings: the same samples
    d = TransmissionSimulator(cfg, seed=11, precision=precision)
    xd = d.step_block(2000).accel['bearing_left']             # another block partition: rounding only
    # rounding of the modal arithmetic: float32 keeps about 7 digits of the signal's scale
    scale = max(1e-9, 100 * np.finfo(precision).eps) * np.abs(xb).max()
    np.testing.assert_allclose(xd, xb, rtol=1e-6, atol=scale)
    c = TransmissionSimulator(cfg, seed=12, precision=precision)
    xc = c.step_block(2000).accel['bearing_left']
    assert not np.allclose(xc, xb)


def test_setting_change_takes_effect_next_block_without_jump(cfg):
    sim = TransmissionSimulator(cfg, seed=1)
    b0 = sim.step_block(1000)
    sim.apply_settings(sim.settings.updated(speed_rpm=2800.0, speed_ramp_rpm_per_s=2000.0))
    b1 = sim.step_block(1000)
    w = b1.shaft_speed_rad_s['motor_shaft']
    assert w[0] == pytest.approx(3200 * math.pi / 30)         # ramps from where it was
    assert w[-1] == pytest.approx((3200 - 2000 * 999 / 20000) * math.pi / 30, rel=1e-6)
    x = np.concatenate([b0.accel['wheel_left'][:, 2], b1.accel['wheel_left'][:, 2]])
    step = np.abs(np.diff(x))
    assert step[999] < 5 * np.percentile(step, 99)            # no discontinuity at the block boundary
    assert b1.t0_s == pytest.approx(0.05)


def _ramp_run(cfg, **kw):
    """1 s with a 3200 → 2900 rpm ramp at 500 rpm/s: (bearing_left vertical, per-block (t0, true, basis speed))."""
    sim = TransmissionSimulator(cfg, seed=4, **kw)
    sim.apply_settings(sim.settings.updated(speed_rpm=2900.0, speed_ramp_rpm_per_s=500.0))
    x, track = [], []
    for _ in range(20):
        blk = sim.step_block(1000)
        x.append(blk.accel['bearing_left'][:, 2])
        track.append((blk.t0_s, blk.shaft_speed_rad_s['motor_shaft'][0], sim._basis['speed']))
    return np.concatenate(x), np.array(track)


def test_ramp_bases_follow_the_speed_within_half_a_step_and_runs_are_reproducible(cfg):
    rpm = math.pi / 30
    x1, tr1 = _ramp_run(cfg)
    x2, _ = _ramp_run(cfg)
    np.testing.assert_array_equal(x1, x2)                     # when and where a basis is built never varies
    t0, w_true, w_basis = tr1.T
    installs = np.flatnonzero(np.diff(w_basis)) + 1
    half = 0.025 * 3200 * rpm                                 # half a re-basing step (5 % of the speed)
    # re-based at the first block start more than half a step past the basis speed, for the speed half a
    # step further on: the basis speed stays within half a step plus one block of ramp of the true speed
    assert len(installs) == 2                                 # 3200 → 2900 rpm: two steps of 5 %
    assert np.all(np.abs(w_basis[installs] - w_true[installs]) <= half + 1e-9)
    assert np.max(np.abs(w_basis - w_true)) <= half + 500 * rpm * 0.05
    assert w_basis[-1] == pytest.approx(2900 * rpm, rel=1e-12)   # settled at the set-point exactly
    # second method: a basis at every 1 % of speed (five times as many): the same physics, no jump at an install
    x0, tr0 = _ramp_run(cfg, rebasis_fraction=0.01)
    assert len(np.flatnonzero(np.diff(tr0[:, 2]))) > 2 * len(installs)
    assert np.sqrt(np.mean((x1 - x0) ** 2)) < 0.01 * np.sqrt(np.mean(x0 ** 2))
    step = np.abs(np.diff(x1))
    for i in installs:
        assert step[1000 * i - 1] < 5 * np.percentile(step, 99)


def _torque_run(cfg, deferred_blocks=0):
    """0.8 s; the torque set-point goes 2000 → 2600 N·m before block 2: (bearing_left z, mesh force, simulator).
    ``deferred_blocks``: blocks stepped with the torque step on the old linearisation before the new static point."""
    sim = TransmissionSimulator(cfg, seed=4)
    due = sim._needs_static_point
    x, mesh = [], []
    for k in range(16):
        if k == 2:
            sim.apply_settings(sim.settings.updated(torque_nm=2600.0))
        sim._needs_static_point = (lambda: False) if 2 <= k < 2 + deferred_blocks else due
        blk = sim.step_block(1000)
        x.append(blk.accel['bearing_left'][:, 2])
        mesh.append(blk.contact_forces['mesh'])
    return np.concatenate(x), np.concatenate(mesh), sim


def test_torque_change_acts_at_the_next_block_and_the_new_static_point_follows(cfg):
    x1, m1, s1 = _torque_run(cfg, deferred_blocks=8)   # 0.4 s on the old linearisation, the torque on its input
    x0, m0, s0 = _torque_run(cfg)                      # second method: re-linearised at once (a 30 % step)
    np.testing.assert_array_equal(x1, _torque_run(cfg, deferred_blocks=8)[0])
    assert s1._op.torque == s0._op.torque == 2600.0
    # the mesh carries the new torque from the block after the change on: static mesh force ∝ torque
    ratio = np.mean(m1[3000:4000]) / np.mean(m1[:2000])
    assert ratio == pytest.approx(2600 / 2000, rel=0.03)
    after = slice(2000, None)
    for a, b in ((x1, x0), (m1, m0)):          # the torque step on the old linearisation = the same physics
        assert np.sqrt(np.mean((a[after] - b[after]) ** 2)) < 0.02 * np.sqrt(np.mean(b[after] ** 2))
    step = np.abs(np.diff(x1))
    assert step[10000 - 1] < 5 * np.percentile(step, 99)   # no jump where the new static point is installed


def test_a_torque_ramp_relinearises_every_tenth_not_every_block(cfg):
    sim = TransmissionSimulator(cfg, seed=4)
    ran = []
    linearise = sim._linearise

    def counted(torque):
        ran.append(torque)
        return linearise(torque)

    sim._linearise = counted
    for torque in (2100.0, 2200.0, 2300.0, 2400.0, 2500.0, 2600.0):   # a new set-point every block
        sim.apply_settings(sim.settings.updated(torque_nm=torque))
        sim.step_block(200)
        assert abs(sim._op.torque - torque) <= 0.1 * torque          # never more than 10 % off
    assert ran == [2300.0, 2600.0]                                    # 300 N·m > 10 %: at once; 100, 200: wait
    sim.apply_settings(sim.settings.updated(torque_nm=2650.0))       # a small step: the next block, once settled
    sim.step_block(200)
    assert sim._op.torque == 2600.0
    sim.step_block(200)
    assert sim._op.torque == 2650.0 and ran == [2300.0, 2600.0, 2650.0]


def test_divergence_is_detected_and_reset_recovers(cfg):
    sim = TransmissionSimulator(cfg, seed=0)
    sim.step_block(200)
    sim._zr[:] = 1e40                                         # corrupt the state: a runaway amplitude
    with pytest.raises(IntegratorDiverged, match='reset'):
        sim.step_block(200)
    sim.reset()
    blk = sim.step_block(200)
    assert all(np.all(np.isfinite(a)) for a in blk.accel.values())


def test_reset_returns_the_real_core_to_its_static_state(cfg):
    """After faults, random force and a speed change, reset() leaves nothing behind: the physical state is the
    model's static equilibrium (zero deviation), and the core continues exactly like a simulator built fresh
    with the same seed, settings, time and shaft angles."""
    sim = TransmissionSimulator(cfg, seed=9)
    sim.apply_settings(sim.settings.updated(speed_rpm=3000.0, **{'excitation.random_force_n': 800.0,
                                                                 'fault.bearing_left.outer_race_depth_mm': 0.1}))
    for _ in range(4):
        sim.step_block(500)
    assert np.abs(sim._physical_state()).max() > 0
    sim.reset()
    assert np.all(sim._physical_state() == 0.0) and np.all(sim._z == 0)
    np.testing.assert_allclose(sim._op.q, solve_static(sim.model, torque=sim.settings['torque_nm']).q, rtol=1e-9,
                               atol=1e-15)
    fresh = TransmissionSimulator(cfg, seed=9, settings=sim.settings)
    fresh.time_s, fresh._theta, fresh._track_pos = sim.time_s, sim._theta.copy(), sim._track_pos
    fresh._speed_now = sim._speed_now
    fresh.reset()
    a, b = sim.step_block(500), fresh.step_block(500)
    for p in sim.points:
        np.testing.assert_array_equal(a.accel[p], b.accel[p])


def _small_config(cfg):
    small = copy.deepcopy(cfg)
    small.shafts[0].segments[0].elements = 3
    small.shafts[1].segments[0].elements = 6
    small.excitation.random_force = 500.0
    return small


@pytest.mark.slow
def test_accuracy_of_the_full_model_against_the_models_own_equations(cfg):
    """The whole chain against an independent reference: the full default model (random force 500 N, roller
    slip) stepped by the simulator vs LSODA on loco_vib/model/dynamics.py (the model's contact and mesh laws,
    no kernel code, no modal truncation). 20 ms here (the reference needs about 2 min); the bench runs 0.2 s.
    Coarse bound 2 % on the relative RMS error of all 12 accelerations (the bench's 0.2 s: 0.72 % with the
    default 1 substep and mesh split, 0.29 % with 2 substeps and no split)."""
    duration = 0.02
    sim = TransmissionSimulator(cfg, seed=5)
    ref, _ = reference_accelerations(sim, duration, method='LSODA', rtol=1e-6, atol_disp=1e-11, atol_vel=1e-8)
    test = TransmissionSimulator(cfg, seed=5)
    blk = test.step_block(int(duration * FS))
    acc = np.hstack([blk.accel[p] for p in test.points])
    err = relative_rms_error(acc, ref, skip=int(0.01 * FS))
    assert err.max() <= 0.02, f'relative RMS errors {np.round(100 * err, 2)} %'


def _with_backlash(cfg, backlash):
    c = copy.deepcopy(cfg)
    c.meshes[0].backlash = backlash
    return c


def test_backlash_mesh_law_front_flank_gap_and_back_flank(cfg):
    """The mesh force −k_m·g(δ) from the kernel against the piecewise law written out by hand."""
    b = 1.0e-4
    sim = TransmissionSimulator(_with_backlash(cfg, b), seed=0)
    bp, bdef, Kt, wp, mp, ep, btab, cin = sim._params
    nc = sim.B.shape[1]
    ch, kmean, Aq_s, H = int(mp[0]), mp[1], mp[2], int(mp[8])
    km = kmean * (1.0 + mp[9:9 + H].sum())            # phase 0: every cosine 1, every sine 0, no TE
    theta = np.zeros((2, 1))
    omega = np.zeros((2, 1))
    zero = np.zeros((2, 1))
    fo = np.zeros(len(sim.model.bearings) + len(sim.model.wheel_rail) + 1)
    for delta, g in ((3e-5, 3e-5), (-4e-5, 0.0), (-1.6e-4, -6e-5)):
        y = np.zeros(nc)
        y[ch] = delta - Aq_s                          # channel = deviation of A·q from the static point
        r = np.zeros(nc)
        lost = residual(y, 0, theta, omega, zero, zero, *sim._params, r, fo)
        assert fo[-1] == pytest.approx(-km * g, rel=1e-12, abs=1e-9)
        assert r[ch] == pytest.approx(-km * g + kmean * delta, rel=1e-12, abs=1e-9)
        assert lost == (delta < 0)                     # apart or on the back flank: far from the linearisation


def test_backlash_lets_the_teeth_separate_at_light_load(cfg):
    forces = {}
    for b in (0.0, 2e-4):
        sim = TransmissionSimulator(_with_backlash(cfg, b), seed=1)
        sim.apply_settings(sim.settings.updated(torque_nm=20.0))
        sim.reset()
        forces[b] = np.concatenate([sim.step_block(1000).contact_forces['mesh'] for _ in range(6)])
    tight, loose = forces[0.0], forces[2e-4]
    assert tight.max() > 0.0                           # no backlash: the back flank engages at once (pulls)
    assert loose.max() <= 0.0                          # 0.2 mm: the teeth only push or let go
    apart = np.mean(loose == 0.0)
    assert 0.05 < apart < 0.8                          # rattle: apart for part of each mesh period


def test_accuracy_against_solve_ivp_with_backlash_and_rattle(cfg):
    """With teeth separating (20 N·m, 0.1 mm backlash) the integrator still matches LSODA on the model's own
    equations (reduced mesh: 3 + 6 shaft elements, 10 ms)."""
    small = _with_backlash(_small_config(cfg), 1e-4)
    duration = 0.01
    sims = []
    for _ in range(2):
        s = TransmissionSimulator(small, seed=5)
        s.apply_settings(s.settings.updated(torque_nm=20.0))
        s.reset()
        sims.append(s)
    ref, _ = reference_accelerations(sims[0], duration, method='LSODA', rtol=1e-7, atol_disp=1e-12, atol_vel=1e-9)
    blk = sims[1].step_block(int(duration * FS))
    assert np.mean(blk.contact_forces['mesh'] == 0.0) > 0.05       # the teeth did separate
    acc = np.hstack([blk.accel[p] for p in sims[1].points])
    err = relative_rms_error(acc, ref, skip=20)
    assert err.max() <= ACCURACY_WITH_RATTLE, f'relative RMS errors {np.round(100 * err, 2)} %'


def _envelope_spectrum(x, lo=800.0, hi=4000.0):
    sos = butter(4, [lo, hi], btype='band', fs=FS, output='sos')
    return _spectrum(np.abs(hilbert(sosfiltfilt(sos, x))) ** 2)


def _line_over_floor(f, X, freq, span=(20, 400)):
    i = np.argmin(np.abs(f - freq))
    return X[i - 1:i + 2].max() / np.median(X[(f > span[0]) & (f < span[1])])


def test_inner_race_defect_gives_bpfi_in_envelope(cfg):
    sim, _, acc = _run(cfg, 1.0, **{'excitation.random_force_n': 0.0, 'fault.bearing_left.inner_race_depth_mm': 0.1})
    bc = next(b for b in sim.model.bearings if b.name == 'bearing_left')
    f_axle = 3200 / 60 * 14 / 63
    bpfi = bc.rollers * (1 - bc.cage_ratio()) * f_axle        # rollers over a point of the rotating inner ring
    f, E = _envelope_spectrum(acc['bearing_left'][2000:, 2])
    assert _line_over_floor(f, E, bpfi) > 10


def test_roller_defect_gives_2bsf_in_envelope(cfg):
    """A roller spall meets both races once per spin: an envelope line at 2×BSF (the textbook frequency from the
    geometry, docs/condition_monitoring), the FTF sidebands of the load zone beside it. Before the spin ratio was
    corrected the strikes came at 2×BSF·(1 + d/D·cos α) (88.1 Hz instead of 76.7 Hz at 3200 rpm), whose FTF
    comb passes 1.4 Hz from 2×BSF: 3 s resolve it (0.34 Hz bins)."""
    sim, _, acc = _run(cfg, 3.0, **{'excitation.random_force_n': 0.0, 'fault.bearing_left.roller_depth_mm': 0.1})
    bc = next(b for b in sim.model.bearings if b.name == 'bearing_left')
    f_axle = 3200 / 60 * 14 / 63
    g = bc.roller_diameter / (2 * bc.pitch_radius) * math.cos(bc.contact_angle)
    bsf = bc.pitch_radius / bc.roller_diameter * (1 - g * g) * f_axle
    f, E = _envelope_spectrum(acc['bearing_left'][2000:, 2])
    assert _line_over_floor(f, E, 2 * bsf) > 10
    assert _line_over_floor(f, E, 2 * bsf * (1 + g)) < 3          # no line where the strikes used to come


def test_tooth_crack_raises_pinion_sidebands_around_mesh(cfg, run_3200):
    _, _, healthy = run_3200
    _, _, cracked = _run(cfg, 1.0, **{'excitation.random_force_n': 0.0, 'fault.gear.tooth_crack_loss': 0.6})
    fm, fp = 14 * 3200 / 60, 3200 / 60

    def sidebands(x):
        f, X = _spectrum(x[2000:, 2])
        return sum(X[np.argmin(np.abs(f - (fm + k * fp)))] for k in (-2, -1, 1, 2))
    assert sidebands(cracked['wheel_left']) > 3 * sidebands(healthy['wheel_left'])


def test_wheel_flat_gives_once_per_revolution_impacts(cfg, run_3200):
    _, _, healthy = run_3200
    _, _, flat = _run(cfg, 1.0, **{'excitation.random_force_n': 0.0, 'fault.wheel_left.flat_length_mm': 50.0})
    f_axle = 3200 / 60 * 14 / 63
    f, E = _envelope_spectrum(flat['wheel_left'][2000:, 2], lo=200.0, hi=4000.0)
    assert _line_over_floor(f, E, f_axle, span=(5, 200)) > 5
    assert np.abs(flat['wheel_left'][2000:, 2]).max() > 2 * np.abs(healthy['wheel_left'][2000:, 2]).max()


def test_random_force_in_blocks_equals_one_call_and_memory_stays_bounded():
    """The band-limited random force sampled block by block (as a node does for days) gives the same
    values as one long call from the same seed, and keeps only the knots it still needs."""
    from loco_vib.sim.excitation import RandomWheelForce
    t = np.arange(200_001) / 40_000.0                     # 5 s on the 40 kHz internal grid
    whole = RandomWheelForce(500.0, 2000.0, np.random.default_rng(3), 2).sample(t)
    rf = RandomWheelForce(500.0, 2000.0, np.random.default_rng(3), 2)
    parts, sizes = [whole[:1] * 0], []
    for i in range(0, 200_000, 2000):                     # blocks share their end point, as in _grid
        parts.append(rf.sample(t[i:i + 2001])[1:])
        sizes.append(len(rf._knots))
    np.testing.assert_array_equal(np.vstack(parts)[1:], whole[1:])
    assert max(sizes) <= 2000 / 40_000 / rf.dt + 8         # one block's knots plus the spline's margin


def test_track_irregularity_variance_matches_the_german_psd():
    from scipy.integrate import quad
    from loco_vib.sim.excitation import GERMAN_TRACK, TrackIrregularity
    rng = np.random.default_rng(0)
    s = np.arange(0, 20000.0, 0.05)
    rms = {}
    for level in ('german_low', 'german_high'):
        p = GERMAN_TRACK[level]
        S = lambda om: p['A_v'] * p['omega_c'] ** 2 / ((om ** 2 + p['omega_r'] ** 2) * (om ** 2 + p['omega_c'] ** 2))
        var_psd, _ = quad(S, 2 * np.pi / 100.0, 2 * np.pi / 0.5, limit=200)
        z = TrackIrregularity(level, rng).profile(s)[:, 0]
        assert np.var(z) == pytest.approx(var_psd, rel=0.15)
        rms[level] = np.std(z)
    assert rms['german_high'] > 2 * rms['german_low']


def test_track_profile_is_the_cosine_sum_whatever_the_positions_asked_before():
    """The interpolated rail profile against the realisation's cosines summed directly at every point, along
    a block-like sweep at 50 m/s and across panel edges; and the same values whatever was asked before."""
    from loco_vib.sim.excitation import TrackIrregularity
    tr = TrackIrregularity('german_high', np.random.default_rng(3))
    s = np.r_[1234.5 + np.arange(20001) * 50.0 / 40000.0, np.linspace(-25.0, 60.0, 20001)]
    direct = np.stack([np.cos(np.multiply.outer(s, tr.omega) + ph) @ tr.amp for ph in tr.phase], axis=1)
    z = tr.profile(s)
    assert np.abs(z - direct).max() <= 1e-7 * tr.rms()
    fresh = TrackIrregularity('german_high', np.random.default_rng(3))
    np.testing.assert_array_equal(fresh.profile(s[::-1])[::-1], z)


def test_track_profile_band_powers_follow_the_german_psd():
    """Band powers of the profile (Welch, per rail) against the integral of the German spectrum's closed form
    over each octave band between the 100 m and 0.5 m wavelengths."""
    from scipy.integrate import quad
    from scipy.signal import welch
    from loco_vib.sim.excitation import GERMAN_TRACK, TrackIrregularity
    p = GERMAN_TRACK['german_low']
    S = lambda om: p['A_v'] * p['omega_c'] ** 2 / ((om ** 2 + p['omega_r'] ** 2) * (om ** 2 + p['omega_c'] ** 2))
    ds = 0.05
    tr = TrackIrregularity('german_low', np.random.default_rng(1))
    z = tr.profile(np.arange(0.0, 40000.0, ds))
    f, P = welch(z, fs=1.0 / ds, nperseg=2 ** 14, axis=0)       # m²/(cycle/m)
    om = 2 * np.pi * f
    edges = 2 * np.pi / 100.0 * 2.0 ** np.arange(0, 8)          # octaves from 0.063 rad/m to 8 rad/m
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (om >= lo) & (om < hi)
        measured = P[band].sum(axis=0) * (f[1] - f[0])           # m², per rail
        expected, _ = quad(S, lo, hi)
        np.testing.assert_allclose(measured, expected, rtol=0.1, err_msg=f'band {lo:.3f}-{hi:.3f} rad/m')


def test_track_irregularity_excites_the_wheels(cfg, run_3200):
    _, _, smooth = run_3200
    _, _, rough = _run(cfg, 1.0, **{'excitation.random_force_n': 0.0, 'excitation.track_irregularity': 'german_high'})
    r = lambda a: np.sqrt(np.mean(a[2000:, 2] ** 2))
    assert r(rough['wheel_left']) > 1.2 * r(smooth['wheel_left'])
