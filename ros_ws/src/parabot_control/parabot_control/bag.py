"""rosbag2-compatible MCAP bags: writing (recorder_node) and reading (player_node).

A bag is a directory `<name>/` holding `metadata.yaml` (the version 9 layout that Jazzy's
rosbag2 writes) and `<name>_0.mcap`, the layout `ros2 bag record -s mcap` produces:

- MCAP profile `ros2`; one schema per message type, encoding `ros2msg`, named `pkg/msg/Type`,
  holding the installed .msg text of the type followed by each dependency after a line of 80
  '=' and a line `MSG: pkg/Type` (depth first, dependencies sorted, each once);
- one channel per topic, message encoding `cdr`, channel metadata `offered_qos_profiles` (the
  YAML list of the publishers' QoS, policies as strings, as rosbag2 writes it) and
  `topic_type_hash` (RIHS01 hash from the type's installed type description);
- messages: data = CDR from rclpy.serialization (or the raw bytes a raw subscription gave),
  log_time = receive time, publish_time = the header stamp where the type has one;
- zstd-compressed chunks, message indexes, summary, and a metadata record `rosbag2` whose
  `serialized_metadata` is the same document as metadata.yaml (what rosbag2's MCAP plugin
  writes when it closes a file).

The mcap library writes and parses the file format; this module only decides what goes in.
Reading walks the file record by record, so that a truncated or corrupt part is reported (with
its byte offset) and skipped while everything else is still read.
"""

from dataclasses import dataclass, field
import importlib
import io
import json
import os
from pathlib import Path
import re
import struct
import time
from typing import Dict, Iterator, List, Optional

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk, MAGIC_SIZE
from mcap.writer import CompressionType, Writer
import yaml

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
PROFILE = 'ros2'
SEPARATOR = '=' * 80
MCAP_MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
DEFAULT_ROS_DISTRO = 'jazzy'
# rmw's RMW_DURATION_INFINITE (INT64_MAX ns), as rosbag2 writes it: sec / nsec split.
INFINITE_NS = 0x7FFFFFFFFFFFFFFF
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_TYPE_RE = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$')


# --------------------------------------------------------------------------------------------
# Types: names, classes, definitions, hashes


def split_type_name(type_name: str):
    """'pkg/msg/Type' or 'pkg/Type' -> (pkg, 'msg', Type); None if it is not a type name."""
    m = _TYPE_RE.match(type_name or '')
    if not m:
        return None
    return m.group(1), m.group(2) or 'msg', m.group(3)


def full_type_name(type_name: str) -> str:
    parts = split_type_name(type_name)
    return f'{parts[0]}/{parts[1]}/{parts[2]}' if parts else type_name


def message_class(type_name: str):
    """(class, '') for an installed message type 'pkg/msg/Type', else (None, reason)."""
    parts = split_type_name(type_name)
    if parts is None:
        return None, f'{type_name!r} is not a message type name (pkg/msg/Type)'
    pkg, kind, name = parts
    try:
        module = importlib.import_module(f'{pkg}.{kind}')
    except ImportError as exc:
        return None, f'message package {pkg!r} is not installed ({exc})'
    cls = getattr(module, name, None)
    if cls is None:
        return None, f'package {pkg!r} has no message type {name!r}'
    return cls, ''


def _share_dir(pkg: str) -> Path:
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(pkg))


def _msg_dependencies(text: str, pkg: str):
    """Non-primitive field types of a .msg text, as 'pkg/Type' (sorted, unique)."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        ftype = re.sub(r'\[[^\]]*\]$', '', tokens[0])    # arrays: T[], T[3], T[<=3]
        ftype = re.sub(r'<=\d+$', '', ftype)              # bounded strings
        if ftype in PRIMITIVE_TYPES:
            continue
        if '/' not in ftype:
            ftype = f'{pkg}/{ftype}'
        parts = split_type_name(ftype)
        if parts is None:
            continue
        deps.add(f'{parts[0]}/{parts[2]}')
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of an installed type: its .msg file, then each dependency
    (depth first, sorted, once) after a line of 80 '=' and 'MSG: pkg/Type'.

    Raises LookupError (naming the type) if a definition is not installed."""
    seen = set()

    def text_of(pkg, name):
        path = _share_dir(pkg) / 'msg' / f'{name}.msg'
        if not path.is_file():
            raise LookupError(f'no installed definition {path} for {pkg}/msg/{name}')
        return path.read_text()

    def expand(pkg, name, depth):
        if depth > 50:
            raise LookupError(f'definition of {type_name} nests deeper than 50 levels')
        text = text_of(pkg, name)
        out = text
        for dep in _msg_dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dname = dep.split('/')
            out += f'\n{SEPARATOR}\nMSG: {dep}\n' + expand(dpkg, dname, depth + 1)
        return out

    parts = split_type_name(type_name)
    if parts is None:
        raise LookupError(f'{type_name!r} is not a message type name')
    try:
        return expand(parts[0], parts[2], 0)
    except Exception as exc:  # PackageNotFoundError, OSError
        if isinstance(exc, LookupError):
            raise
        raise LookupError(f'definition of {type_name}: {exc}') from exc


def type_hash(type_name: str) -> str:
    """RIHS01 type hash of an installed type, from share/<pkg>/msg/<Type>.json (the type
    description rosidl_generator_type_description writes at build time); '' if absent."""
    parts = split_type_name(type_name)
    if parts is None:
        return ''
    pkg, kind, name = parts
    try:
        path = _share_dir(pkg) / kind / f'{name}.json'
        doc = json.loads(path.read_text())
    except Exception:
        return ''
    wanted = f'{pkg}/{kind}/{name}'
    for entry in doc.get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return entry.get('hash_string', '')
    return ''


def header_stamp_getter(cls):
    """A function raw-CDR -> header stamp (ns) if `cls` starts with a std_msgs/Header field
    named header, else None. The stamp is read by rclpy's deserializer (no CDR by hand)."""
    fields = list(cls.get_fields_and_field_types().items())
    if not fields or fields[0] != ('header', 'std_msgs/Header'):
        return None
    from rclpy.serialization import deserialize_message

    def stamp_ns(data: bytes) -> int:
        stamp = deserialize_message(data, cls).header.stamp
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return stamp_ns


# --------------------------------------------------------------------------------------------
# QoS <-> the dictionaries rosbag2 writes (metadata version 9: policies as strings)


def _duration_dict(d) -> Dict[str, int]:
    ns = int(d.nanoseconds)
    if ns >= INFINITE_NS:
        ns = INFINITE_NS
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_to_dict(qos) -> dict:
    """An rclpy QoSProfile as rosbag2 (version 9) serialises it, in rosbag2's key order."""
    return {
        'history': qos.history.short_key,
        'depth': int(qos.depth),
        'reliability': qos.reliability.short_key,
        'durability': qos.durability.short_key,
        'deadline': _duration_dict(qos.deadline),
        'lifespan': _duration_dict(qos.lifespan),
        'liveliness': qos.liveliness.short_key,
        'liveliness_lease_duration': _duration_dict(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def qos_from_dict(d: dict, default_depth: int = 10):
    """QoSProfile from one rosbag2 entry (version 9 strings or version <= 8 integers); a
    keep_last depth below `default_depth` is raised to it. Raises ValueError naming the field
    for a malformed entry."""
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    def policy(key, enum):
        value = d.get(key, 'system_default')
        try:
            if isinstance(value, bool):
                raise ValueError
            if isinstance(value, int):
                result = enum(value)
            else:
                result = enum(enum.get_from_short_key(str(value)))
            # 'unknown' (what discovery may report) cannot be requested: system default.
            return enum.SYSTEM_DEFAULT if result.short_key == 'unknown' else result
        except (ValueError, KeyError):
            raise ValueError(f'offered_qos_profiles: {key} {value!r} is not a {enum.__name__}')

    def duration(key):
        value = d.get(key) or {}
        try:
            sec, nsec = int(value.get('sec', 0)), int(value.get('nsec', 0))
        except (AttributeError, TypeError, ValueError):
            raise ValueError(f'offered_qos_profiles: {key} {value!r} is not a duration')
        # The "infinite" of Foxy-era Fast DDS / Connext bags is infinite (as rosbag2 reads it).
        if sec == 0x7FFFFFFF and nsec in (0xFFFFFFFF, 0x7FFFFFFF):
            return Duration(nanoseconds=INFINITE_NS)
        return Duration(nanoseconds=min(sec * 1_000_000_000 + nsec, INFINITE_NS))

    history = policy('history', HistoryPolicy)
    depth = d.get('depth', 0)
    if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
        raise ValueError(f'offered_qos_profiles: depth {depth!r} is not a count')
    # DDS discovery does not carry the history: a recorder sees 'unknown', depth 0 (rosbag2
    # writes it so). A publisher needs one: keep_last with the recorded or the default depth.
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    if history == HistoryPolicy.KEEP_LAST:
        depth = max(depth, default_depth)
    return QoSProfile(
        history=history, depth=max(depth, 1),
        reliability=policy('reliability', ReliabilityPolicy),
        durability=policy('durability', DurabilityPolicy),
        deadline=duration('deadline'), lifespan=duration('lifespan'),
        liveliness=policy('liveliness', LivelinessPolicy),
        liveliness_lease_duration=duration('liveliness_lease_duration'),
        avoid_ros_namespace_conventions=bool(d.get('avoid_ros_namespace_conventions', False)))


def parse_qos_profiles(value) -> list:
    """The recorded offers (a YAML string as in channel metadata and version <= 8
    metadata.yaml, or the list of version 9 metadata.yaml) -> list of dicts."""
    if value is None or value == '':
        return []
    if isinstance(value, str):
        value = yaml.safe_load(value)
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        raise ValueError(f'offered_qos_profiles: expected a list of profiles, got {value!r}')
    return value


class _IndentedDumper(yaml.SafeDumper):
    """Block style with indented sequences, the layout yaml-cpp (rosbag2) writes."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


def dump_yaml(doc) -> str:
    return yaml.dump(doc, Dumper=_IndentedDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=1000)


# --------------------------------------------------------------------------------------------
# Writing


def metadata_document(files, topics, ros_distro=DEFAULT_ROS_DISTRO) -> dict:
    """rosbag2_bagfile_information (version 9) of files [(name, start_ns, end_ns, count)]
    and TopicInfo objects (with their message counts)."""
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


def _clean_bag_name(name: str) -> str:
    return name.rstrip('/').split('/')[-1]


class BagWriter:
    """Writes one rosbag2 bag directory. Not thread-safe (one executor thread calls it).

    `chunk_size_bytes` bounds what a SIGKILL can lose (the chunk being filled); `flush()`
    closes the current chunk early (the recorder calls it periodically). `close()` writes the
    summary, the `rosbag2` metadata record and metadata.yaml."""

    def __init__(self, bag_dir, chunk_size_bytes: int = 256 * 1024, compression: str = 'zstd',
                 ros_distro: Optional[str] = None):
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists():
            raise FileExistsError(f'bag directory {self.bag_dir} already exists')
        if compression not in ('zstd', 'lz4', 'none'):
            raise ValueError(f'compression {compression!r}: expected zstd, lz4 or none')
        self.bag_dir.mkdir(parents=True)
        name = _clean_bag_name(str(self.bag_dir))
        self.file_name = f'{name}_0.mcap'
        self.path = self.bag_dir / self.file_name
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO') or DEFAULT_ROS_DISTRO
        self._stream = open(self.path, 'wb')
        self._writer = Writer(
            self._stream, chunk_size=int(chunk_size_bytes),
            compression={'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                         'none': CompressionType.NONE}[compression])
        self._writer.start(profile=PROFILE, library='parabot_control.bag')
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self.topics: Dict[str, TopicInfo] = {}
        self._sequence: Dict[str, int] = {}
        self.message_count = 0
        self.start_ns: Optional[int] = None
        self.end_ns: Optional[int] = None
        self.closed = False

    def add_topic(self, name: str, type_name: str, offered_qos=(), type_description_hash=None,
                  definition: Optional[str] = None) -> TopicInfo:
        """Register a topic (once). `offered_qos`: rclpy QoSProfiles or rosbag2 dicts.
        Raises LookupError if the type's definition is not installed and none is given."""
        if name in self.topics:
            return self.topics[name]
        type_name = full_type_name(type_name)
        if definition is None:
            definition = message_definition(type_name)
        if type_description_hash is None:
            type_description_hash = type_hash(type_name)
        profiles = [q if isinstance(q, dict) else qos_to_dict(q) for q in offered_qos]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, SCHEMA_ENCODING, definition.encode())
        self._channels[name] = self._writer.register_channel(
            name, MESSAGE_ENCODING, self._schemas[type_name],
            {'offered_qos_profiles': dump_yaml(profiles) if profiles else '',
             'topic_type_hash': type_description_hash})
        info = TopicInfo(name, type_name, profiles, type_description_hash,
                         schema_text=definition)
        self.topics[name] = info
        self._sequence[name] = 0
        return info

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None):
        """Append one serialized message (CDR bytes) to `topic` (registered before)."""
        seq = self._sequence[topic] + 1
        self._sequence[topic] = seq
        self._writer.add_message(
            self._channels[topic], log_time=int(log_time_ns), data=bytes(data),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=seq)
        self.topics[topic].message_count += 1
        self.message_count += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = int(log_time_ns)
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = int(log_time_ns)

    def flush(self):
        """Close the chunk in progress and hand everything to the OS (survives a SIGKILL)."""
        if not self.closed:
            self._writer.flush()

    def metadata(self) -> dict:
        """The rosbag2_bagfile_information document (version 9)."""
        return metadata_document(
            [(self.file_name, self.start_ns, self.end_ns, self.message_count)],
            self.topics.values(), self.ros_distro)

    def close(self):
        """Finish the file (chunk, indexes, summary, `rosbag2` record) and write
        metadata.yaml. Idempotent."""
        if self.closed:
            return
        self.closed = True
        doc = self.metadata()
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(doc),
                                              'ROS_DISTRO': self.ros_distro})
        self._writer.finish()
        self._stream.close()
        tmp = self.bag_dir / (METADATA_FILE + '.tmp')
        tmp.write_text(dump_yaml({'rosbag2_bagfile_information': doc}))
        os.replace(tmp, self.bag_dir / METADATA_FILE)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --------------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str  # noqa: A003 (the rosbag2 metadata key)
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    offset: int          # byte offset in the .mcap of the record holding it (chunk or message)
    file: str


@dataclass(frozen=True)
class BagProblem:
    """A part of a file that could not be read: where, and why."""

    file: str
    offset: int
    message: str
    topic: str = ''

    def __str__(self):
        where = f'{self.file} at byte offset {self.offset}'
        return f'{where}: {self.topic + ": " if self.topic else ""}{self.message}'


@dataclass
class BagInfo:
    """What the files say about the bag (metadata.yaml if present, else the channels)."""

    files: List[Path]
    topics: Dict[str, TopicInfo]
    metadata: Optional[dict]
    problems: List[BagProblem]


def resolve_bag_files(path):
    """A bag directory (metadata.yaml's relative_file_paths, else its *.mcap files, sorted)
    or a bare .mcap -> (files, metadata dict or None, reason)."""
    p = Path(path)
    if p.is_file():
        return [p], None, ''
    if not p.is_dir():
        return [], None, f'bag {str(p)!r}: no such file or directory'
    meta = None
    meta_path = p / METADATA_FILE
    if meta_path.is_file():
        try:
            doc = yaml.safe_load(meta_path.read_text())
            meta = doc['rosbag2_bagfile_information']
            if not isinstance(meta, dict):
                raise TypeError('not a mapping')
        except Exception as exc:
            return [], None, f'{meta_path}: not a rosbag2 metadata file ({exc})'
        if meta.get('storage_identifier', 'mcap') != 'mcap':
            return [], meta, (f'{meta_path}: storage_identifier '
                              f'{meta.get("storage_identifier")!r} is not supported (mcap only)')
        files = []
        for rel in meta.get('relative_file_paths') or []:
            f = p / rel
            if not f.is_file():
                return [], meta, f'{meta_path}: relative_file_paths entry {rel!r} is missing'
            files.append(f)
        if files:
            return files, meta, ''
    files = sorted(p.glob('*.mcap'))
    if not files:
        return [], meta, f'bag directory {str(p)!r} holds no .mcap file'
    return files, meta, ''


class BagReader:
    """Reads the messages of a bag directory or a bare .mcap, in file order (the order they
    were written, i.e. receive order for a recording).

    Damaged parts do not stop the reading: each becomes a `BagProblem` (file, byte offset,
    topic where known, what is wrong) in `problems`, and the rest is read."""

    MAX_PROBLEMS_PER_FILE = 20

    def __init__(self, path):
        self.path = Path(path)
        files, meta, reason = resolve_bag_files(path)
        if reason:
            raise FileNotFoundError(reason) if not Path(path).exists() else ValueError(reason)
        self.files = files
        self.metadata = meta
        self.problems: List[BagProblem] = []
        self._reported = set()

    def _problem(self, file, offset, message, topic=''):
        key = (str(file), offset, message)
        if key in self._reported:
            return
        self._reported.add(key)
        self.problems.append(BagProblem(str(file), offset, message, topic))

    def info(self) -> BagInfo:
        """Topics (name, type, QoS offers, hash, schema, count) from the channels of every
        file (summary when present, else a scan), completed by metadata.yaml."""
        topics: Dict[str, TopicInfo] = {}
        for f in self.files:
            summary = _summary(f)
            if summary is not None and summary.channels:
                for channel in summary.channels.values():
                    self._add_topic(topics, f, channel, summary.schemas.get(channel.schema_id))
                continue
            for rec in self._records(f, messages=False):
                if isinstance(rec, tuple):
                    _, channel, schema = rec
                    self._add_topic(topics, f, channel, schema)
        counts = {}
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            tm = entry.get('topic_metadata') or {}
            counts[tm.get('name')] = entry.get('message_count', 0)
            if tm.get('name') not in topics and tm.get('name'):
                try:
                    profiles = parse_qos_profiles(tm.get('offered_qos_profiles'))
                except (ValueError, yaml.YAMLError):
                    profiles = []
                topics[tm['name']] = TopicInfo(
                    tm['name'], tm.get('type', ''), profiles,
                    tm.get('type_description_hash', ''),
                    tm.get('serialization_format', MESSAGE_ENCODING))
        for name, n in counts.items():
            if name in topics:
                topics[name].message_count = int(n or 0)
        return BagInfo(self.files, topics, self.metadata, list(self.problems))

    def _add_topic(self, topics, f, channel, schema):
        if channel.topic in topics:
            return
        try:
            profiles = parse_qos_profiles(channel.metadata.get('offered_qos_profiles', ''))
        except (ValueError, yaml.YAMLError) as exc:
            self._problem(f, 0, f'unreadable offered_qos_profiles ({exc}); using defaults',
                          channel.topic)
            profiles = []
        topics[channel.topic] = TopicInfo(
            channel.topic, schema.name if schema else '', profiles,
            channel.metadata.get('topic_type_hash', ''), channel.message_encoding,
            schema_text=schema.data.decode(errors='replace') if schema else '')

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every readable message (only those on `topics` unless it is None), in file
        order; an empty `topics` yields nothing."""
        wanted = None if topics is None else set(topics)
        for f in self.files:
            for rec in self._records(f, messages=True):
                if isinstance(rec, BagMessage) and (wanted is None or rec.topic in wanted):
                    yield rec

    # The scan: record by record with the mcap library's parsers; a record that cannot be
    # parsed is reported and skipped (its length field says where the next one starts); a
    # chunk that fails its CRC or decompression is reported and skipped as a whole.
    def _records(self, f, messages):
        schemas: Dict[int, Schema] = {}
        channels: Dict[int, Channel] = {}
        announced = set()
        unknown_channels = set()
        problems_before = len(self.problems)
        size = f.stat().st_size
        with open(f, 'rb') as fh:
            magic = fh.read(MAGIC_SIZE)
            if magic != MCAP_MAGIC:
                self._problem(f, 0, 'not an MCAP file (bad magic)')
                return
            offset = MAGIC_SIZE
            while True:
                if len(self.problems) - problems_before >= self.MAX_PROBLEMS_PER_FILE:
                    self._problem(f, offset, 'too many damaged records; rest of file skipped')
                    return
                if offset >= size:
                    self._problem(f, offset, 'file ends without a footer (truncated: the '
                                  'recording was killed or the copy is incomplete)')
                    return
                head = fh.read(9)
                if len(head) < 9:
                    self._problem(f, offset, 'file ends inside a record header (truncated)')
                    return
                opcode, length = struct.unpack('<BQ', head)
                if offset + 9 + length > size:
                    self._problem(f, offset, f'record (opcode 0x{opcode:02x}) of {length} bytes '
                                  f'runs past the end of the file at {size} (truncated or '
                                  f'corrupt length)')
                    return
                body = fh.read(length)
                rec_offset = offset
                offset += 9 + length
                if opcode == Opcode.FOOTER:
                    return
                if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK):
                    continue    # header, indexes, summary, metadata, attachments: not needed
                try:
                    record = _parse_record(opcode, body)
                except Exception as exc:
                    self._problem(f, rec_offset, f'unreadable record (opcode 0x{opcode:02x}, '
                                  f'{length} bytes): {_describe(exc)}')
                    continue
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception as exc:
                        kind = record.compression or 'uncompressed'
                        self._problem(f, rec_offset, f'damaged chunk ({kind}, log times '
                                      f'{record.message_start_time}..{record.message_end_time}'
                                      f' ns) skipped: {_describe(exc)}')
                        continue
                else:
                    inner = [record]
                for r in inner:
                    if isinstance(r, Schema):
                        schemas[r.id] = r
                    elif isinstance(r, Channel):
                        channels[r.id] = r
                        if r.id not in announced:
                            announced.add(r.id)
                            yield ('channel', r, schemas.get(r.schema_id))
                    elif isinstance(r, Message) and messages:
                        ch = channels.get(r.channel_id)
                        if ch is None:
                            if r.channel_id not in unknown_channels:
                                unknown_channels.add(r.channel_id)
                                self._problem(f, rec_offset, f'message on unknown channel id '
                                              f'{r.channel_id} (its channel record is lost)')
                            continue
                        schema = schemas.get(ch.schema_id)
                        yield BagMessage(ch.topic, schema.name if schema else '', r.data,
                                         r.log_time, r.publish_time, r.sequence, rec_offset,
                                         str(f))


def _summary(f):
    """The summary section of a finished file (None if truncated or damaged)."""
    try:
        with open(f, 'rb') as fh:
            return make_reader(fh).get_summary()
    except Exception:
        return None


def open_bag(path):
    """(BagReader, '') or (None, reason naming the path)."""
    try:
        return BagReader(path), ''
    except (OSError, ValueError) as exc:
        return None, str(exc)


def _parse_record(opcode, body):
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        rec = Schema.read(stream)
    elif opcode == Opcode.CHANNEL:
        rec = Channel.read(stream)
    elif opcode == Opcode.MESSAGE:
        rec = Message.read(stream, len(body))
    else:
        rec = Chunk.read(stream)
    return rec


def _describe(exc) -> str:
    text = str(exc) or type(exc).__name__
    return f'{type(exc).__name__}: {text}' if str(exc) else text


def read_messages(path, topics=None):
    """(list of BagMessage, list of BagProblem) of a bag: convenience for tests and tools."""
    reader = BagReader(path)
    msgs = list(reader.messages(topics))
    return msgs, reader.problems


def default_bag_name(prefix='parabot') -> str:
    return time.strftime(f'{prefix}_%Y%m%d_%H%M%S')


def recover(mcap_path):
    """Rewrite a damaged .mcap (truncated, corrupt chunks) into a complete file holding every
    readable message (same schemas, channels, times); the original is kept beside it as
    `<file>.damaged`. Returns the problems of the original (empty: nothing to do)."""
    mcap_path = Path(mcap_path)
    reader = BagReader(mcap_path)
    list(reader._records(mcap_path, messages=False))
    if not reader.problems:
        return []
    tmp = mcap_path.with_name(mcap_path.name + '.recovering')
    with open(tmp, 'wb') as stream:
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
    os.replace(mcap_path, mcap_path.with_name(mcap_path.name + '.damaged'))
    os.replace(tmp, mcap_path)
    return reader.problems


def reindex(bag_dir, overwrite=False):
    """Make a bag directory whole again, e.g. after its recorder was killed: each damaged
    .mcap is recovered (see `recover`), then metadata.yaml is written from what the files hold
    (what `ros2 bag reindex` does). Returns (problems found, reason): reason is '' on
    success, else why nothing was done."""
    bag_dir = Path(bag_dir)
    meta_path = bag_dir / METADATA_FILE
    if not bag_dir.is_dir():
        return [], f'{bag_dir}: not a bag directory'
    if meta_path.exists() and not overwrite:
        return [], f'{meta_path} exists (pass overwrite=True / --force to replace it)'
    files = sorted(bag_dir.glob('*.mcap'))
    if not files:
        return [], f'bag directory {bag_dir} holds no .mcap file'
    problems = []
    for f in files:
        problems += recover(f)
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
    doc = metadata_document(entries, topics.values())
    tmp = bag_dir / (METADATA_FILE + '.tmp')
    tmp.write_text(dump_yaml({'rosbag2_bagfile_information': doc}))
    os.replace(tmp, meta_path)
    return problems, ''


def _cli(argv=None):
    """python -m parabot_control.bag info|reindex BAG"""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m parabot_control.bag',
                                     description='rosbag2 MCAP bags: info, reindex')
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='topics, counts, time span, damaged parts')
    p_info.add_argument('bag')
    p_re = sub.add_parser('reindex', help='rebuild metadata.yaml from the .mcap files')
    p_re.add_argument('bag')
    p_re.add_argument('--force', action='store_true', help='replace an existing metadata.yaml')
    args = parser.parse_args(argv)
    if args.command == 'reindex':
        problems, reason = reindex(args.bag, overwrite=args.force)
        for p in problems:
            print(f'warning: {p}')
        if reason:
            print(f'error: {reason}')
            return 2
        print(f'wrote {Path(args.bag) / METADATA_FILE}')
        return 0
    reader, reason = open_bag(args.bag)
    if reader is None:
        print(f'error: {reason}')
        return 2
    counts: Dict[str, int] = {}
    first = last = None
    for m in reader.messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = m.log_time_ns if last is None else max(last, m.log_time_ns)
    info = reader.info()
    print(f'files:    {", ".join(str(f) for f in reader.files)}')
    print(f'messages: {sum(counts.values())}'
          + (f' over {(last - first) / 1e9:.3f} s' if first is not None else ''))
    for name, t in sorted(info.topics.items()):
        print(f'  {name}  {t.type}  {counts.get(name, 0)} messages')
    for p in reader.problems:
        print(f'damaged:  {p}')
    return 1 if reader.problems else 0


if __name__ == '__main__':
    raise SystemExit(_cli())
