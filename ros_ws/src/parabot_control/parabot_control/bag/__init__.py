"""
rosbag2-compatible MCAP bags: writing (recorder_node), reading (player_node), repair.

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

The package follows rosbag2's own split: typesupport (type names, classes, definitions,
hashes), qos, metadata (metadata.yaml), storage (the MCAP file walk and its damage
handling), writer, reader, repair (recover, reindex), cli (`python -m parabot_control.bag
info|reindex`). The mcap library writes and parses the file format; this package decides
what goes in and what is damaged. Everything is imported from here: `from parabot_control
import bag; bag.BagWriter(...)`.
"""

from .cli import main as _cli
from .metadata import DEFAULT_ROS_DISTRO, dump_yaml, metadata_document, METADATA_FILE, \
    METADATA_VERSION, resolve_bag_files, TopicInfo
from .qos import INFINITE_NS, parse_qos_profiles, qos_from_dict, qos_to_dict
from .reader import BagInfo, BagMessage, BagReader, open_bag, read_messages
from .repair import recover, reindex
from .storage import BagProblem, MCAP_MAGIC, PROFILE
from .typesupport import full_type_name, header_stamp_getter, message_class, \
    message_definition, MESSAGE_ENCODING, PRIMITIVE_TYPES, SCHEMA_ENCODING, SEPARATOR, \
    split_type_name, type_hash
from .writer import BagWriter, default_bag_name

__all__ = [
    'BagInfo', 'BagMessage', 'BagProblem', 'BagReader', 'BagWriter', 'DEFAULT_ROS_DISTRO',
    'INFINITE_NS', 'MCAP_MAGIC', 'MESSAGE_ENCODING', 'METADATA_FILE', 'METADATA_VERSION',
    'PRIMITIVE_TYPES', 'PROFILE', 'SCHEMA_ENCODING', 'SEPARATOR', 'TopicInfo', '_cli',
    'default_bag_name', 'dump_yaml', 'full_type_name', 'header_stamp_getter',
    'message_class', 'message_definition', 'metadata_document', 'open_bag',
    'parse_qos_profiles', 'qos_from_dict', 'qos_to_dict', 'read_messages', 'recover',
    'reindex', 'resolve_bag_files', 'split_type_name', 'type_hash',
]
