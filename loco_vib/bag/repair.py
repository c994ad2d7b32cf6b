"""Rewrite a damaged bag (killed recorder, truncated or corrupt file) into a finished one: each file
without summary or with damaged chunks is read by the bag reader and its readable messages, schemas
(``MSG:`` names fixed for Foxglove) and channels (QoS, type hash) written by the bag writer's file
class; the original stays as ``<file>.orig``; metadata.yaml is rewritten. A ``.mcap.zstd`` file (rosbag2's
file compression) is written back zstd-compressed; messages that were zstd frames (compression mode
message) are written decompressed, in every file, so metadata.yaml's empty compression keys are true."""
import os

import zstandard

from .metadata import BagError, write_metadata_yaml
from .msgdef import fix_schema_text
from .reader import ZSTD_SUFFIX, open_bag
from .writer import McapFile


def _rewrite(f, tmp, info):
    """Write the readable messages of f (a reader _File) in file order, with its schemas and channels, to
    tmp as the bag writer writes (chunks, summary, rosbag2 metadata record)."""
    out = McapFile(tmp)
    try:
        schema_ids = {0: 0}
        for s in f.schemas.values():
            data = fix_schema_text(s.data) if s.encoding == 'ros2msg' else s.data
            schema_ids[s.id] = out.register_schema(s.name, s.encoding, data)
        channel_ids = {c.id: out.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                  c.metadata) for c in f.channels.values()}
        for _, _, ci in f.segments():
            for m in f.chunk_messages(ci):
                if m.channel_id in channel_ids:
                    out.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time)
        out.close(info)
    except OSError:
        out.abort()
        raise


def _compress_file(src, dst):
    """zstd-compress the file src into dst (rosbag2's file compression: one zstd stream of the .mcap)."""
    with open(src, 'rb') as fin, open(dst, 'wb') as fout:
        zstandard.ZstdCompressor().copy_stream(fin, fout)


def repair_bag(path, *, keep_original=True, force=False, warn=None):
    """Repair the bag at ``path`` in place. Returns a dict:

    files_rewritten [paths], files_ok [paths], message_count (readable messages in the bag),
    messages_per_file {path: n}, warnings [str] (the damage found).
    force: rewrite every file even when it looks complete (a bag of zstd-compressed messages always has
    every file rewritten, decompressed). Raises BagError when a file cannot be
    written (disk full...), leaving that file's original in place.
    """
    with open_bag(path, warn=warn or (lambda _msg: None)) as bag:
        bag.verify()   # every chunk read: the counts and times are what is readable, the damage is warned
        info = bag.info()
        report = {'files_rewritten': [], 'files_ok': [], 'message_count': bag.message_count,
                  'messages_per_file': {f.path: s.message_count for f, s in zip(bag.files, bag.file_stats)},
                  'warnings': list(bag.warnings)}
        force = force or bag.message_compressed
        for f in bag.files:
            if f.complete and not f.damaged and not force:
                report['files_ok'].append(f.path)
                continue
            tmp = f.path + '.repair_tmp'
            try:
                if f.path.endswith(ZSTD_SUFFIX):
                    _rewrite(f, tmp + '.mcap', info)
                    _compress_file(tmp + '.mcap', tmp)
                else:
                    _rewrite(f, tmp, info)
            except OSError as exc:
                for leftover in (tmp, tmp + '.mcap'):
                    if os.path.exists(leftover):
                        os.remove(leftover)
                raise BagError(f'{f.path}: cannot write the repaired file ({exc.strerror or exc}); '
                               'the original is unchanged') from None
            if os.path.exists(tmp + '.mcap'):
                os.remove(tmp + '.mcap')
            report['files_rewritten'].append(f.path)
            f.close()
            if keep_original:
                os.replace(f.path, f.path + '.orig')
            os.replace(tmp, f.path)
        if os.path.isdir(bag.path):
            try:
                write_metadata_yaml(bag.path, info)
            except OSError as exc:
                raise BagError(f'{bag.path}: cannot write metadata.yaml ({exc.strerror or exc})') from None
    return report
