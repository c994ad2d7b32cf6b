"""Declare ``SettingSpec`` tables as ROS 2 parameters with descriptors and validation.

Usable by any loco_vib node::

    from loco_vib.sim.settings import SETTING_SPECS, SettingSpec
    values = declare_specs(node, SETTING_SPECS + (SettingSpec('real_time_factor', 1.0, '...', '1', 0.0, 100.0),),
                           on_change=lambda changed: ...)

The validation callback is registered *before* the parameters are declared, so start-up overrides
(``--ros-args -p``, ``--params-file``) are checked by the same rules as later ``set`` requests. A
refused value comes back with a reason naming the parameter and the violated limit.
"""

from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)

from loco_vib.config.limits import number_in_range
from loco_vib.ros.param_client import TYPE_NAMES
from loco_vib.sim.settings import SPECS_BY_NAME, SettingError, SimulationSettings, check_spec_value

_TYPE_OF = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
            float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _python_type(spec):
    for t in (bool, int, float, str):  # bool before int: bool is an int subclass
        if isinstance(spec.default, t):
            return t
    raise TypeError(f'{spec.name}: unsupported default type {type(spec.default).__name__}')


def describe_spec(spec):
    """Human description with unit, limits and choices, as shown by `param describe`."""
    text = spec.description
    if spec.unit and spec.unit != '1':
        text += f' [{spec.unit}]'
    elif spec.unit == '1':
        text += ' [dimensionless]'
    return text


def descriptor_for(spec):
    """ParameterDescriptor for one SettingSpec (type, description with unit, range, choices, read-only)."""
    ptype = _python_type(spec)
    d = ParameterDescriptor(name=spec.name, type=_TYPE_OF[ptype], description=describe_spec(spec),
                            read_only=bool(spec.read_only))
    constraints = []
    unit = spec.shown_unit
    if ptype is float and spec.min is not None and spec.max is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
    if ptype is int and spec.min is not None and spec.max is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.min), to_value=int(spec.max), step=1)]
    if spec.min is not None and spec.max is None:
        constraints.append(f'>= {spec.min:g} {unit}'.strip())
    if spec.max is not None and spec.min is None:
        constraints.append(f'<= {spec.max:g} {unit}'.strip())
    if spec.min is not None and spec.max is not None:
        lo, hi = (str(v) if ptype is int else f'{v:g}' for v in (spec.min, spec.max))   # a seed's 2147483647 whole
        constraints.append(f'{lo} to {hi} {unit}'.strip())
    if spec.choices:
        constraints.append('one of: ' + '|'.join(spec.choices))
    d.additional_constraints = '; '.join(constraints)
    return d


def check_flag(flag, spec, value, *, lo_open=False, error=SettingError):
    """A command-line flag that becomes the numeric parameter ``spec``, checked against the spec's own
    range before the node starts, the message naming the flag (``--rate: must be <= 1000, got 5000``).
    lo_open: refuse spec.min itself (a flag given as 0 where the parameter's 0 means "off")."""
    return number_in_range(flag, value, spec.min, spec.max, lo_open=lo_open, unit=spec.shown_unit, error=error)


def _check_set_requests(node):
    """Set requests as a user means them, and refusals that name the parameter (rclpy's name none):

    - `ros2 param set NODE speed_rpm 3000` sends an INTEGER, which rclpy refuses for a DOUBLE parameter
      ("Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'"): the number is meant, and
      exact as a double below 2**53, so it is taken as that double;
    - any other type mismatch is refused as ``speed_rpm: must be of type double (0 to 4500 rpm), got
      string 'fast'``: the request goes on with a stand-in of the right type (the current value), which a
      set callback refuses with that reason (a pre-set callback can only rewrite the list);
    - an undeclared name is refused naming it: rclpy's refusal lists none ("Invalid access to
      undeclared parameter(s): []", its generator of names is used up by the any() that finds one).

    One pre-set callback per node (rclpy concatenates the lists that several of them return)."""
    if getattr(node, '_loco_vib_set_checks', False):
        return
    refused = {}          # id(stand-in Parameter) -> (that Parameter, reason), of the request being set

    def rewrite(parameters):
        undeclared = [p.name for p in parameters if not node.has_parameter(p.name)]
        if undeclared:       # the parameter services answer this exception with its text as the reason
            raise ParameterNotDeclaredException(undeclared)
        refused.clear()
        out = []
        for p in parameters:
            d = node.describe_parameter(p.name)
            if p.type_ == Parameter.Type.INTEGER and abs(p.value) < 2 ** 53 \
                    and d.type == ParameterType.PARAMETER_DOUBLE:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif p.type_.value != d.type and p.type_ != Parameter.Type.NOT_SET and not d.dynamic_typing:
                current = node.get_parameter(p.name)
                limits = f' ({d.additional_constraints})' if d.additional_constraints else ''
                reason = (f'{p.name}: must be of type {TYPE_NAMES.get(d.type, d.type)}{limits}, got '
                          f'{TYPE_NAMES.get(p.type_.value, p.type_.name)} {p.value!r}')
                refused[id(current)] = (current, reason)
                p = current
            out.append(p)
        return out

    def refuse(parameters):
        for p in parameters:
            stand_in, reason = refused.get(id(p), (None, ''))
            if stand_in is p:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(rewrite)
    node.add_on_set_parameters_callback(refuse)
    node._loco_vib_set_checks = True


def declare_specs(node, specs, on_change=None):
    """Declare ``specs`` on ``node``; returns {name: value} after start-up overrides.

    A validation callback covering exactly these names is registered first. ``on_change`` (optional)
    is called with {name: new value} after a successful set of any of these names (post-set callback,
    so refused requests never reach it). Raises rclpy's InvalidParameterValueException /
    InvalidParameterTypeException when a start-up override is refused (see ``startup_error_message``).
    """
    by_name = {s.name: s for s in specs}

    def validate(parameters):
        for p in parameters:
            spec = by_name.get(p.name)
            if spec is None:
                continue  # not ours: other callbacks decide
            try:
                check_spec_value(spec, p.value)
            except SettingError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    _check_set_requests(node)
    node.add_on_set_parameters_callback(validate)
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, descriptor_for(spec))
    if on_change is not None:
        def changed(parameters):
            mine = {p.name: p.value for p in parameters if p.name in by_name}
            if mine:
                on_change(mine)
        node.add_post_set_parameters_callback(changed)
    return {name: node.get_parameter(name).value for name in by_name}


def settings_from_values(values, base=None):
    """SimulationSettings from {name: value}, ignoring names that are not simulator settings."""
    base = base or SimulationSettings()
    return base.updated(**{k: v for k, v in values.items() if k in SPECS_BY_NAME})


def startup_error_message(exc):
    """One line for a refused start-up override (rclpy's exception text is multi-part)."""
    text = ' '.join(str(exc).split())
    return text
