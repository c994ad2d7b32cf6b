"""The sensor check's limits as the monitor node's start-up parameters ``sensor_check.<field>``: one
table (sensor_check.SENSOR_CHECK_SPECS) gives the parameters' defaults, descriptors and ranges and
SensorCheckSettings' validation. The ROS test starts the real node (domain 69 of the monitor's 60-69)."""
import dataclasses
import re

import pytest

from loco_vib.monitor import MonitorSettings
from loco_vib.monitor.sensor_check import SENSOR_CHECK_SPECS, SensorCheckSettings
from loco_vib.sim.settings import SettingError

FIELDS = {f.name: f for f in dataclasses.fields(SensorCheckSettings)}
# the limits a user tunes to their sensors (the task's list): each must be a parameter
TUNABLE = ('enabled', 'spike_k', 'bias_limit_m_s2', 'gain_ratio', 'gain_spread_db', 'noise_ratio',
           'noise_max_kurtosis', 'cross_noise_db', 'timing_tolerance_s', 'polarity_coherence',
           'polarity_agreement', 'cross_gain_db', 'cross_gain_min_coherence', 'cross_gain_min_cells',
           'cross_gain_min_agreement')


# SensorCheckSettings' defaults at 7b88c49, before they became the specs' (the task: unchanged), with
# the README's sensor-check table stating the same rules (12 σ, 0.5 m/s², ±3 dB, 3.3 dB, 20 dB, ...);
# the polarity rule's own limits are those of its cross-spectral rule (n36: the former polarity_min_r and
# polarity_speed_tolerance of the correlation rule are gone with it)
DEFAULTS_BEFORE = {'enabled': True, 'dropout_timeout_s': 1.0, 'flatline_min_s': 0.05, 'clip_samples': 5,
                   'spike_k': 12.0, 'spike_count': 2, 'spike_neighbour_tolerance': 0.15, 'bias_limit_m_s2': 0.5,
                   'bias_rms_fraction': 0.1, 'reference_windows': 0, 'gain_ratio': 1.41, 'gain_spread_db': 3.3,
                   'gain_band_min_share': 1e-3, 'gain_band_low_hz': 20.0, 'gain_min_bands': 4, 'noise_ratio': 10.0,
                   'noise_max_kurtosis': 4.0, 'hf_band_fraction': (0.35, 0.44), 'cross_noise_db': 32.0,
                   'timing_tolerance_s': 2.0e-4, 'polarity_band_hz': (20.0, 5000.0), 'polarity_coherence': 0.8,
                   'polarity_agreement': -0.15, 'speed_step': 0.05}


# added since, each with the README's sensor-check table and parameter row: the gain judged across
# points by frequency where no reference exists (n35: ±3 dB as gain_ratio, coherence 0.9, 8 cells, half agreeing)
ADDED_SINCE = {'cross_gain_db': 3.0, 'cross_gain_min_coherence': 0.9, 'cross_gain_min_cells': 8,
               'cross_gain_min_agreement': 0.5}


def test_defaults_are_unchanged():
    st = SensorCheckSettings()
    got = {name: getattr(st, name) for name in FIELDS}
    assert got == {**DEFAULTS_BEFORE, **ADDED_SINCE}
    assert all(type(got[k]) is type(v) for k, v in {**DEFAULTS_BEFORE, **ADDED_SINCE}.items())


def _field(spec):
    assert spec.name.startswith('sensor_check.')
    return spec.name[len('sensor_check.'):]


def test_every_tunable_limit_is_a_spec_of_a_field():
    names = [_field(s) for s in SENSOR_CHECK_SPECS]
    assert set(TUNABLE) <= set(names) and len(names) == len(set(names))
    assert set(names) <= set(FIELDS)


@pytest.mark.parametrize('spec', SENSOR_CHECK_SPECS, ids=lambda s: s.name)
def test_spec_default_is_the_dataclass_default_and_inside_its_range(spec):
    default = FIELDS[_field(spec)].default
    assert spec.default == default and type(spec.default) is type(default)
    if not isinstance(default, bool):
        assert spec.min is not None and spec.max is not None and spec.min <= default <= spec.max
        assert spec.unit is not None and spec.description
    SensorCheckSettings(**{_field(spec): spec.default})
    SensorCheckSettings(**{_field(spec): spec.min if spec.min is not None else spec.default})
    SensorCheckSettings(**{_field(spec): spec.max if spec.max is not None else spec.default})


def _refusal(spec, word, limit):
    """The check_limits message for a value of ``spec`` beyond ``limit``, as a regex."""
    unit = f' {spec.shown_unit}' if spec.shown_unit else ''
    return rf'^{re.escape(spec.name)}: \S+{re.escape(unit)} is {word} {re.escape(f"{limit:g}{unit}")}$'


@pytest.mark.parametrize('spec', [s for s in SENSOR_CHECK_SPECS if s.min is not None], ids=lambda s: s.name)
def test_a_value_outside_the_range_is_refused_naming_the_field_and_limit(spec):
    below = spec.min - 1 if isinstance(spec.default, int) else spec.min - max(abs(spec.min), 1e-3) * 0.5
    with pytest.raises(SettingError, match=_refusal(spec, 'below the minimum', spec.min)):
        SensorCheckSettings(**{_field(spec): below})
    above = spec.max + 1 if isinstance(spec.default, int) else spec.max * 2
    with pytest.raises(SettingError, match=_refusal(spec, 'above the maximum', spec.max)):
        SensorCheckSettings(**{_field(spec): above})


def test_wrong_types_and_non_finite_values_are_refused():
    with pytest.raises(ValueError, match=r'^sensor_check.enabled: must be true or false, got 1$'):
        SensorCheckSettings(enabled=1)
    with pytest.raises(ValueError, match=r'^sensor_check.clip_samples: must be an integer, got 2.5$'):
        SensorCheckSettings(clip_samples=2.5)
    with pytest.raises(ValueError, match=r'^sensor_check.spike_k: must be finite'):
        SensorCheckSettings(spike_k=float('nan'))
    # a float field given an int reads as that float (a ROS double set from YAML `20` is a float here)
    assert SensorCheckSettings(spike_k=20).spike_k == 20.0


def test_example_limits_by_hand():
    """Two limits written out, independent of the table: a gain ratio of 1 would call every window a
    gain error; a kurtosis limit below Gaussian 3 would never see noise."""
    with pytest.raises(ValueError, match=r'^sensor_check.gain_ratio: 1 is below the minimum 1.01$'):
        SensorCheckSettings(gain_ratio=1.0)
    with pytest.raises(ValueError, match=r'^sensor_check.noise_max_kurtosis: 2.5 is below the minimum 3$'):
        SensorCheckSettings(noise_max_kurtosis=2.5)
    with pytest.raises(ValueError, match=r'^sensor_check.timing_tolerance_s: 2 s is above the maximum 1 s$'):
        SensorCheckSettings(timing_tolerance_s=2.0)


def test_from_parameters_reads_the_prefixed_names_and_reaches_the_point_monitor():
    from loco_vib.monitor.streaming import PointMonitor
    from loco_vib.monitor.session import catalogue_for
    st = SensorCheckSettings.from_parameters({'sensor_check.spike_k': 20.0, 'sensor_check.enabled': False,
                                              'window_s': 2.0})
    assert (st.spike_k, st.enabled, st.gain_ratio) == (20.0, False, 1.41)
    mon = PointMonitor(catalogue_for('', 'bearing_left', {}, 0, 0), 20000.0,
                       settings=MonitorSettings(baseline_windows=3, sensor=st))
    assert (mon.sensor.settings.spike_k, mon.sensor.settings.enabled) == (20.0, False)
    assert mon.sensor.settings.reference_windows == 3


def test_monitor_node_declares_every_spec_start_up_only():
    from loco_vib.ros.monitor_node import MONITOR_SPECS
    declared = {s.name: s for s in MONITOR_SPECS}
    for spec in SENSOR_CHECK_SPECS:
        d = declared[spec.name]
        assert (d.default, d.unit, d.min, d.max, d.read_only) == (spec.default, spec.unit, spec.min, spec.max, True)


@pytest.mark.ros
def test_monitor_node_takes_and_refuses_sensor_check_parameters():
    from rcl_interfaces.msg import ParameterType
    from ros_harness import RosGraph
    spike = next(s for s in SENSOR_CHECK_SPECS if s.name == 'sensor_check.spike_k')
    with RosGraph(domain_id=69) as g:
        node = g.start(['monitor', '--ros-args', '-p', 'sensor_check.spike_k:=20.0'])
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=node)
        got = g.get_parameters('/loco_vib_monitor', ['sensor_check.spike_k', 'sensor_check.gain_ratio',
                                                     'sensor_check.enabled'])
        assert got == {'sensor_check.spike_k': 20.0, 'sensor_check.gain_ratio': 1.41, 'sensor_check.enabled': True}
        (d,) = g.describe_parameters('/loco_vib_monitor', ['sensor_check.spike_k'])
        (r,) = d.floating_point_range
        assert (d.type, d.read_only, r.from_value, r.to_value) == (ParameterType.PARAMETER_DOUBLE, True, 3.0, 100.0)
        assert (spike.min, spike.max) == (3.0, 100.0)
        assert node.stop() == 0, node.stderr
        r = g.run(['monitor', '--ros-args', '-p', 'sensor_check.gain_ratio:=0.5'], timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in r.stderr, r.stderr
    assert lines[0].startswith('monitor: refused parameter: ')
    # rclpy checks the descriptor's range (from the same spec) before the node's validation callback
    assert 'sensor_check.gain_ratio out of range Min: 1.01, Max: 10.0, value: 0.5' in lines[0], lines[0]
