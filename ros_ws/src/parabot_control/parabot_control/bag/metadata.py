"""
metadata.yaml: the rosbag2_bagfile_information document (version 9) of a bag directory.

rosbag2_storage's metadata_io: the document a writer and `reindex` produce, the topics it
lists, which files a bag directory holds (every path it names must stay inside the bag
directory: absolute paths, `..` and links leading out are refused by name), and the one
atomic write of the file (a fresh temporary file made with mkstemp, O_EXCL, in the bag
directory, then renamed over metadata.yaml: a planted link is replaced, never written
through).
"""

from dataclasses import dataclass, field
import os
from pathlib import Path, PurePosixPath
import tempfile

import yaml

from .qos import parse_qos_profiles
from .typesupport import MESSAGE_ENCODING

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
DEFAULT_ROS_DISTRO = 'jazzy'


class _IndentedDumper(yaml.SafeDumper):
    """Block style with indented sequences, the layout yaml-cpp (rosbag2) writes."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


def dump_yaml(doc) -> str:
    """Return `doc` as YAML in the layout rosbag2 writes (block style, key order kept)."""
    return yaml.dump(doc, Dumper=_IndentedDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=1000)


@dataclass
class TopicInfo:
    """One topic of a bag, as in metadata.yaml."""

    name: str
    type: str  # noqa: A003 (the rosbag2 metadata key)
    offered_qos_profiles: list = field(default_factory=list)   # dicts (qos_to_dict)
    type_description_hash: str = ''
    serialization_format: str = MESSAGE_ENCODING
    message_count: int = 0
    schema_text: str = ''


def metadata_document(files, topics, ros_distro=DEFAULT_ROS_DISTRO) -> dict:
    """
    Return rosbag2_bagfile_information (version 9) of files and topics.

    `files`: [(name, start_ns, end_ns, count)]; `topics`: TopicInfo objects with their
    message counts.
    """
    starts = [f[1] for f in files if f[1] is not None]
    ends = [f[2] for f in files if f[2] is not None]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if starts else 0

    def span(s_ns, e_ns):
        return ({'nanoseconds_since_epoch': s_ns or 0},
                {'nanoseconds': (e_ns - s_ns) if s_ns is not None else 0})
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f[3] for f in files),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t.name, 'type': t.type,
                'serialization_format': t.serialization_format,
                'offered_qos_profiles': list(t.offered_qos_profiles),
                'type_description_hash': t.type_description_hash},
            'message_count': t.message_count} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f[0] for f in files],
        'files': [{'path': name, 'starting_time': span(s_ns, e_ns)[0],
                   'duration': span(s_ns, e_ns)[1], 'message_count': n}
                  for name, s_ns, e_ns, n in files],
        'custom_data': None,
        'ros_distro': ros_distro,
    }


def write_metadata(bag_dir, doc) -> Path:
    """
    Write `doc` as `<bag_dir>/metadata.yaml` atomically; return its path.

    The text goes to a new temporary file of an unpredictable name created exclusively
    (mkstemp: O_CREAT | O_EXCL, mode 0600, then 0644) in the bag directory, which is then
    renamed over metadata.yaml: an existing metadata.yaml that is a symbolic link is
    replaced by the file, its target is never opened.
    """
    bag_dir = Path(bag_dir)
    fd, tmp = tempfile.mkstemp(dir=bag_dir, prefix=f'.{METADATA_FILE}.', suffix='.tmp')
    try:
        with os.fdopen(fd, 'w') as stream:
            os.fchmod(stream.fileno(), 0o644)
            stream.write(dump_yaml({'rosbag2_bagfile_information': doc}))
        target = bag_dir / METADATA_FILE
        os.replace(tmp, target)
    except BaseException:
        if os.path.lexists(tmp):
            os.unlink(tmp)
        raise
    return target


def inside_bag(bag_dir, rel) -> str:
    """
    Return '' if the metadata path `rel` names a file inside `bag_dir`, else why not.

    Refused: anything but a non-empty relative path, an absolute path, a `..` component, and
    a path that resolves (through links) outside the bag directory.
    """
    if not isinstance(rel, str) or not rel:
        return f'{rel!r} is not a file name'
    pure = PurePosixPath(rel)
    if pure.is_absolute() or '..' in pure.parts:
        return (f'{rel!r} is outside the bag directory (absolute and .. paths are refused: '
                f'a bag names only its own files)')
    base = Path(bag_dir).resolve()
    real = (base / rel).resolve()
    if real != base and base not in real.parents:
        return f'{rel!r} leads outside the bag directory (a link to {str(real)!r}); refused'
    return ''


def read_metadata(bag_dir):
    """Return (metadata dict or None, reason) of a bag directory (None, '' if it has none)."""
    meta_path = Path(bag_dir) / METADATA_FILE
    if not meta_path.is_file():
        return None, ''
    try:
        doc = yaml.safe_load(meta_path.read_text())
        meta = doc['rosbag2_bagfile_information']
        if not isinstance(meta, dict):
            raise TypeError('not a mapping')
    except Exception as exc:
        return None, f'{meta_path}: not a rosbag2 metadata file ({exc})'
    return meta, ''


def metadata_paths_reason(bag_dir, meta) -> str:
    """Return '' if every path metadata.yaml names stays inside the bag, else the first one."""
    meta_path = Path(bag_dir) / METADATA_FILE
    rels = list(meta.get('relative_file_paths') or [])
    for entry in meta.get('files') or []:
        if isinstance(entry, dict) and 'path' in entry:
            rels.append(entry['path'])
    for rel in rels:
        reason = inside_bag(bag_dir, rel)
        if reason:
            return f'{meta_path}: file path {reason}'
    return ''


def resolve_bag_files(path):
    """
    Return (files, metadata dict or None, reason) of a bag.

    A bag directory (metadata.yaml's relative_file_paths, else its *.mcap files, sorted) or
    a bare .mcap. A metadata.yaml naming a file outside the bag directory is refused.
    """
    p = Path(path)
    if p.is_file():
        return [p], None, ''
    if not p.is_dir():
        return [], None, f'bag {str(p)!r}: no such file or directory'
    meta, reason = read_metadata(p)
    if reason:
        return [], None, reason
    meta_path = p / METADATA_FILE
    if meta is not None:
        if meta.get('storage_identifier', 'mcap') != 'mcap':
            return [], meta, (f'{meta_path}: storage_identifier '
                              f'{meta.get("storage_identifier")!r} is not supported (mcap only)')
        reason = metadata_paths_reason(p, meta)
        if reason:
            return [], meta, reason
        files = []
        for rel in meta.get('relative_file_paths') or []:
            f = p / rel
            if not f.is_file():
                return [], meta, f'{meta_path}: relative_file_paths entry {rel!r} is missing'
            files.append(f)
        if files:
            return files, meta, ''
    files = sorted(p.glob('*.mcap'))
    for f in files:
        reason = inside_bag(p, f.name)
        if reason:
            return [], meta, f'bag directory {str(p)!r}: {reason}'
    if not files:
        return [], meta, f'bag directory {str(p)!r} holds no .mcap file'
    return files, meta, ''


def topics_from_metadata(meta) -> dict:
    """Return {topic name: (TopicInfo, count)} of the topics metadata.yaml lists."""
    out = {}
    for entry in (meta or {}).get('topics_with_message_count') or []:
        if not isinstance(entry, dict):
            continue
        tm = entry.get('topic_metadata') or {}
        name = tm.get('name')
        if not name:
            continue
        try:
            profiles = parse_qos_profiles(tm.get('offered_qos_profiles'))
        except (ValueError, yaml.YAMLError):
            profiles = []
        info = TopicInfo(name, tm.get('type', ''), profiles,
                         tm.get('type_description_hash', ''),
                         tm.get('serialization_format', MESSAGE_ENCODING))
        out[name] = (info, entry.get('message_count', 0))
    return out
