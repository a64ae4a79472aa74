"""
Writing a bag: one rosbag2 bag directory, `<name>/<name>_0.mcap` + metadata.yaml.

rosbag2_cpp's sequential writer with the MCAP storage: profile `ros2`, one schema per type
(ros2msg text), one channel per topic (cdr, with `offered_qos_profiles` and
`topic_type_hash` metadata), zstd/lz4 chunks, message indexes, summary, and the `rosbag2`
metadata record holding the same document as metadata.yaml.
"""

import os
from pathlib import Path
import time
from typing import Dict, Optional

from mcap.writer import CompressionType, Writer

from .metadata import DEFAULT_ROS_DISTRO, dump_yaml, metadata_document, TopicInfo, \
    write_metadata
from .qos import qos_to_dict
from .storage import PROFILE
from .typesupport import full_type_name, message_definition, MESSAGE_ENCODING, \
    SCHEMA_ENCODING, type_hash


def _clean_bag_name(name: str) -> str:
    return name.rstrip('/').split('/')[-1]


def default_bag_name(prefix='parabot') -> str:
    """Return '<prefix>_<YYYYmmdd>_<HHMMSS>' (local time)."""
    return time.strftime(f'{prefix}_%Y%m%d_%H%M%S')


class BagWriter:
    """
    Writes one rosbag2 bag directory. Not thread-safe (one executor thread calls it).

    `chunk_size_bytes` bounds what a SIGKILL can lose (the chunk being filled); `flush()`
    closes the current chunk early (the recorder calls it periodically). `close()` writes the
    summary, the `rosbag2` metadata record and metadata.yaml.
    """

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
        self._stream = open(self.path, 'xb')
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
        """
        Register a topic (once); `offered_qos`: rclpy QoSProfiles or rosbag2 dicts.

        Raises LookupError if the type's definition is not installed and none is given.
        """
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
        """Return the rosbag2_bagfile_information document (version 9)."""
        return metadata_document(
            [(self.file_name, self.start_ns, self.end_ns, self.message_count)],
            self.topics.values(), self.ros_distro)

    def close(self):
        """
        Finish the file (chunk, indexes, summary, `rosbag2` record), write metadata.yaml.

        Idempotent.
        """
        if self.closed:
            return
        self.closed = True
        doc = self.metadata()
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(doc),
                                              'ROS_DISTRO': self.ros_distro})
        self._writer.finish()
        self._stream.close()
        write_metadata(self.bag_dir, doc)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
