"""rosbag2 ``metadata.yaml`` (version 9, as rosbag2 Jazzy writes it) and the bag errors.

Written by hand: no Python library writes rosbag2's metadata for another writer's files. Times are
integer nanoseconds (since the Unix epoch for starting_time).
"""
import dataclasses
import os

import yaml

from .qos import dump_yaml, parse_qos_profiles

METADATA_FILE = 'metadata.yaml'


class BagError(Exception):
    """A bag that cannot be opened or written (one-line message naming the path and the reason)."""


class BagWarning(UserWarning):
    """Damage that was skipped while reading (truncated file, corrupt chunk, missing summary)."""


@dataclasses.dataclass
class TopicInfo:
    """Per-topic facts a metadata.yaml records; qos_profiles: the list of dicts ([] if unparsable)."""
    name: str
    msg_type: str
    qos_yaml: str = ''
    type_hash: str = ''
    serialization_format: str = 'cdr'
    message_count: int = 0

    @property
    def qos_profiles(self):
        try:
            return parse_qos_profiles(self.qos_yaml)
        except ValueError:
            return []


@dataclasses.dataclass
class FileStats:
    """Per-file facts: name in the bag directory, message count, first and last log time (ns; not
    used without messages)."""
    path: str
    message_count: int = 0
    first_ns: int = 0
    last_ns: int = 0


def time_span(files):
    """(first, last log time in ns) of the files [FileStats] that hold messages; (0, 0) if none does."""
    held = [f for f in files if f.message_count]
    return min((f.first_ns for f in held), default=0), max((f.last_ns for f in held), default=0)


def bag_info_dict(topics, files, custom_data=None, compression=('', '')):
    """The inner ``rosbag2_bagfile_information`` mapping for topics [TopicInfo], files [FileStats];
    compression: (compression_format, compression_mode) as rosbag2 writes them, e.g. ('zstd', 'file')."""
    start, end = time_span(files)
    return {
        'version': 9, 'storage_identifier': 'mcap', 'duration': {'nanoseconds': int(end - start)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(sum(f.message_count for f in files)),
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.msg_type,
                                'serialization_format': t.serialization_format,
                                'offered_qos_profiles': t.qos_yaml, 'type_description_hash': t.type_hash},
             'message_count': int(t.message_count)} for t in topics],
        'compression_format': compression[0], 'compression_mode': compression[1],
        'relative_file_paths': [f.path for f in files],
        'files': [{'path': f.path,
                   'starting_time': {'nanoseconds_since_epoch': int(f.first_ns) if f.message_count else 0},
                   'duration': {'nanoseconds': int(f.last_ns - f.first_ns) if f.message_count else 0},
                   'message_count': int(f.message_count)} for f in files],
        'custom_data': dict(custom_data) if isinstance(custom_data, dict) and custom_data else None,
        'ros_distro': 'jazzy',
    }


def write_metadata_yaml(bag_dir, info):
    """Atomically write ``<bag_dir>/metadata.yaml`` from the inner info dict (no tmp left on failure)."""
    path = os.path.join(bag_dir, METADATA_FILE)
    tmp = path + '.tmp'
    try:
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(dump_yaml({'rosbag2_bagfile_information': info}))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def read_metadata_yaml(path):
    """The inner ``rosbag2_bagfile_information`` dict of a metadata.yaml; raises BagError."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.load(f, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))  # libyaml's if there
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror})') from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:   # the first line says where, YAML or UTF-8
        raise BagError(f'{path}: not valid YAML ({str(exc).splitlines()[0]})') from None
    if not isinstance(data, dict) or not isinstance(data.get('rosbag2_bagfile_information'), dict):
        raise BagError(f'{path}: no rosbag2_bagfile_information mapping')
    return data['rosbag2_bagfile_information']
