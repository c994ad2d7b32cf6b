"""Wheel polygonisation (``fault.wheel_<side>.polygon_amplitude_mm`` and ``polygon_order``): the simulated
response against a closed form on the linearised model, and the fault through the settings table's consumers
(ground truth, ROS descriptors, scenarios, dataset labels, scoring kinds, the simulate command).

The kernel's copy of the tread law equals the model's at random states in test_contact_laws.py; the whole
chain against the independent reference (sim/reference.py) is test_polygon_against_the_reference below.
"""
import math

import numpy as np
import pytest

from loco_vib.analysis.frf import frf_direct
from loco_vib.analysis.linear import LinearSystem
from loco_vib.config import default_config_path, load_config
from loco_vib.sim.integrator import TransmissionSimulator
from loco_vib.sim.settings import SPECS_BY_NAME, SettingError, SimulationSettings, validate_setting

FS = 20000.0
RPM = 3200.0
QUIET = {'excitation.random_force_n': 0.0, 'excitation.mesh_stiffness_variation': False, 'speed_rpm': RPM}
AMPLITUDE_M = 2e-6             # 1.7 % of the left wheel's static Hertz compression (116 µm): nearly linear
AMP = 'fault.wheel_left.polygon_amplitude_mm'
ORDER = 'fault.wheel_left.polygon_order'


@pytest.fixture(scope='module')
def cfg():
    return load_config(default_config_path())


def _run(cfg, seconds, **changes):
    """(simulator, {point: (n, 3) m/s²}, left wheel normal force (n,) N, axle angle (n,) rad) of a run."""
    sim = TransmissionSimulator(cfg, seed=3)
    sim.apply_settings(sim.settings.updated(**QUIET, **changes))
    sim.reset()
    blocks = [sim.step_block(1000) for _ in range(int(round(seconds * FS / 1000)))]
    acc = {p: np.vstack([b.accel[p] for b in blocks]) for p in sim.points}
    force = np.concatenate([b.contact_forces['wheel_left.normal'] for b in blocks])
    theta = np.concatenate([b.shaft_angle_rad['axle'] for b in blocks])
    return sim, acc, force, theta


@pytest.fixture(scope='module')
def healthy(cfg):
    return _run(cfg, 0.6)


def _phasor(x, theta, order):
    """Complex amplitude X of x ≈ Re(X·e^{iωt}) at ω = order·|θ̇| over whole periods of order·θ (θ runs
    backwards on this axle: e^{iωt} is the conjugate of e^{i·order·θ})."""
    turns = np.abs(order * (theta - theta[0])) / (2 * math.pi)
    m = np.searchsorted(turns, math.floor(turns[-1]))
    return np.conj(2 * np.mean(x[:m] * np.exp(-1j * order * theta[:m])))


@pytest.mark.parametrize('order', [10, 20, 40])
def test_response_at_order_times_wheel_speed_is_the_linear_receptance(cfg, healthy, order):
    """Closed form at constant speed on the linearised contact: the tread gap −A·cos(N·θ) drives the structure
    (its Hertz tangent k_t to the rigid rail included) with the force k_t·A·cos(N·θ) at the wheel, so at
    f = N·f_axle each vertical acceleration is −ω²·H(f)·k_t·A and the contact force
    k_t·A·(1 − k_t·H_ww(f)),
    H the direct FRF of the full (untruncated) linearised model from the wheel. The difference to the healthy
    run of the same seed leaves the polygon's part. 10, 20, 40: below, near (×3.3 on k_t·A) and above the
    wheel-on-contact resonance. Complex ratios within 1 % (vertical accelerations of the faulted side, measured
    0.01-0.14 %; the force 0.00-0.10 %). The lateral and axial axes and the far side's bearing differ from this
    FRF by 1-26 %, at 0.5 and 2 µm alike (so not the contact's nonlinearity); not located (likely: the FRF holds
    the bearings at the static point's roller positions, the simulation turns them). The reference test, on
    the full nonlinear model, covers those axes (0.44 % at most)."""
    _, acc0, force0, _ = healthy
    sim, acc, force, theta = _run(cfg, 0.6, **{AMP: AMPLITUDE_M * 1e3, ORDER: order})
    m, wr = sim.model, sim.model.wheel_rail[0]
    k_t = sim._params[3][0, 4]
    w_axle = abs(theta[-1] - theta[0]) / (len(theta) - 1) * FS
    f = order * w_axle / (2 * math.pi)
    w = 2 * math.pi * f
    lin = LinearSystem(m.M, sim._basis['reduction'].fixed_damping + m.creep_damping(RPM * math.pi / 30), m.G,
                       sim._op.K_tangent, RPM * math.pi / 30)
    skip = int(0.2 * FS)                           # the start transient (the polygon is there from t = 0)
    dz = wr.wheel_dofs[2]
    for point in ('wheel_left', 'bearing_left'):
        H = frf_direct(lin, dz, m.measurement_points[point][2], [f])[0]
        got = _phasor(acc[point][skip:, 2] - acc0[point][skip:, 2], theta[skip:], order)
        assert abs(got / (-w ** 2 * H * k_t * AMPLITUDE_M) - 1) < 0.01, point
    # the contact force at each sample's own angle: the instant of its accelerations
    H_ww = frf_direct(lin, dz, dz, [f])[0]
    got = _phasor(force[skip:] - force0[skip:], theta[skip:], order)
    assert abs(got / (k_t * AMPLITUDE_M * (1 - k_t * H_ww)) - 1) < 0.01



@pytest.mark.slow
def test_polygon_against_the_reference(cfg):
    """The whole chain with polygons on both wheels (10 µm order 20 left, 5 µm order 23 right, at 3200 rpm
    with the default random force and mesh variation) against LSODA on loco_vib/model/dynamics.py (the model's
    tread law, no kernel code, no modal truncation), on the full model, 20 ms (the reference: 32 s wall with
    one BLAS thread). The left contact force swings 55-146 % of static (beyond the linearisation: fine steps,
    order 2); the polygons carry 57-100 % of each output's RMS. Bound 2 % on every output's relative RMS error
    after 5 ms (measured 0.44 % at most; 0.40 % on the reduced mesh of the rattle test over 15 ms).
    The block's contact forces belong to the samples' instants, as the accelerations do: against the model's
    laws on the reference's state at each sample (Equations.contact_forces), the relative RMS error of every
    bearing's, wheel's and the mesh's dynamic force (less its static value) is within 2 % (measured 0.26 % at
    most, the mesh); the force of the next sample instead would be 6-15 % off."""
    from loco_vib.sim.reference import reference_contact_forces, reference_solution, relative_rms_error
    duration = 0.02
    changes = {AMP: 0.01, ORDER: 20, 'fault.wheel_right.polygon_amplitude_mm': 0.005,
               'fault.wheel_right.polygon_order': 23}
    sims = []
    for c in (changes, changes, {}):
        s = TransmissionSimulator(cfg, seed=5)
        s.apply_settings(s.settings.updated(**c))
        s.reset()
        sims.append(s)
    eq, sol, _ = reference_solution(sims[0], duration, method='LSODA', rtol=1e-6, atol_disp=1e-11, atol_vel=1e-8)
    n = sims[0].model.ndof
    ref = np.array([eq.rhs(t, sol.y[:, i])[n + sims[0]._out_dofs] for i, t in enumerate(sol.t)])
    blk = sims[1].step_block(int(duration * FS))
    acc = np.hstack([blk.accel[p] for p in sims[1].points])
    healthy = sims[2].step_block(int(duration * FS))
    acc0 = np.hstack([healthy.accel[p] for p in sims[2].points])
    skip = int(0.005 * FS)
    assert relative_rms_error(acc0, acc, skip=skip).min() > 0.5          # the polygons dominate every output
    F = blk.contact_forces['wheel_left.normal']
    assert F.min() < 0.7 * sims[1]._params[3][0, 3] and F.max() > 1.3 * sims[1]._params[3][0, 3]
    err = relative_rms_error(acc, ref, skip=skip)
    assert err.max() <= 0.02, f'relative RMS errors {np.round(100 * err, 2)} %'
    ref_forces = reference_contact_forces(eq, sol)
    assert set(ref_forces) == set(blk.contact_forces)
    for name, F_ref in ref_forces.items():           # sample 0 is the static state: its force is the static one
        dyn = np.stack([blk.contact_forces[name] - F_ref[0], F_ref - F_ref[0]], axis=1)
        e = relative_rms_error(dyn[:, :1], dyn[:, 1:], skip=skip)[0]
        assert e <= 0.02, f'{name}: contact force {100 * e:.2f} % off the model at the samples\' state'


def test_a_round_wheel_and_the_order_alone_change_nothing(cfg, healthy):
    """Amplitude 0 is a round wheel whatever the order: the same samples as the healthy run."""
    _, acc0, _, _ = healthy
    _, acc, _, _ = _run(cfg, 0.1, **{ORDER: 33})
    np.testing.assert_array_equal(acc['wheel_left'], acc0['wheel_left'][:len(acc['wheel_left'])])


def test_the_settings_table_makes_polygon_a_fault_kind_and_its_order_a_shape():
    from loco_vib.commands.simulate import FAULT_KINDS
    from loco_vib.ros.params import descriptor_for
    from loco_vib.score.mapping import known_fault_kinds
    from loco_vib.sim.settings import FAULT_SEVERITY_SPECS, fault_kind
    assert fault_kind(AMP) == 'polygon' and FAULT_KINDS['polygon'] == 'polygon_amplitude_mm'
    assert 'polygon' in known_fault_kinds()
    names = {s.name for s in FAULT_SEVERITY_SPECS}
    assert {AMP, 'fault.wheel_right.polygon_amplitude_mm'} <= names and ORDER not in names
    d = descriptor_for(SPECS_BY_NAME[ORDER])
    (r,) = d.integer_range
    assert (r.from_value, r.to_value, r.step) == (1, 40, 1) and d.additional_constraints == '1 to 40'
    (r,) = descriptor_for(SPECS_BY_NAME[AMP]).floating_point_range
    assert (r.from_value, r.to_value) == (0.0, 0.3)
    assert validate_setting(ORDER, 24) == 24
    for value, message in ((41, f'{ORDER}: 41 is above the maximum 40'), (0, f'{ORDER}: 0 is below the minimum 1'),
                           (20.5, f'{ORDER}: must be an integer, got 20.5'),
                           (0.5, None)):
        name = AMP if message is None else ORDER
        with pytest.raises(SettingError) as exc:
            validate_setting(name, value)
        assert str(exc.value) == (message or f'{AMP}: 0.5 mm is above the maximum 0.3 mm')


def test_ground_truth_names_the_polygon_with_its_order_and_onset(cfg):
    from loco_vib.sim.settings import ground_truth
    sim = TransmissionSimulator(cfg, seed=1)
    sim.step_block(200)
    sim.apply_settings(sim.settings.updated(**{AMP: 0.04, ORDER: 22}))
    blk = sim.step_block(200)
    (fault,) = blk.faults
    assert (fault['point'], fault['kind'], fault['value'], fault['unit']) == ('wheel_left', 'polygon_amplitude_mm',
                                                                              0.04, 'mm')
    assert fault['onset_s'] == pytest.approx(0.01)
    message, values = ground_truth(sim.settings, blk)
    assert message == 'active: wheel_left.polygon_amplitude_mm=0.04 mm'
    assert values[ORDER] == 22 and values['wheel_left.polygon_amplitude_mm.onset_s'] == pytest.approx(0.01)
    # the kernel's tread row follows the settings (m, order, phase)
    assert list(sim._params[3][0, 9:12]) == [pytest.approx(4e-5), 22.0, 0.0]


def test_a_scenario_ramps_the_amplitude_of_a_wheel_with_its_order_set(cfg):
    from loco_vib.sim.scenario import ScenarioPlayer, parse_scenario
    sc = parse_scenario({'name': 'polygon growth', 'duration_s': 2.0, 'initial': {ORDER: 24},
                         'events': [{'at_s': 0.5, 'ramp': {AMP: 0.08}, 'over_s': 1.0}]})
    player = ScenarioPlayer(sc, SimulationSettings(), FS, 1000)
    values = [player.settings_for_block(k, SimulationSettings()) for k in (0, 10, 20, 30)]
    assert [v[AMP] for v in values] == [0.0, 0.0, pytest.approx(0.04), 0.08]
    assert {v[ORDER] for v in values} == {24}


def test_a_dataset_sweep_over_orders_labels_each_run_a_polygon(tmp_path):
    from loco_vib.dataset.spec import parse_spec
    spec = parse_spec({'base': {'duration_s': 1, AMP: 0.05}, 'sweep': {ORDER: {'start': 18, 'stop': 24, 'step': 2}}},
                      str(tmp_path / 's.yaml'))
    assert [r.swept[ORDER] for r in spec.runs] == [18, 20, 22, 24]
    assert all(type(r.swept[ORDER]) is int for r in spec.runs)
    assert {(r.labels['fault_kind'], r.labels['fault_location'], r.labels['fault_severity'], r.labels['fault_unit'])
            for r in spec.runs} == {('polygon', 'wheel_left', 0.05, 'mm')}
    assert len({r.id for r in spec.runs}) == 4


ORIGIN_NS = 1_700_000_000_000_000_000


def _verdicts_bag(path, alarm_from_s, t1_s):
    """A made-up pipeline's statuses every 0.1 s on both wheels: polygon 'alarm' from ``alarm_from_s``."""
    from loco_vib.bag import BagWriter
    from loco_vib.topics import cdr
    with BagWriter(str(path)) as bag:
        bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        for i in range(int(round(t1_s / 0.1)) + 1):
            t = 0.1 * i
            ns = ORIGIN_NS + int(round(t * 1e9))
            state = 'alarm' if t >= alarm_from_s - 1e-9 else 'ok'
            sts = [{'level': 0, 'name': f'pipe: {p}', 'hardware_id': p, 'values': {'order.state': state}}
                   for p in ('wheel_left', 'wheel_right')]
            bag.write('/diagnostics', cdr.encode_diagnostic_array(ns, sts), ns, ns)
    return str(path)


def test_simulate_writes_the_polygon_truth_and_score_scores_it(tmp_path):
    """The real commands: `loco-vib simulate --fault polygon@...` with its order by --set puts the polygon in
    the bag's ground truth (a non-integer order is refused naming the setting), and `loco-vib score` scores a
    pipeline that maps the kind 'polygon' (alarm 0.2 s after the onset)."""
    import json
    from cli_process import run_cli
    from loco_vib.score import read_truth
    bag = tmp_path / 'poly'
    res = run_cli('simulate', '--duration', '1.0', '--seed', '2', '--fault', 'polygon@wheel_left:0.02@0.5',
                  '--set', 'fault.wheel_left.polygon_order=22', '--start-time-ns', str(ORIGIN_NS), '--quiet',
                  '--out', str(bag), timeout=300)
    assert res.returncode == 0, res.stderr
    (ep,) = read_truth(str(bag)).episodes
    assert (ep.location, ep.kind, ep.parameter, ep.unit) == ('wheel_left', 'polygon', AMP, 'mm')
    assert ep.onset_s == pytest.approx(0.5) and ep.severity_at(0.9) == pytest.approx(0.02)
    bad = run_cli('simulate', '--duration', '0.1', '--set', 'fault.wheel_left.polygon_order=22.5', '--quiet',
                  '--out', str(tmp_path / 'x'), timeout=120)
    assert bad.returncode != 0 and 'fault.wheel_left.polygon_order is an integer' in bad.stderr
    mapping = tmp_path / 'map.yaml'
    mapping.write_text('status_name: "pipe: {point}"\nfaults:\n  polygon: {key: order.state}\n')
    verdicts = _verdicts_bag(tmp_path / 'verdicts', 0.7, 1.0)
    res = run_cli('score', str(bag), '--verdicts', verdicts, '--pipeline', str(mapping), '--json', timeout=120)
    assert res.returncode == 0, res.stderr
    rows = [r for r in json.loads(res.stdout)['detections'] if r['point'] == 'wheel_left']
    (row,) = rows
    assert row['fault'] == 'polygon' and row['at_location'] and row['delay_s'] == pytest.approx(0.2)


def test_the_reference_monitor_detects_a_polygon_and_no_other_fault(tmp_path):
    """`loco-vib score --reference` (the monitor's wheel_polygon band, baseline from a separate healthy run) on a
    10 µm 22nd-order polygon from 3 s at 3200 rpm: alarm on the faulted wheel within 2.5 s (1 s windows on a
    0.5 s grid, 3 of 5 flagged), and no false warn of any kind, on any point, before or after the onset."""
    import json
    from cli_process import run_cli
    healthy, bag = tmp_path / 'healthy', tmp_path / 'poly'
    for out, extra in ((healthy, ['--seed', '11']),
                       (bag, ['--seed', '12', '--fault', 'polygon@wheel_left:0.01@3',
                              '--set', 'fault.wheel_left.polygon_order=22'])):
        res = run_cli('simulate', '--duration', '7', '--quiet', '--out', str(out), *extra, timeout=600)
        assert res.returncode == 0, res.stderr
    res = run_cli('score', str(bag), '--reference', '--healthy', str(healthy), '--json', timeout=600)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    (row,) = [r for r in doc['detections'] if r['point'] == 'wheel_left' and r['fault'] == 'polygon']
    assert row['mapped'] and row['alarm']['detected'] and row['alarm']['delay_s'] <= 2.5
    assert sum(r['count'] for r in doc['false_alarms']) == 0, [r for r in doc['false_alarms'] if r['count']]
