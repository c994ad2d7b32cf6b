"""rosbag2 QoS records (no rclpy): the ``offered_qos_profiles`` string of metadata v9.

A profile is a dict with the keys rosbag2 writes, policies as the lower-case strings of v9
('keep_last', 'reliable', 'best_effort', 'volatile', 'transient_local', 'automatic', ...), durations
as {sec, nsec} ("infinite" = sec 9223372036 nsec 854775807). The integer form of v<=8 is read too.
Written by hand: rosbags keeps this format private to its own writer.
"""
import yaml

INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
_POLICIES = {'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
             'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
             'durability': ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available'),
             'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown',
                            'best_available')}
KEY_ORDER = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
             'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def qos_profile(reliability='reliable', durability='volatile', history='keep_last', depth=10,
                liveliness='automatic', deadline=None, lifespan=None, liveliness_lease_duration=None,
                avoid_ros_namespace_conventions=False):
    """One QoS profile dict (durations as {sec, nsec}; None = infinite)."""
    return normalize_profile(dict(
        history=history, depth=depth, reliability=reliability, durability=durability, deadline=deadline,
        lifespan=lifespan, liveliness=liveliness, liveliness_lease_duration=liveliness_lease_duration,
        avoid_ros_namespace_conventions=avoid_ros_namespace_conventions))


def normalize_profile(profile):
    """A profile dict with all keys, v9 policy strings and {sec, nsec} durations; ValueError if bad."""
    out = {}
    for key in KEY_ORDER:
        value = profile.get(key)
        if key in _POLICIES:
            names = _POLICIES[key]
            if isinstance(value, int) and not isinstance(value, bool):
                value = names[value] if 0 <= value < len(names) else 'unknown'
            elif isinstance(value, str):
                value = value.lower()
                if value not in names:
                    raise ValueError(f'QoS {key}: {value!r} is not one of {"|".join(names)}')
            else:
                value = 'system_default' if value is None else 'unknown'
        elif key == 'depth':
            value = int(value or 0)
        elif key == 'avoid_ros_namespace_conventions':
            value = bool(value)
        else:
            value = value if isinstance(value, dict) else INFINITE_DURATION
            value = {'sec': int(value.get('sec', 0)), 'nsec': int(value.get('nsec', 0))}
        out[key] = value
    return out


def dump_qos_profiles(profiles):
    """The v9 ``offered_qos_profiles`` string (YAML sequence in block style, as rosbag2's YAML::Dump)."""
    lines = []
    for profile in profiles:
        for i, (key, value) in enumerate(normalize_profile(profile).items()):
            lead = '  ' if i else '- '
            if isinstance(value, dict):
                lines += [f'{lead}{key}:', f'    sec: {value["sec"]}', f'    nsec: {value["nsec"]}']
            else:
                lines.append(f'{lead}{key}: {str(value).lower() if isinstance(value, bool) else value}')
    return '\n'.join(lines)


def parse_qos_profiles(text):
    """List of normalized profile dicts from an offered_qos_profiles string (v8 ints or v9 strings) or
    list; ValueError (one line) when it is not that."""
    try:
        data = yaml.safe_load(text) if isinstance(text, str) else text
        if data and not isinstance(data, list):
            raise ValueError(f'expected a YAML list, got {type(data).__name__}')
        return [normalize_profile(p) for p in data or [] if isinstance(p, dict)]
    except (yaml.YAMLError, TypeError, AttributeError, ValueError) as exc:
        raise ValueError(f'offered_qos_profiles: {str(exc).splitlines()[0]}') from None

