"""Message definitions for MCAP schema records, exactly as rosbag2 Jazzy writes them, and type hashes.

``message_definition('sensor_msgs/msg/PointCloud2')`` -> ('ros2msg', text): the installed .msg file
of the type, then each dependency once, depth first in sorted order, as
``\\n`` + 80 '=' + ``\\nMSG: <name as the field spells it>\\n`` + its .msg file (e.g. ``MSG:
std_msgs/Header``) -- rosbag2_cpp's LocalMessageDefinitionSource, whose names are what Foxglove's
parser resolves. Written here because no library produces rosbag2's text (rosbags' generate_msgdef
drops the comments and orders dependencies by first use, not sorted; it only knows its store's types).

Interface files are looked up in ``<prefix>/share/<pkg>/<msg|srv|action>/`` of every
AMENT_PREFIX_PATH entry, then sys.prefix. Type hashes (RIHS01) come from rosbags' typestore.
"""
import functools
import os
import re
import sys

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

PRIMITIVE_TYPES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                             'int32', 'uint32', 'int64', 'uint64', 'string'))
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')   # rosbag2's regex
_TYPE_NAME = re.compile(r'([a-zA-Z]\w*)/(?:([a-zA-Z]\w*)/)?([a-zA-Z]\w*)', re.ASCII)   # pkg/[msg/]Type


class MessageDefinitionError(LookupError):
    """An interface file that cannot be found or a type name that cannot be parsed."""


def split_type_name(msg_type):
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'msg', 'Type'); raises MessageDefinitionError."""
    if not (match := _TYPE_NAME.fullmatch(str(msg_type))):
        raise MessageDefinitionError(f'message type {msg_type!r}: expected pkg/msg/Type')
    return match[1], match[2] or 'msg', match[3]


@functools.lru_cache(maxsize=None)
def normalize_type_name(msg_type):
    """'pkg/Type' -> 'pkg/msg/Type' (the form rosbag2, rosbags and Foxglove all accept)."""
    return '/'.join(split_type_name(msg_type))


def msg_dependencies(msg_text, package):
    """Field type names of a .msg text as rosbag2 collects them: sorted, 'pkg/Type' as spelled."""
    names = {match.group(1) for match in _MSG_FIELD_TYPE.finditer(msg_text)} - PRIMITIVE_TYPES
    return sorted({name if '/' in name else f'{package}/{name}' for name in names})


def install_prefixes():
    """The install prefixes to search for ROS packages' share files: AMENT_PREFIX_PATH's entries, then
    sys.prefix (where the PyPI wheels of a venv put them; a venv sets no AMENT_PREFIX_PATH)."""
    return [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]


def ament_resource(resource_type, name):
    """Content of the ament index resource ``resource_type``/``name`` in the first install prefix that
    has it, else LookupError. ament_index_python.get_resource does the same over AMENT_PREFIX_PATH
    alone, and raises OSError when it is not set (a venv of PyPI wheels, no sourced setup file)."""
    for prefix in install_prefixes():
        path = os.path.join(prefix, 'share', 'ament_index', 'resource_index', resource_type, name)
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                return f.read()
    raise LookupError(f'{resource_type}/{name}: not in the ament index of {os.pathsep.join(install_prefixes())}')


def _msg_file(msg_type):
    """Text of ``<prefix>/share/<pkg>/msg/<Type>.msg`` in the first prefix holding it."""
    pkg, kind, name = split_type_name(msg_type)
    prefixes = install_prefixes()
    for prefix in prefixes:
        if os.path.isfile(path := os.path.join(prefix, 'share', pkg, kind, f'{name}.msg')):
            with open(path, encoding='utf-8') as f:
                return f.read()
    raise MessageDefinitionError(f'{msg_type}: no msg file under {os.pathsep.join(prefixes)} '
                                 '(is the package installed and AMENT_PREFIX_PATH set?)')


@functools.lru_cache(maxsize=None)
def message_definition(msg_type, missing_ok=False):
    """('ros2msg', text) of the complete definition of ``msg_type``, as rosbag2 stores it. When a .msg
    file is not found: MessageDefinitionError, or with missing_ok ('unknown', ''), what rosbag2 writes."""
    seen = set()

    def append(type_name):
        text = _msg_file(type_name)
        for dep in msg_dependencies(text, split_type_name(type_name)[0]):
            if dep not in seen:
                seen.add(dep)
                text += '\n' + '=' * 80 + '\nMSG: ' + dep + '\n' + append(dep)
        return text

    try:
        return 'ros2msg', append(normalize_type_name(msg_type))
    except MessageDefinitionError:
        if not missing_ok:
            raise
        return 'unknown', ''


def fix_schema_text(data):
    """``MSG: pkg/msg/Type`` delimiters (what loco_vib wrote before 0.2) -> ``MSG: pkg/Type``, the name
    ROS 2 .msg fields use, so Foxglove's parser resolves them (``bag repair`` applies it to the bytes)."""
    return re.sub(rb'^MSG: (\w+)/msg/(\w+)[ \t]*$', rb'MSG: \1/\2', data, flags=re.M)


@functools.lru_cache(maxsize=1)
def typestore():
    """rosbags' ROS 2 Jazzy typestore (the CDR codec and the RIHS01 hashes of loco_vib's bags)."""
    return get_typestore(Stores.ROS2_JAZZY)


@functools.lru_cache(maxsize=None)
def type_hash(msg_type):
    """REP-2011 type hash 'RIHS01_<64 hex>' by rosbags; types outside its Jazzy store are registered
    from their installed definition first. '' when the type cannot be found."""
    store = typestore()
    try:
        msg_type = normalize_type_name(msg_type)
        if msg_type not in store.fielddefs:
            store.register(get_types_from_msg(message_definition(msg_type)[1], msg_type))
        return store.hash_rihs01(msg_type)
    except Exception:  # noqa: BLE001 - an unparsable or unknown definition has no hash, as in rosbag2
        return ''
