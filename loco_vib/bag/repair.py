"""Rewrite a damaged bag (killed recorder, truncated or corrupt file) into a finished one.

Every MCAP file that lacks its summary or had damaged chunks is rewritten with the messages that
are still readable (log-time order), its schemas and channels (QoS and type hash kept), a summary
with Statistics and a ``rosbag2`` metadata record; the original is kept next to it as
``<file>.orig`` unless ``keep_original=False``. For a bag directory, metadata.yaml is rewritten
from what the repaired files hold.
"""
import os

from .mcapio import McapFileWriter
from .metadata import FileStats, TopicStats, bag_info_dict, dump_yaml, write_metadata_yaml
from .reader import open_bag
from .writer import LIBRARY


def repair_bag(path, *, keep_original=True, force=False, warn=None):
    """Repair the bag at ``path`` in place. Returns a dict:

    files_rewritten [paths], files_ok [paths], message_count (readable messages in the bag),
    messages_per_file {path: n}, warnings [str] (the damage found).
    force: rewrite every file even when it looks complete.
    """
    bag = open_bag(path, warn=warn or (lambda _msg: None))
    report = {'files_rewritten': [], 'files_ok': [], 'message_count': 0, 'messages_per_file': {},
              'warnings': list(bag.warnings)}
    try:
        file_stats = []
        topic_counts = {name: 0 for name in bag.topics}
        for f in list(bag.files):
            n_warn = len(bag.warnings)
            # Read the file once to learn whether any chunk is damaged before deciding to rewrite it.
            msgs = list(bag.messages(files={f.path}, with_publish_time=True))
            damaged = len(bag.warnings) > n_warn or not f.complete
            for topic, _, _, _, _ in msgs:
                topic_counts[topic] += 1
            start = msgs[0][2] if msgs else 0
            end = msgs[-1][2] if msgs else 0
            stats = FileStats(os.path.basename(f.path), start, end - start, len(msgs))
            file_stats.append(stats)
            report['messages_per_file'][f.path] = len(msgs)
            report['message_count'] += len(msgs)
            if not (damaged or force):
                report['files_ok'].append(f.path)
                continue
            tmp = f.path + '.repair_tmp'
            if os.path.exists(tmp):
                os.remove(tmp)
            w = McapFileWriter(tmp, profile='ros2', library=LIBRARY + ' (repair)')
            channel_ids = {}
            for sid, (name, enc, data) in sorted(f.schemas.items()):
                w.add_schema(sid, name, enc, data)
            for cid, (sid, topic, enc, meta) in sorted(f.channels.items()):
                w.add_channel(cid, sid if sid in f.schemas else 0, topic, enc, meta)
                channel_ids[topic] = cid
            for topic, _, log_time, data, pub in msgs:
                w.add_message(channel_ids[topic], log_time, data, pub)
            info = _info(bag, topic_counts, file_stats)
            w.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(info)})
            w.finish()
            report['files_rewritten'].append(f.path)
            f.close()
            bag.files.remove(f)
            if keep_original:
                os.replace(f.path, f.path + '.orig')
            os.replace(tmp, f.path)
        if os.path.isdir(bag.path):
            write_metadata_yaml(bag.path, _info(bag, topic_counts, file_stats))
    finally:
        bag.close()
    return report


def _info(bag, topic_counts, file_stats):
    topics = [TopicStats(t.name, t.msg_type, t.qos_yaml, t.type_hash, t.serialization_format or 'cdr',
                         topic_counts.get(t.name, 0))
              for t in bag.topics.values()]
    custom = (bag.metadata or {}).get('custom_data')
    return bag_info_dict(topics, file_stats, custom if isinstance(custom, dict) else None)
