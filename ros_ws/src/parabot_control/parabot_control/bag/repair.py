"""
Repairing a bag: a damaged .mcap rewritten whole, metadata.yaml rebuilt (`reindex`).

rosbag2_cpp's reindexer. Safe in a shared directory: every file it creates is a new one of an
unpredictable name made exclusively (mkstemp: O_CREAT | O_EXCL) in the bag directory and
then renamed into place (a rename replaces a planted link, it never writes through it); the
kept original gets a name that did not exist (a hard link, which fails rather than replace);
a bag directory, metadata.yaml or .mcap that is a symbolic link is refused, and paths in an
existing metadata.yaml that leave the bag directory are named and never read.
"""

import os
from pathlib import Path
import tempfile
from typing import Dict

from mcap.writer import CompressionType, Writer

from .metadata import metadata_document, METADATA_FILE, metadata_paths_reason, read_metadata, \
    TopicInfo, write_metadata
from .reader import BagMessage, BagReader
from .storage import BagProblem, PROFILE

MAX_KEPT_COPIES = 100


def _keep_original(path: Path) -> Path:
    """Give `path` a second name `<file>.damaged[.k]` that did not exist; return it."""
    for k in range(MAX_KEPT_COPIES):
        kept = path.with_name(path.name + ('.damaged' if k == 0 else f'.damaged.{k}'))
        try:
            os.link(path, kept, follow_symlinks=False)
            return kept
        except FileExistsError:
            continue
    raise FileExistsError(f'{path}: {MAX_KEPT_COPIES} kept copies (.damaged.*) already exist')


def recover(mcap_path):
    """
    Rewrite a damaged .mcap (truncated, corrupt chunks) into a complete file.

    The new file holds every readable message (same schemas, channels, times); the original
    is kept beside it as `<file>.damaged` (or `.damaged.<k>` if that exists). Returns the
    problems of the original (empty: nothing to do).
    """
    mcap_path = Path(mcap_path)
    if mcap_path.is_symlink():
        raise ValueError(f'{mcap_path}: is a symbolic link; refused (recover rewrites files '
                         f'in place)')
    reader = BagReader(mcap_path)
    list(reader._records(mcap_path, messages=False))
    if not reader.problems:
        return []
    fd, tmp = tempfile.mkstemp(dir=mcap_path.parent, prefix=f'.{mcap_path.name}.',
                               suffix='.recovering')
    try:
        with os.fdopen(fd, 'wb') as stream:
            os.fchmod(stream.fileno(), 0o644)
            writer = Writer(stream, compression=CompressionType.ZSTD)
            writer.start(profile=PROFILE, library='parabot_control.bag (recovered)')
            schema_ids, channel_ids = {}, {}
            for rec in reader._records(mcap_path, messages=True):
                if isinstance(rec, BagMessage):
                    writer.add_message(channel_ids[rec.topic], log_time=rec.log_time_ns,
                                       data=rec.data, publish_time=rec.publish_time_ns,
                                       sequence=rec.sequence)
                    continue
                _, channel, schema = rec
                key = (schema.name, schema.encoding, schema.data) if schema else None
                if key is not None and key not in schema_ids:
                    schema_ids[key] = writer.register_schema(*key)
                channel_ids[channel.topic] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_ids.get(key, 0),
                    dict(channel.metadata))
            writer.finish()
        _keep_original(mcap_path)
        os.replace(tmp, mcap_path)
    except BaseException:
        if os.path.lexists(tmp):
            os.unlink(tmp)
        raise
    return reader.problems


def _refused_link(bag_dir: Path):
    """Return the reason if the bag directory or one of its bag files is a link, else ''."""
    if bag_dir.is_symlink():
        return f'{bag_dir}: the bag directory is a symbolic link; refused (pass the real path)'
    for p in [bag_dir / METADATA_FILE] + sorted(bag_dir.glob('*.mcap')):
        if p.is_symlink():
            return (f'{p}: is a symbolic link; refused (reindex would read or replace a file '
                    f'outside the bag directory)')
    return ''


def reindex(bag_dir, overwrite=False):
    """
    Make a bag directory whole again, e.g. after its recorder was killed.

    Each damaged .mcap is recovered (see `recover`), then metadata.yaml is written from what
    the files hold (what `ros2 bag reindex` does). Returns (problems found, reason): reason
    is '' on success, else why nothing was done.
    """
    bag_dir = Path(bag_dir)
    meta_path = bag_dir / METADATA_FILE
    if not bag_dir.is_dir():
        return [], f'{bag_dir}: not a bag directory'
    reason = _refused_link(bag_dir)
    if reason:
        return [], reason
    if os.path.lexists(meta_path) and not overwrite:
        return [], f'{meta_path} exists (pass overwrite=True / --force to replace it)'
    files = sorted(bag_dir.glob('*.mcap'))
    if not files:
        return [], f'bag directory {bag_dir} holds no .mcap file'
    problems = []
    meta, _ = read_metadata(bag_dir)
    outside = metadata_paths_reason(bag_dir, meta) if meta else ''
    if outside:
        problems.append(BagProblem(str(meta_path), 0, f'{outside}; not read: metadata.yaml is '
                                   f'rebuilt from the files in the bag directory'))
    try:
        for f in files:
            problems += recover(f)
    except (OSError, ValueError) as exc:
        return problems, f'recovering {bag_dir}: {exc}'
    topics: Dict[str, TopicInfo] = {}
    entries = []
    for f in files:
        reader = BagReader(f)
        first = last = None
        n = 0
        for m in reader._records(f, messages=True):
            if not isinstance(m, BagMessage):      # a channel, announced before its messages
                reader._add_topic(topics, f, m[1], m[2])
                continue
            n += 1
            topics[m.topic].message_count += 1
            first = m.log_time_ns if first is None else min(first, m.log_time_ns)
            last = m.log_time_ns if last is None else max(last, m.log_time_ns)
        entries.append((f.name, first, last, n))
    write_metadata(bag_dir, metadata_document(entries, topics.values()))
    return problems, ''
