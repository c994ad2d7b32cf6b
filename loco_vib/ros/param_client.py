"""Parameters of a remote node without the ros2 CLI: a synchronous wrapper around AsyncParameterClient.

    client = ParamClient(node, '/loco_vib_simulator')      # node: any rclpy Node of the caller
    client.wait()                                            # -> bool (parameter services discovered)
    client.set({'speed_rpm': 2000.0})                       # -> [('speed_rpm', True, '')]
    client.get(['speed_rpm'])                               # -> {'speed_rpm': 2000.0}

Values typed on a command line are parsed like `ros2 param set` does (YAML scalar -> bool / int /
float / string, YAML lists -> arrays), in the YAML of loco_vib's files (``config.loader.yaml_load``:
``1e5`` is a float there, a string to plain PyYAML); ``coerce_to_type`` additionally turns an integer into a float
when the remote parameter is a double, so `set NODE speed_rpm 3000` works.
"""
import time

import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from loco_vib.config.loader import yaml_load

TYPE_NAMES = {
    ParameterType.PARAMETER_NOT_SET: 'not set',
    ParameterType.PARAMETER_BOOL: 'bool',
    ParameterType.PARAMETER_INTEGER: 'integer',
    ParameterType.PARAMETER_DOUBLE: 'double',
    ParameterType.PARAMETER_STRING: 'string',
    ParameterType.PARAMETER_BYTE_ARRAY: 'byte array',
    ParameterType.PARAMETER_BOOL_ARRAY: 'bool array',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'integer array',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'double array',
    ParameterType.PARAMETER_STRING_ARRAY: 'string array',
}


class ParamClientError(RuntimeError):
    """The remote node did not answer (not running, wrong name or domain)."""


def parse_value(text):
    """A command-line value as `ros2 param set` reads it: YAML scalar/list -> Python value, else the string."""
    try:
        value = yaml_load(text)     # the loaders' YAML: 1e5 is a number, as in a params or config file
    except yaml.YAMLError:
        return text
    if value is None:
        return text
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list) and value and all(isinstance(v, type(value[0])) for v in value) \
            and isinstance(value[0], (bool, int, float, str)):
        return value
    return text


def coerce_to_type(value, ptype):
    """Make an int acceptable for a DOUBLE (array) parameter; leave everything else unchanged."""
    if ptype == ParameterType.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if ptype == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list) and \
            all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return value


def format_value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    return str(value)


def format_descriptor(d):
    """Multi-line text of a ParameterDescriptor, like `ros2 param describe`."""
    lines = [f'Parameter name: {d.name}', f'  Type: {TYPE_NAMES.get(d.type, d.type)}']
    if d.description:
        lines.append(f'  Description: {d.description}')
    if d.additional_constraints:
        lines.append(f'  Constraints: {d.additional_constraints}')
    if d.read_only:
        lines.append('  Read only: true')
    for r in d.floating_point_range:
        lines.append(f'  Range: {r.from_value:g} to {r.to_value:g}' + (f', step {r.step:g}' if r.step else ''))
    for r in d.integer_range:
        lines.append(f'  Range: {r.from_value} to {r.to_value}' + (f', step {r.step}' if r.step > 1 else ''))
    return '\n'.join(lines)


class ParamClient:
    """Blocking parameter calls to ``remote_node`` (fully qualified name, e.g. '/axle1/loco_vib_simulator').

    With ``executor`` given, futures are completed by spinning it; with ``spin=False`` another thread
    is assumed to spin ``node`` and the calls just wait on the futures.
    """

    def __init__(self, node, remote_node, executor=None, timeout_s=5.0, spin=True):
        if not remote_node.startswith('/'):
            remote_node = '/' + remote_node
        self.remote_node = remote_node
        self.node = node
        self.executor = executor
        self.timeout_s = float(timeout_s)
        self.spin = spin
        self._client = AsyncParameterClient(node, remote_node)

    def wait(self, timeout_s=None):
        """True when the remote parameter services are available within ``timeout_s``."""
        return self._client.wait_for_services(timeout_sec=self.timeout_s if timeout_s is None else timeout_s)

    def _result(self, future, what):
        deadline = time.monotonic() + self.timeout_s
        while not future.done():
            left = deadline - time.monotonic()
            if left <= 0:
                future.cancel()
                raise ParamClientError(f'{self.remote_node}: no answer to {what} within {self.timeout_s:g} s')
            if not self.spin:
                time.sleep(0.01)
            elif self.executor is not None:
                self.executor.spin_once(timeout_sec=min(left, 0.1))
            else:
                import rclpy
                rclpy.spin_until_future_complete(self.node, future, timeout_sec=min(left, 0.1))
        exc = future.exception()
        if exc is not None:
            raise ParamClientError(f'{self.remote_node}: {what} failed: {exc}')
        return future.result()

    def list(self, prefixes=()):
        result = self._result(self._client.list_parameters(list(prefixes)), 'list_parameters')
        return sorted(result.result.names)

    def types(self, names):
        result = self._result(self._client.get_parameter_types(list(names)), 'get_parameter_types')
        return dict(zip(names, result.types))

    def get(self, names):
        """{name: Python value}; an undeclared name maps to None."""
        names = list(names)
        result = self._result(self._client.get_parameters(names), 'get_parameters')
        if len(result.values) != len(names):   # rclpy answers [] when any name is undeclared
            declared = [n for n, t in self.types(names).items() if t != ParameterType.PARAMETER_NOT_SET]
            values = self.get(declared) if 0 < len(declared) < len(names) else {}
            return {n: values.get(n) for n in names}
        return {n: (None if v.type == ParameterType.PARAMETER_NOT_SET else parameter_value_to_python(v))
                for n, v in zip(names, result.values)}

    def describe(self, names):
        result = self._result(self._client.describe_parameters(list(names)), 'describe_parameters')
        return list(result.descriptors)

    def set(self, values, coerce=True):
        """Set each parameter (non-atomic); returns [(name, successful, reason)] in order."""
        names = list(values)
        if coerce:
            types = self.types(names)
            values = {n: coerce_to_type(values[n], types.get(n)) for n in names}
        params = [Parameter(n, value=values[n]) for n in names]
        result = self._result(self._client.set_parameters(params), 'set_parameters')
        return [(n, r.successful, r.reason) for n, r in zip(names, result.results)]
