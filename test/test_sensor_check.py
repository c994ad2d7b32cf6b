"""The monitor's sensor check: each finding on signals built by hand (independent of the simulator's
sensor chain), the band rule (withheld / flagged), and the whole path simulate → analyze, where the
fault is named on the right point only."""
import json

import numpy as np
import pytest

from loco_vib.monitor import CatalogueInputs, MonitorSettings, PointMonitor
from loco_vib.monitor.sensor_check import (EXPECTED_FINDING, SensorCheck, SensorCheckSettings, spike_count,
                                           timing_offsets, window_findings)
from loco_vib.monitor.synthetic import Fault, synthesize
from cli_process import run_cli

FS = 20000.0
ST = SensorCheckSettings()


def _noise(seed=0, n=20000, rms=1.0):
    from scipy import signal
    rng = np.random.default_rng(seed)
    # vibration-like: a few tones plus noise falling off above 3 kHz, over a 5 mm/s² white floor
    t = np.arange(n) / FS
    sos = signal.butter(4, 3000.0, fs=FS, output='sos')
    coloured = signal.sosfilt(sos, rng.standard_normal((3, n)), axis=1)
    return rms * (coloured + np.sin(2 * np.pi * 746.7 * t) + 0.3 * np.sin(2 * np.pi * 1228 * t)) + \
        0.005 * rng.standard_normal((3, n))


def test_healthy_signals_raise_nothing():
    for seed in range(5):
        assert window_findings(_noise(seed), FS, ST) == {}
    # an impulsive bearing fault signal is not a sensor fault
    faulty = synthesize(2.0, FS, 3200, faults=[Fault('outer_race', 0.5)], snr_db=0, seed=3).accel.T
    assert window_findings(faulty[:, :20000], FS, ST) == {}


def test_spikes_are_counted_one_per_isolated_sample():
    x = _noise(1)[2]
    where = np.arange(500, 20000, 1500)
    y = x.copy()
    y[where] += 40.0 * np.where(np.arange(where.size) % 2, 1, -1)
    assert spike_count(x, ST.spike_k) == 0
    assert spike_count(y, ST.spike_k) == where.size
    # a ringing burst (a structural response) of the same height is not a spike
    t = np.arange(400) / FS
    burst = x.copy()
    burst[1000:1400] += 40.0 * np.exp(-t / 0.003) * np.sin(2 * np.pi * 3000 * t)
    assert spike_count(burst, ST.spike_k) == 0


def test_flatline_clipping_bias():
    x = _noise(2)
    stuck = x.copy()
    stuck[:, 5000:] = stuck[:, 4999:5000]
    assert set(window_findings(stuck, FS, ST)) == {'flatline'}
    clipped = np.clip(x * 5, -6.0, 6.0)
    assert set(window_findings(clipped, FS, ST)) == {'clipping'}
    assert set(window_findings(x + 3.0, FS, ST)) == {'bias'}
    assert window_findings(x + 0.3, FS, ST) == {}   # below the limit


def test_gain_and_noise_against_the_learned_reference():
    chk = SensorCheck(SensorCheckSettings(reference_windows=3))
    for k in range(3):
        chk.on_window(k + 1.0, _noise(10 + k), FS, 3200.0)
    chk.on_window(4.0, _noise(20), FS, 3200.0)
    assert chk.status().faults == ()
    chk.on_window(5.0, 0.5 * _noise(21), FS, 3200.0)
    assert chk.status().faults == ('gain',) and chk.status().state == 'warn'
    noisy = _noise(22) + np.random.default_rng(5).standard_normal((3, 20000)) * 2.0
    chk.on_window(6.0, noisy, FS, 3200.0)
    assert 'noise' in chk.status().faults


def test_gaps_silence_and_timing():
    chk = SensorCheck()
    chk.on_data(1.0)
    chk.on_gap(1.0, 0.05)
    assert chk.status().faults == ('dropout',) and chk.status().state == 'warn'
    chk.on_data(2.5)
    assert chk.status().faults == ()
    chk.set_silence(3.0)
    assert chk.status().state == 'alarm' and 'no data for 3.0 s' in chk.status().message
    chk.set_silence(None)
    chk.set_timing(1.5e-3)
    assert chk.status().faults == ('timing',)
    period = 50_000_000
    off = timing_offsets({'a': 10 * period, 'b': 11 * period, 'c': 13 * period + 1_500_000, 'd': 12 * period},
                         period)
    assert off['c'] == pytest.approx(1.5e-3) and abs(off['a']) < 1e-12 and abs(off['d']) < 1e-12
    assert timing_offsets({'a': 0, 'b': 5}, period) == {'a': None, 'b': None}


def test_spike_train_withholds_the_bands_and_says_why():
    """A spike train on a healthy bearing: without the check the envelope bands detect it (the test
    would be meaningless otherwise); with it the bands are withheld and stay ok."""
    sig = synthesize(6.0, FS, 3200, seed=7)
    rng = np.random.default_rng(1)
    accel = sig.accel.copy()
    # a strictly periodic spike train at the outer-race fault rate: the worst case for the bands
    bpfo_hz = 85.75
    idx = (np.arange(0, 6.0, 1 / bpfo_hz) * FS).astype(int)
    accel[idx] += 60.0 * rng.choice((-1, 1), idx.size)[:, None]
    reports = {}
    for enabled in (False, True):
        mon = PointMonitor(CatalogueInputs(), FS, point='p',
                           settings=MonitorSettings(sensor=SensorCheckSettings(enabled=enabled)))
        out = []
        for k in range(accel.shape[0] // 1000):
            sl = slice(k * 1000, (k + 1) * 1000)
            mon.push(k * 0.05, accel[sl], speeds=(sig.speeds['motor_shaft'][0], sig.speeds['axle'][0]))
            while mon.ready:
                out.append(mon.update(want_spectra=False))
        reports[enabled] = out
    assert any(r.bands['bearing_outer_race'].state != 'ok' for r in reports[False])
    for r in reports[True]:
        assert all(b.state == 'ok' for b in r.bands.values())
        assert r.sensor.faults == ('spikes',) and r.level == 'warn'
        assert 'bands withheld' in r.message and 'spikes' in r.message
        v = r.diagnostic_values()
        assert v['sensor.state'] == 'warn' and v['sensor.fault'] == 'spikes'


def test_every_injectable_sensor_fault_has_an_expected_finding():
    from loco_vib.sim.settings import SENSOR_SPECS
    kinds = {s.name.split('.')[2] for s in SENSOR_SPECS} - {'spike_amplitude_m_s2'}
    assert kinds == set(EXPECTED_FINDING)


@pytest.fixture(scope='module')
def faulty_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('sc') / 'bag'
    res = run_cli('simulate', '--duration', '5', '--quiet', '--out', out,
                  '--set', 'sensor.bearing_left.spike_rate_hz=20@1.5', '--set', 'sensor.wheel_right.stuck=true@2',
                  '--set', 'sensor.bearing_right.time_offset_ms=2@1', '--set', 'sensor.wheel_left.bias_m_s2=3@1.5')
    assert res.returncode == 0, res.stderr
    return out


def test_simulate_then_analyze_names_each_fault_on_its_point(faulty_bag):
    res = run_cli('analyze', faulty_bag, '--json')
    assert res.returncode == 0, res.stderr
    pts = json.loads(res.stdout)['points']
    want = {'bearing_left': ('spikes', 'warn'), 'wheel_right': ('flatline', 'alarm'),
            'bearing_right': ('timing', 'warn'), 'wheel_left': ('bias', 'warn')}
    for p, (fault, state) in want.items():
        s = pts[p]['sensor']
        assert fault in s['faults'], (p, s)
        assert s['state_final'] == state and s['fault_final'] == fault, (p, s)
        assert pts[p]['level_final'] in ('warn', 'alarm')
        # nothing else is claimed on a point (the time-offset switch is a one-off 2 ms hole: dropout)
        assert set(s['faults']) <= {fault, 'dropout'} if p == 'bearing_right' else set(s['faults']) == {fault}
    # the bearing bands did not alarm on the spike train
    assert all(b.get('state_worst', 'ok') == 'ok' for n, b in pts['bearing_left']['bands'].items()
               if n.startswith('bearing_'))


def test_polarity_check_finds_the_flipped_point_only():
    """Four points sharing one broadband source on their vertical axes (gains of either sign) plus
    independent noise: coherence (1/(1 + 0.04/g²))² ≥ 0.8 for every pair. A point with its lateral and
    vertical axes negated is found, on that point only, at any speed (the phase is not keyed on it);
    the others never."""
    from loco_vib.monitor.polarity import PolarityCheck
    rng = np.random.default_rng(8)
    signs = {'a': 1.0, 'b': -1.0, 'c': 1.0, 'd': 0.7}
    check = PolarityCheck(SensorCheckSettings(reference_windows=3), FS)

    def windows(flip=None):
        common = rng.standard_normal(20000)
        out = {}
        for p, g in signs.items():
            w = rng.standard_normal((3, 20000)) * 0.2
            w[2] += g * common
            if p == flip:
                w[1:] *= -1.0
            out[p] = w
        return out
    for _ in range(3):
        assert check.check(windows(), 3200.0) == {}          # learning
    assert check.check(windows(), 3200.0) == {}
    found = check.check(windows(flip='c'), 3200.0)
    assert list(found) == ['c'] and found['c'].startswith('vertical turned sign'), found
    assert check.check(windows(), 3000.0) == {}               # healthy
    found = check.check(windows(flip='a'), 4000.0)            # far from the learnt speed: still judged
    assert list(found) == ['a']
    three = PolarityCheck(SensorCheckSettings(reference_windows=0), FS)
    assert three.check(windows(flip='a'), 3200.0) == {}       # without a reference: not judged


def test_sensor_faults_from_a_scenario_file_reach_the_truth_and_the_check(tmp_path):
    """The scenario vocabulary is the settings table: sensor faults scripted in a file are injected,
    carried by the faults status from their time on, and named by the monitor on their point only."""
    from loco_vib.bag import open_bag
    from loco_vib.topics import cdr
    START_NS = 1_700_000_000_000_000_000
    scenario = tmp_path / 'sensor_faults.yaml'
    scenario.write_text('name: sensor_faults\nduration_s: 5\nseed: 3\ninitial: {speed_rpm: 3200}\nevents:\n'
                        '  - {at_s: 1.5, set: {sensor.bearing_left.spike_rate_hz: 20}}\n'
                        '  - {at_s: 2.0, set: {sensor.wheel_right.stuck: true}}\n')
    out = tmp_path / 'bag'
    res = run_cli('simulate', '--scenario', scenario, '--quiet', '--start-time-ns', START_NS, '--out', out)
    assert res.returncode == 0, res.stderr
    truth = []                                   # (stamp s from the first status, spike rate, stuck)
    with open_bag(str(out)) as bag:
        for _topic, _type, _log, raw in bag.messages(topics=['/diagnostics']):
            stamp, statuses = cdr.decode_diagnostic_array(raw)
            for st in statuses:
                if st['name'].endswith(': faults'):
                    truth.append((stamp, float(st['values']['sensor.bearing_left.spike_rate_hz']),
                                  st['values']['sensor.wheel_right.stuck']))
    assert len(truth) >= 5
    for stamp, rate, stuck in truth:
        t = (stamp - START_NS) * 1e-9             # simulation time of the status (end of its block)
        assert rate == (20.0 if t > 1.5 + 1e-9 else 0.0), (t, rate)
        assert stuck == ('true' if t > 2.0 + 1e-9 else 'false'), (t, stuck)
    res = run_cli('analyze', out, '--json')
    assert res.returncode == 0, res.stderr
    pts = json.loads(res.stdout)['points']
    assert set(pts['bearing_left']['sensor']['faults']) == {'spikes'}, pts['bearing_left']['sensor']
    assert set(pts['wheel_right']['sensor']['faults']) == {'flatline'}, pts['wheel_right']['sensor']
    assert not pts['bearing_right']['sensor']['faults'] and not pts['wheel_left']['sensor']['faults']
