"""Message definitions for bag schemas, read from the installed ROS interface files (no rclpy).

``message_definition('sensor_msgs/msg/PointCloud2')`` returns the rosbag2 ``ros2msg`` text: the
type's own ``.msg`` file verbatim, then for every dependency (depth first, each once) a line of 80
``=``, a line ``MSG: pkg/msg/Type`` and that type's ``.msg`` text. ``type_hash`` returns the
REP-2011 hash ``RIHS01_<sha256 hex>`` from the ``<Type>.json`` type description that rosidl
installs next to the ``.msg`` file.

Share directories searched: every entry of ``AMENT_PREFIX_PATH`` (``<prefix>/share``), then
``sys.prefix/share``.
"""
import functools
import json
import os
import sys

DELIMITER = '=' * 80 + '\n'

PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring',
))


class MessageDefinitionError(LookupError):
    """An interface file that cannot be found or a type name that cannot be parsed."""


def share_dirs():
    """The share directories searched for interface files, in priority order."""
    dirs = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(os.path.join(prefix, 'share'))
    dirs.append(os.path.join(sys.prefix, 'share'))
    seen = set()
    return [d for d in dirs if not (d in seen or seen.add(d))]


def split_type_name(msg_type):
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'msg', 'Type'); raises MessageDefinitionError."""
    parts = msg_type.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise MessageDefinitionError(f'message type {msg_type!r}: expected pkg/msg/Type')
    return tuple(parts)


def normalize_type_name(msg_type):
    """'pkg/Type' -> 'pkg/msg/Type' (the form rosbag2, rosbags and Foxglove all accept)."""
    return '/'.join(split_type_name(msg_type))


def find_interface_file(msg_type, extension):
    """Path of ``share/<pkg>/<msg>/<Type>.<extension>`` or None."""
    pkg, kind, name = split_type_name(msg_type)
    for share in share_dirs():
        path = os.path.join(share, pkg, kind, f'{name}.{extension}')
        if os.path.isfile(path):
            return path
    return None


def _read_text(path):
    with open(path, encoding='utf-8') as f:
        return f.read()


def msg_dependencies(msg_text, package):
    """Full names ('pkg/msg/Type') of the non-primitive field types in a .msg text, in order."""
    deps = []
    for line in msg_text.splitlines():
        line = line.strip()
        if not line or line.startswith('#'):
            continue
        type_token = line.split()[0]
        base = type_token.split('[', 1)[0].split('<=', 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        if '/' in base:
            full = normalize_type_name(base)
        elif base == 'Header':
            full = 'std_msgs/msg/Header'
        else:
            full = f'{package}/msg/{base}'
        if full not in deps:
            deps.append(full)
    return deps


@functools.lru_cache(maxsize=None)
def message_definition(msg_type):
    """(encoding, text) of the complete definition of ``msg_type`` for an MCAP schema record.

    encoding is 'ros2msg' when every .msg file is found, else 'ros2idl' when the type's .idl files
    are, else raises MessageDefinitionError.
    """
    msg_type = normalize_type_name(msg_type)
    try:
        return 'ros2msg', _full_text(msg_type, 'msg')
    except MessageDefinitionError:
        try:
            return 'ros2idl', _full_text(msg_type, 'idl')
        except MessageDefinitionError:
            pass
        raise


def _full_text(msg_type, fmt):
    seen = {msg_type}
    parts = []

    def add(type_name, delimited):
        path = find_interface_file(type_name, fmt)
        if path is None:
            raise MessageDefinitionError(
                f'{type_name}: no {fmt} file in {os.pathsep.join(share_dirs())} (is the package installed and '
                'AMENT_PREFIX_PATH set?)')
        text = _read_text(path)
        if not text.endswith('\n'):
            text += '\n'
        if delimited:
            parts.append(DELIMITER + ('MSG: ' if fmt == 'msg' else 'IDL: ') + type_name + '\n')
        parts.append(text)
        if fmt != 'msg':
            deps = _idl_dependencies(text)
        else:
            deps = msg_dependencies(text, split_type_name(type_name)[0])
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                add(dep, True)

    add(msg_type, fmt != 'msg')
    return ''.join(parts)


def _idl_dependencies(idl_text):
    deps = []
    for line in idl_text.splitlines():
        line = line.strip()
        if line.startswith('#include "') and line.endswith('.idl"'):
            inc = line[len('#include "'):-len('.idl"')]
            parts = inc.split('/')
            if len(parts) == 3:
                deps.append(inc)
    return deps


@functools.lru_cache(maxsize=None)
def type_hash(msg_type):
    """REP-2011 type hash 'RIHS01_<64 hex>' from the installed type description, or '' if absent."""
    msg_type = normalize_type_name(msg_type)
    path = find_interface_file(msg_type, 'json')
    if path is None:
        return ''
    try:
        with open(path, encoding='utf-8') as f:
            description = json.load(f)
    except (OSError, ValueError):
        return ''
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == msg_type:
            return entry.get('hash_string', '')
    return ''
