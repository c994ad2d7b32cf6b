"""The monitor's limit tables as command-line options of `loco-vib analyze` and `loco-vib score
--reference` (``--sensor-check LIMIT=VALUE``, ``--long-record LIMIT=VALUE``), run as the console
script runs: one parser for every table (loco_vib.commands.limits_option), the names, ranges and
errors of the monitor node's parameters.

The behaviour expected of ``--long-record windows=0`` is the documented rule: with the long record off,
a comb-only inner-race detection beside the flagged outer race stands as in one window (the sample
bag's 0.1 mm outer-race spall raises such cross-talk on bearing_left); with the default 8 windows it
is explained away, since the record finds no inner-race lines of the band's own."""
import json
import os
from pathlib import Path

import pytest

from cli_process import run_cli
from loco_vib.commands.limits_option import LONG_RECORD, MONITOR_LIMITS, SENSOR_CHECK
from loco_vib.monitor.long_record import LONG_RECORD_SPECS
from loco_vib.monitor.sensor_check import SENSOR_CHECK_SPECS

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = str(ROOT / 'bags' / 'sample')
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def test_the_options_take_the_node_parameters_names():
    assert [o.flag for o in MONITOR_LIMITS] == ['--sensor-check', '--long-record']
    assert {SENSOR_CHECK.settings_class.PREFIX + n for n in ('spike_k', 'enabled')} <= {s.name for s in SENSOR_CHECK_SPECS}
    assert LONG_RECORD.settings_class.SPECS is LONG_RECORD_SPECS


def _inner_race_state(*options):
    r = run_cli('analyze', SAMPLE, '--demod-band', 'resonance', '--baseline-windows', '2', '--points', 'bearing_left',
                '--json', *options, env=ENV, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)['points']['bearing_left']['bands']['bearing_inner_race']['state_final']


def test_long_record_off_lets_the_cross_talk_stand():
    assert _inner_race_state() == 'ok'
    assert _inner_race_state('--long-record', 'windows=0') == 'alarm'


@pytest.mark.parametrize('argv, text', [
    (['analyze', SAMPLE, '--long-record', 'windows=100'], 'loco-vib analyze: --long-record long_record.windows: 100 '
                                                          'is above the maximum 64'),
    (['analyze', SAMPLE, '--long-record', 'window=4'], "loco-vib analyze: --long-record 'window=4': need LIMIT=VALUE, "
                                                       'LIMIT one of '),
    (['score', SAMPLE, '--long-record', 'windows=0'], 'loco-vib score: --long-record: only with --reference'),
])
def test_a_bad_item_is_one_line_naming_the_limit(argv, text):
    r = run_cli(*argv, env=ENV, timeout=120)
    assert r.returncode == 2, (argv, r.stdout, r.stderr)
    (line,) = r.stderr.strip().splitlines()
    assert r.stdout == '' and line.startswith(text), line
