"""The parameter descriptors `loco-vib param describe` shows: ranges and constraint text from the settings tables."""
import pytest

from loco_vib.ros.params import descriptor_for
from loco_vib.ros.simulator_node import node_specs
from loco_vib.sim.settings import SETTING_SPECS, SPECS_BY_NAME


def _node_spec(name):
    return next(s for s in node_specs('config.yaml') if s.name == name)


@pytest.mark.parametrize('spec, text', [
    (SPECS_BY_NAME['speed_rpm'], '0 to 4500 rpm'),                       # the README's `param describe` example
    (_node_spec('real_time_factor'), '0 to 1000'),                       # unit '1' = dimensionless: no unit shown
    (SPECS_BY_NAME['fault.gear.tooth_crack_loss'], '0 to 0.9'),
    (SPECS_BY_NAME['sensor.bearing_left.gain'], '0 to 10'),
    (SPECS_BY_NAME['excitation.track_irregularity'], 'one of: none|german_low|german_high'),
    (_node_spec('seed'), '0 to 2147483647'),                             # an integer's limits whole (was 2.14748e+09)
])
def test_constraints_text_names_the_limits_and_a_real_unit(spec, text):
    assert descriptor_for(spec).additional_constraints == text


def test_every_dimensionless_setting_shows_no_unit_and_the_range_of_its_spec():
    for spec in SETTING_SPECS + node_specs('config.yaml'):
        d = descriptor_for(spec)
        if isinstance(spec.default, float) and spec.min is not None:
            unit = '' if spec.unit in ('', '1') else ' ' + spec.unit
            assert d.additional_constraints == f'{spec.min:g} to {spec.max:g}{unit}', spec.name
            (r,) = d.floating_point_range
            assert (r.from_value, r.to_value) == (spec.min, spec.max)


@pytest.mark.parametrize('name, value, message', [
    ('real_time_factor', 2000.0, 'real_time_factor: 2000 is above the maximum 1000'),   # unit '1'
    ('block_size', 0, 'block_size: 0 samples is below the minimum 1 samples'),
])
def test_a_node_parameter_out_of_range_is_refused_with_the_limit(name, value, message):
    """Node-only parameters (not in the settings table) are refused by the same rule and text."""
    from loco_vib.ros.params import check_spec_value
    from loco_vib.sim.settings import SettingError
    with pytest.raises(SettingError) as exc:
        check_spec_value(_node_spec(name), value)
    assert str(exc.value) == message
