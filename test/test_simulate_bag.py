"""Bags written by `loco-vib simulate` are rosbag2 bags an independent reader (rosbags) decodes fully."""
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.typesys import Stores, get_typestore
from cli_process import run_cli

ROOT = Path(__file__).resolve().parents[1]
TOPICS = {'/loco_vib/accel/bearing_left', '/loco_vib/accel/bearing_right', '/loco_vib/accel/wheel_left',
          '/loco_vib/accel/wheel_right', '/loco_vib/shaft_speeds', '/clock', '/diagnostics'}


def _decode_all(path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype), conn))
    return out


@pytest.fixture(scope='module')
def simulated_run(tmp_path_factory):
    """(bag path, stdout) of `loco-vib simulate`, run in a fresh directory with a relative --out as the README does."""
    cwd = tmp_path_factory.mktemp('sim')
    res = run_cli('simulate', '--duration', '1.5', '--seed', '1', '--fault', 'inner_race@bearing_right:0.05@0.25',
                  '--start-time-ns', '1700000000000000000', '--quiet', '--out', 'bags/run', timeout=300, cwd=cwd)
    assert res.returncode == 0, res.stderr
    return cwd / 'bags' / 'run', res.stdout


@pytest.fixture(scope='module')
def simulated(simulated_run):
    return simulated_run[0]


def test_simulate_prints_the_files_under_the_out_path_it_was_given(simulated_run):
    """The summary names the bag's files as the user named the bag (README: `bags/readme_run/readme_run_0.mcap`),
    not as absolute paths, and each named file is the bag's only MCAP file."""
    path, stdout = simulated_run
    lines = stdout.splitlines()
    assert lines[0].startswith('wrote bags/run: 1.50 s simulated, ')
    assert lines[1:] == ['  bags/run/run_0.mcap']
    assert sorted(p.name for p in path.glob('*.mcap')) == ['run_0.mcap']


def test_simulated_bag_decodes_with_rosbags(simulated):
    msgs = _decode_all(simulated)
    assert set(msgs) == TOPICS
    accel = msgs['/loco_vib/accel/bearing_left']
    assert len(accel) == 30                                    # 1.5 s of 50 ms blocks
    stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for _, m, _ in accel]
    assert np.all(np.diff(stamps) == 50_000_000) and stamps[0] == 1700000000000000000
    m = accel[0][1]
    assert (m.height, m.width, m.point_step, m.is_bigendian) == (1, 1000, 16, False)
    assert [f.name for f in m.fields] == ['t', 'ax', 'ay', 'az']
    data = np.frombuffer(m.data.tobytes(), dtype='<f4').reshape(1000, 4)
    assert np.allclose(data[:, 0], np.arange(1000) / 20000.0)
    assert np.all(np.isfinite(data)) and np.abs(data[:, 1:]).max() > 0
    js = msgs['/loco_vib/shaft_speeds'][0][1]
    assert list(js.name) == ['motor_shaft', 'axle']
    assert js.velocity[0] == pytest.approx(3200 * np.pi / 30) and js.velocity[1] == pytest.approx(-3200 * np.pi / 30 * 14 / 63)
    faults = [s for _, d, _ in msgs['/diagnostics'] for s in d.status if s.name.endswith(': faults')]
    assert 'no faults' in faults[0].message
    assert 'bearing_right.inner_race_depth_mm=0.05' in faults[-1].message
    # sensor streams are offered best-effort (the sensor-data profile), /clock reliable + transient-local
    for topic in TOPICS:
        (qos,) = msgs[topic][0][2].ext.offered_qos_profiles
        want = QosReliability.RELIABLE if topic in ('/clock', '/diagnostics') else QosReliability.BEST_EFFORT
        assert qos.reliability == want, (topic, qos.reliability)
    (clock_qos,) = msgs['/clock'][0][2].ext.offered_qos_profiles
    assert clock_qos.durability == QosDurability.TRANSIENT_LOCAL


def test_committed_sample_bag_decodes_with_rosbags():
    msgs = _decode_all(ROOT / 'bags' / 'sample')
    assert set(msgs) == TOPICS
    assert len(msgs['/loco_vib/accel/bearing_left']) == 80    # 4 s
    truth = [s.message for _, d, _ in msgs['/diagnostics'] for s in d.status if s.name.endswith(': faults')]
    assert truth[0] == 'no faults' and 'bearing_left.outer_race_depth_mm=0.1' in truth[-1]


def _sample_bag_recipe():
    """The `loco-vib simulate` arguments of the Makefile's sample-bag target, without its --out (one definition)."""
    import shlex
    text = (ROOT / 'Makefile').read_text().replace('\\\n', ' ')
    recipe = text.split('\nsample-bag:', 1)[1].splitlines()[1:]
    (cmd,) = [line for line in recipe if ' simulate ' in line]
    argv = shlex.split(cmd)
    argv = argv[argv.index('simulate'):]
    i = argv.index('--out')
    return argv[:i] + argv[i + 2:]


def test_committed_sample_bag_is_what_make_sample_bag_makes_now(tmp_path):
    """bags/sample is the output of `make sample-bag` on the current code: a model, slip or sensor change
    that alters the samples fails here (rebuild it, then re-run the README's bags/sample commands).

    On this machine class two runs of the recipe are bit-identical, compiled or cache-loaded kernels
    alike (test_reproducibility.py). Another CPU may vectorise the kernels' reductions differently
    and round differently, as a compiling and a cache-loading process did before the kernels dropped
    fused multiply-adds (under 1 % of the samples moved by one ADC step, 2·range/2^bits). So the
    samples are compared to within one step, with the share of moved samples bounded; the ground
    truth and the speeds exactly."""
    from loco_vib.config.loader import default_config_path, load_config
    from loco_vib.sim.sensors import G
    out = tmp_path / 'sample'
    res = run_cli(*_sample_bag_recipe(), '--out', out)
    assert res.returncode == 0, res.stderr
    fresh, committed = _decode_all(out), _decode_all(ROOT / 'bags' / 'sample')
    assert set(fresh) == set(committed) == TOPICS
    sensors = load_config(default_config_path()).sensors
    for topic in sorted(t for t in TOPICS if t.startswith('/loco_vib/accel/')):
        spec = sensors[topic.rsplit('/', 1)[1]]
        step = 2.0 * spec.range_g * G / 2.0 ** spec.adc_bits
        a, b = ([(m.header.stamp.sec, m.header.stamp.nanosec,
                  np.frombuffer(m.data.tobytes(), dtype='<f4').reshape(m.width, 4)) for _, m, _ in msgs[topic]]
                for msgs in (fresh, committed))
        assert [x[:2] for x in a] == [x[:2] for x in b], topic
        xa, xb = (np.concatenate([x[2] for x in v]).astype(np.float64) for v in (a, b))
        assert np.array_equal(xa[:, 0], xb[:, 0]), topic
        diff = np.abs(xa[:, 1:] - xb[:, 1:])
        moved = np.count_nonzero(diff) / diff.size
        # one ADC step, plus the float32 rounding of each of the two stored values (each at its own
        # magnitude: a step from 0 to -q rounds -q, where the spacing at 0 is no bound)
        bound = step + sum(np.spacing(np.abs(x[:, 1:]).astype(np.float32)).astype(np.float64) for x in (xa, xb))
        assert np.all(diff <= bound) and moved < 0.02, \
            f'{topic}: bags/sample is stale (max |diff| {diff.max():.3g} m/s², {100 * moved:.2f} % of the ' \
            f'samples differ; one ADC step is {step:.3g} m/s²): run `make sample-bag`'
    speeds = [[(tuple(m.name), m.velocity.tolist()) for _, m, _ in msgs['/loco_vib/shaft_speeds']]
              for msgs in (fresh, committed)]
    assert speeds[0] == speeds[1]
    clocks = [[(m.clock.sec, m.clock.nanosec) for _, m, _ in msgs['/clock']] for msgs in (fresh, committed)]
    assert clocks[0] == clocks[1]
    truths = [[(s.message, [(kv.key, kv.value) for kv in s.values]) for _, d, _ in msgs['/diagnostics']
               for s in d.status if s.name.endswith(': faults')] for msgs in (fresh, committed)]
    assert truths[0] == truths[1] and 'bearing_left.outer_race_depth_mm=0.1' in truths[1][-1][0]
