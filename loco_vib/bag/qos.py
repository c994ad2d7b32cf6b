"""rosbag2 QoS profile records (no rclpy): the ``offered_qos_profiles`` string of metadata v9.

A profile is a dict with the keys rosbag2 writes: history, depth, reliability, durability,
deadline, lifespan, liveliness, liveliness_lease_duration ({sec, nsec} each, "infinite" =
sec 9223372036 nsec 854775807) and avoid_ros_namespace_conventions. Policies are the lower-case
strings of metadata version 9 ('keep_last', 'reliable', 'best_effort', 'volatile',
'transient_local', 'automatic', ...). ``parse_qos_profiles`` also reads the integer form of
versions <= 8.
"""
import yaml

INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}

HISTORY = ('system_default', 'keep_last', 'keep_all', 'unknown')
RELIABILITY = ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available')
DURABILITY = ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available')
LIVELINESS = ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown', 'best_available')

_POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY, 'liveliness': LIVELINESS}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
KEY_ORDER = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
             'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def qos_profile(reliability='reliable', durability='volatile', history='keep_last', depth=10,
                liveliness='automatic', deadline=None, lifespan=None, liveliness_lease_duration=None,
                avoid_ros_namespace_conventions=False):
    """One QoS profile dict (durations as {sec, nsec}; None = infinite)."""
    profile = {'history': history, 'depth': int(depth), 'reliability': reliability, 'durability': durability,
               'deadline': dict(deadline or INFINITE_DURATION), 'lifespan': dict(lifespan or INFINITE_DURATION),
               'liveliness': liveliness,
               'liveliness_lease_duration': dict(liveliness_lease_duration or INFINITE_DURATION),
               'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}
    return normalize_profile(profile)


def normalize_profile(profile):
    """A profile dict with all keys, v9 policy strings and {sec, nsec} durations."""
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
        elif key in _DURATIONS:
            value = dict(value) if isinstance(value, dict) else dict(INFINITE_DURATION)
            value = {'sec': int(value.get('sec', 0)), 'nsec': int(value.get('nsec', 0))}
        else:
            value = bool(value)
        out[key] = value
    return out


def dump_qos_profiles(profiles):
    """The v9 ``offered_qos_profiles`` string (YAML sequence in block style, as rosbag2's YAML::Dump)."""
    lines = []
    for profile in profiles:
        p = normalize_profile(profile)
        first = True
        for key in KEY_ORDER:
            lead = '- ' if first else '  '
            first = False
            value = p[key]
            if isinstance(value, dict):
                lines.append(f'{lead}{key}:')
                lines.append(f'    sec: {value["sec"]}')
                lines.append(f'    nsec: {value["nsec"]}')
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines) if lines else ''


def parse_qos_profiles(text):
    """List of normalized profile dicts from an offered_qos_profiles string (v8 ints or v9 strings) or list."""
    if not text:
        return []
    try:
        data = yaml.safe_load(text) if isinstance(text, str) else text
    except yaml.YAMLError as exc:
        raise ValueError(f'offered_qos_profiles: not valid YAML ({str(exc).splitlines()[0]})') from None
    if not data:
        return []
    if not isinstance(data, list):
        raise ValueError(f'offered_qos_profiles: expected a YAML list, got {type(data).__name__}')
    try:
        return [normalize_profile(p) for p in data if isinstance(p, dict)]
    except (TypeError, AttributeError) as exc:
        raise ValueError(f'offered_qos_profiles: malformed profile ({exc})') from None


def describe_qos(profiles):
    """Short human text such as 'reliable/volatile keep_last(10)' ('default' if no profiles)."""
    if not profiles:
        return 'none recorded'
    texts = []
    for p in profiles:
        hist = p['history'] + (f'({p["depth"]})' if p['history'] == 'keep_last' else '')
        texts.append(f'{p["reliability"]}/{p["durability"]} {hist}')
    uniq = sorted(set(texts))
    return ', '.join(uniq) + (f' x{len(texts)}' if len(texts) > 1 else '')
