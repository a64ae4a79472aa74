"""
Reading a bag: its messages in file order, its topics, and every damaged part named.

rosbag2_cpp's reader: a bag directory (or a bare .mcap) is read file by file with the
storage walk (storage.McapScan). The schemas and channels of a finished file come first from
its summary section (when its CRC matches), so that a damaged chunk that held the Schema and
Channel records does not take the messages of the intact chunks with it; Schema and Channel
records met in the data complete them (a file without a summary: killed recorder).
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, List, Optional

from mcap.records import Channel, Message, Schema
import yaml

from .metadata import resolve_bag_files, TopicInfo, topics_from_metadata
from .qos import parse_qos_profiles
from .storage import BagProblem, MAX_PROBLEMS_PER_FILE, McapScan, read_summary


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: its topic, type, CDR bytes, times and where it was read."""

    topic: str
    type: str  # noqa: A003 (the rosbag2 metadata key)
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    offset: int          # byte offset in the .mcap of the record holding it (chunk or message)
    file: str


@dataclass
class BagInfo:
    """What the files say about the bag (metadata.yaml if present, else the channels)."""

    files: List[Path]
    topics: Dict[str, TopicInfo]
    metadata: Optional[dict]
    problems: List[BagProblem]


class BagReader:
    """
    Reads the messages of a bag directory or a bare .mcap, in file order.

    File order is the order they were written, i.e. receive order for a recording. Damaged
    parts do not stop the reading: each becomes a `BagProblem` (file, byte offset, topic
    where known, what is wrong) in `problems`, and the rest is read.
    """

    MAX_PROBLEMS_PER_FILE = MAX_PROBLEMS_PER_FILE

    def __init__(self, path):
        self.path = Path(path)
        files, meta, reason = resolve_bag_files(path)
        if reason:
            raise FileNotFoundError(reason) if not Path(path).exists() else ValueError(reason)
        self.files = files
        self.metadata = meta
        self.problems: List[BagProblem] = []
        self._reported = set()
        self._summaries = {}

    def _problem(self, file, offset, message, topic=''):
        key = (str(file), offset, message)
        if key in self._reported:
            return
        self._reported.add(key)
        self.problems.append(BagProblem(str(file), offset, message, topic))

    def _summary(self, f):
        """Return the file's trusted summary (read once; a damaged one is reported)."""
        if f not in self._summaries:
            summary, offset, problem = read_summary(f)
            if problem:
                self._problem(f, offset, problem)
            self._summaries[f] = summary
        return self._summaries[f]

    def info(self) -> BagInfo:
        """
        Return the topics (name, type, QoS offers, hash, schema, count) of the bag.

        From the channels of every file (summary when present, else a scan), completed by
        metadata.yaml.
        """
        topics: Dict[str, TopicInfo] = {}
        for f in self.files:
            summary = self._summary(f)
            if summary is not None and summary.channels:
                for channel in summary.channels.values():
                    self._add_topic(topics, f, channel, summary.schemas.get(channel.schema_id))
                continue
            for rec in self._records(f, messages=False):
                if isinstance(rec, tuple):
                    _, channel, schema = rec
                    self._add_topic(topics, f, channel, schema)
        listed = topics_from_metadata(self.metadata)
        for name, (topic, count) in listed.items():
            topics.setdefault(name, topic)
        for name, (_, count) in listed.items():
            topics[name].message_count = int(count or 0)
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
        """
        Yield every readable message (only those on `topics` unless it is None).

        In file order; an empty `topics` yields nothing.
        """
        wanted = None if topics is None else set(topics)
        for f in self.files:
            for rec in self._records(f, messages=True):
                if isinstance(rec, BagMessage) and (wanted is None or rec.topic in wanted):
                    yield rec

    def _records(self, f, messages):
        """
        Yield the channels and (with `messages`) the messages of one file, in file order.

        A channel is ('channel', Channel, Schema or None), yielded before its first message;
        a message is a BagMessage.
        """
        summary = self._summary(f)
        schemas: Dict[int, Schema] = dict(summary.schemas) if summary else {}
        channels: Dict[int, Channel] = dict(summary.channels) if summary else {}
        announced = set()
        unknown_channels = set()
        scan = McapScan(f, lambda offset, text: self._problem(f, offset, text),
                        summary.chunk_offsets if summary else ())
        for rec_offset, r in scan.records():
            if isinstance(r, Schema):
                schemas.setdefault(r.id, r)
            elif isinstance(r, Channel):
                channels.setdefault(r.id, r)
                if r.id not in announced:
                    announced.add(r.id)
                    yield ('channel', channels[r.id], schemas.get(channels[r.id].schema_id))
            elif isinstance(r, Message) and messages:
                ch = channels.get(r.channel_id)
                if ch is None:
                    if r.channel_id not in unknown_channels:
                        unknown_channels.add(r.channel_id)
                        self._problem(f, rec_offset, f'message on unknown channel id '
                                      f'{r.channel_id} (its channel record is lost)')
                    continue
                schema = schemas.get(ch.schema_id)
                if r.channel_id not in announced:     # known from the summary only
                    announced.add(r.channel_id)
                    yield ('channel', ch, schema)
                yield BagMessage(ch.topic, schema.name if schema else '', r.data,
                                 r.log_time, r.publish_time, r.sequence, rec_offset, str(f))


def open_bag(path):
    """Return (BagReader, '') or (None, reason naming the path)."""
    try:
        return BagReader(path), ''
    except (OSError, ValueError) as exc:
        return None, str(exc)


def read_messages(path, topics=None):
    """Return (list of BagMessage, list of BagProblem) of a bag (for tests and tools)."""
    reader = BagReader(path)
    msgs = list(reader.messages(topics))
    return msgs, reader.problems
