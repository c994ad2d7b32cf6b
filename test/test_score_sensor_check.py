"""`loco-vib score --reference --sensor-check LIMIT=VALUE`: the reference monitor's sensor-check limits
from the command line, through the one parser analyze uses (loco_vib.commands.limits_option),
run as the console script runs (separate processes).

The reference: a spall on bearing_left under a spike train on the same channel. Withheld bands
(the README's rule for `spikes`) cannot raise a bearing state, so with the default limits the
spall is missed; with the check off the same bands are evaluated and find it. Which of the two
happens follows from the documented withholding rule, not from a captured score."""
import json
import os
from pathlib import Path

import pytest

from cli_process import run_cli

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp('score_sensor_check')
    truth, healthy = str(d / 'truth'), str(d / 'healthy')
    for argv in (['--duration', '4', '--seed', '12', '--set', 'fault.bearing_left.outer_race_depth_mm=0.1@2',
                  '--set', 'sensor.bearing_left.spike_rate_hz=5', '--set', 'sensor.bearing_left.spike_amplitude_m_s2=100',
                  '--out', truth],
                 ['--duration', '5', '--seed', '11', '--out', healthy]):
        r = run_cli('simulate', '--quiet', *argv, env=ENV)
        assert r.returncode == 0, r.stderr
    return truth, healthy


def _outer_race(truth, healthy, *options):
    r = run_cli('score', truth, '--reference', '--healthy', healthy, '--json', *options, env=ENV)
    assert r.returncode == 0, r.stderr
    (d,) = [d for d in json.loads(r.stdout)['detections'] if d['point'] == 'bearing_left' and d['fault'] == 'outer_race']
    return d


def test_a_sensor_check_limit_changes_the_reference_verdicts(bags):
    truth, healthy = bags
    default = _outer_race(truth, healthy)
    assert not default['detected']          # the spikes withhold bearing_left's bands
    off = _outer_race(truth, healthy, '--sensor-check', 'enabled=false')
    assert off['detected'] and off['alarm']['detected']
    assert 0.0 < off['alarm']['delay_s'] <= 2.0   # the fault from 2.0 s, the bag ends at 4.0 s
    # a spike_count above the spikes per window (5 Hz: ~5 in a 1-s window) keeps the check on but
    # lets the bands through: the same verdict as the check off
    lenient = _outer_race(truth, healthy, '--sensor-check', 'spike_count=1000')
    assert lenient['detected']


def test_a_bad_sensor_check_item_is_one_line_naming_the_limit(bags):
    truth, healthy = bags
    for argv, text in ((['--reference', '--healthy', healthy, '--sensor-check', 'spike_k=1'],
                        '--sensor-check sensor_check.spike_k: 1 is below the minimum 3'),
                       (['--reference', '--healthy', healthy, '--sensor-check', 'spike_kk=20'],
                        "--sensor-check 'spike_kk=20': need LIMIT=VALUE, LIMIT one of "),
                       (['--sensor-check', 'spike_k=20'], '--sensor-check: only with --reference')):
        r = run_cli('score', truth, *argv, env=ENV, timeout=120)
        assert r.returncode == 2, (argv, r.stdout, r.stderr)
        (line,) = r.stderr.strip().splitlines()
        assert r.stdout == '' and line.startswith(f'loco-vib score: {text}'), line
