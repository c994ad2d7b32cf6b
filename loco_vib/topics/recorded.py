"""The simulator's streams among a recorded bag's topics, under whatever namespace they were recorded.

One definition for the bag readers that need the acceleration blocks and the shaft speeds
(``loco_vib.monitor.bag_analysis``, ``loco_vib.dataset.windows``).
"""
from loco_vib.topics import ACCEL_MARK, JOINT_STATE, POINT_CLOUD2, SPEED_SUFFIX


class NoAccelerationTopics(ValueError):
    """A bag without the acceleration topics asked for: ``<bag>: no acceleration topics (...)``."""


def recorded_streams(topics, path, points=None):
    """({accel topic: (namespace prefix, point)}, {shaft-speed topic: namespace prefix}) among a
    bag's ``topics`` ({name: info with .msg_type}), in the bag's topic order. points: the points to
    keep (None: all). Raises NoAccelerationTopics naming ``path`` when no acceleration topic is left, or
    when none of them holds a message (``info.message_count``: a recording stopped before its first block)."""
    accel_topics = {}
    speed_topics = {}
    for name, info in topics.items():
        if ACCEL_MARK in name and info.msg_type == POINT_CLOUD2:
            prefix, point = name.split(ACCEL_MARK, 1)
            if points is None or point in points:
                accel_topics[name] = (prefix, point)
        elif name.endswith(SPEED_SUFFIX) and info.msg_type == JOINT_STATE:
            speed_topics[name] = name[:-len(SPEED_SUFFIX)]
    if not accel_topics:
        raise NoAccelerationTopics(f'{path}: no acceleration topics (*/{ACCEL_MARK}<point>, PointCloud2)'
                                   + (f' for points {sorted(points)}' if points else ''))
    if not any(topics[name].message_count for name in accel_topics):
        raise NoAccelerationTopics(f'{path}: no acceleration messages ({", ".join(accel_topics)} '
                                   f'recorded none)')
    return accel_topics, speed_topics
