"""rosbag2 QoS records (no rclpy): the ``offered_qos_profiles`` string of metadata v9.

A profile is the dict of rosbags' ``dump_qos_v9``: the keys rosbag2 writes, policies as the lower-case
strings of v9 ('keep_last', 'reliable', 'best_effort', 'volatile', 'transient_local', 'automatic', ...;
'unknown' for values it does not know), durations as {sec, nsec} ("infinite" = sec 9223372036 nsec
854775807). Parsing (v9 strings, v<=8 integers) by rosbags; the string is dumped here by PyYAML because
rosbags' writer stores v9 profiles as a YAML list, rosbag2 as one YAML string (its YAML::Dump).
"""
import yaml
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
_DUMPED = {}   # repr(profiles) -> string: PyYAML takes 0.15 ms, and the same profiles come again
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)   # libyaml's emitter: 10x the pure-Python one


def dump_yaml(data):
    """Block-style YAML, keys in order (the QoS string and metadata.yaml)."""
    return yaml.dump(data, Dumper=_DUMPER, default_flow_style=False, sort_keys=False, allow_unicode=True,
                     width=1 << 20)


def qos_profile(reliability='reliable', durability='volatile', history='keep_last', depth=10,
                liveliness='automatic', deadline=None, lifespan=None, liveliness_lease_duration=None,
                avoid_ros_namespace_conventions=False):
    """One QoS profile dict (durations as {sec, nsec}; None = infinite)."""
    return parse_qos_profiles([dict(
        history=history, depth=depth, reliability=reliability, durability=durability,
        deadline=deadline or INFINITE_DURATION, lifespan=lifespan or INFINITE_DURATION, liveliness=liveliness,
        liveliness_lease_duration=liveliness_lease_duration or INFINITE_DURATION,
        avoid_ros_namespace_conventions=avoid_ros_namespace_conventions)])[0]


def parse_qos_profiles(profiles):
    """List of profile dicts from an offered_qos_profiles string (v9 strings or v8 integers) or a list of
    profile dicts; ValueError (one line) when it is not that."""
    try:
        return [dict(p, depth=int(p['depth']), avoid_ros_namespace_conventions=bool(
            p['avoid_ros_namespace_conventions'])) for p in dump_qos_v9(parse_qos(profiles))]
    except KeyError as exc:
        raise ValueError(f'offered_qos_profiles: a profile without the key {exc}') from None
    except (ReaderError, TypeError, AttributeError, ValueError) as exc:
        first = str(exc).splitlines()[0]
        raise ValueError(f'offered_qos_profiles: not a list of QoS profiles ({first})') from None


def dump_qos_profiles(profiles):
    """The v9 ``offered_qos_profiles`` string (YAML sequence in block style, as rosbag2's YAML::Dump)."""
    key = repr(parsed := parse_qos_profiles(profiles))
    if key not in _DUMPED:
        _DUMPED[key] = dump_yaml(parsed).rstrip('\n')
    return _DUMPED[key]
