"""
The bag package: the rosbag2 MCAP layout it writes, and reading damaged files.

Expected values come from the installed .msg files read here, hand-derived dependency orders,
rosbag2's documented version 9 layout (key names, QoS policy strings, INT64_MAX durations),
and the mcap library's own summary (chunk offsets) for the damage tests.
"""

from pathlib import Path
import time

from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from parabot_control import bag
import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
import yaml

SEP = '\n' + '=' * 80 + '\n'


def _msg_file(pkg, name):
    return (Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg').read_text()


def _sections(text):
    """Split a ros2msg schema into (root text, [(dep name, text), ...])."""
    parts = text.split(SEP)
    deps = []
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        assert head.startswith('MSG: '), head
        deps.append((head[len('MSG: '):], body))
    return parts[0], deps


@pytest.mark.parametrize('type_name, expected_deps', [
    # Hand-derived from the .msg files: dependencies sorted, depth first, each once.
    ('sensor_msgs/msg/JointState', ['std_msgs/Header', 'builtin_interfaces/Time']),
    ('diagnostic_msgs/msg/DiagnosticArray',
     ['diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue', 'std_msgs/Header',
      'builtin_interfaces/Time']),
    ('trajectory_msgs/msg/JointTrajectory',
     ['std_msgs/Header', 'builtin_interfaces/Time', 'trajectory_msgs/JointTrajectoryPoint',
      'builtin_interfaces/Duration']),
    ('std_msgs/msg/String', []),
])
def test_schema_is_root_definition_then_dependencies(type_name, expected_deps):
    pkg, _, name = type_name.split('/')
    root, deps = _sections(bag.message_definition(type_name))
    assert root == _msg_file(pkg, name)
    assert [d for d, _ in deps] == expected_deps
    for dep, body in deps:
        dpkg, dname = dep.split('/')
        assert body == _msg_file(dpkg, dname)


def test_schema_of_missing_type_names_it():
    with pytest.raises(LookupError, match='no_such_pkg'):
        bag.message_definition('no_such_pkg/msg/Thing')
    cls, reason = bag.message_class('no_such_pkg/msg/Thing')
    assert cls is None and 'no_such_pkg' in reason


def test_type_hash_matches_what_rmw_announces(ros_context):
    """
    The RIHS01 hash of the installed type description is the one the middleware reports.

    The RIHS01 hash from the installed type description equals the one the middleware
    reports for a live publisher of the type (rcl computes it from the type support).
    """
    node = rclpy.create_node('hash_probe', context=ros_context)
    try:
        node.create_publisher(JointState, '/hash_probe', 1)
        infos = node.get_publishers_info_by_topic('/hash_probe')
        assert len(infos) == 1
        expected = str(infos[0].topic_type_hash)
        assert expected.startswith('RIHS01_') and len(expected) == 7 + 64
        assert bag.type_hash('sensor_msgs/msg/JointState') == expected
    finally:
        node.destroy_node()


def test_qos_dict_is_rosbag2_version_9():
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7,
                     reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     deadline=Duration(seconds=1, nanoseconds=5),
                     liveliness=LivelinessPolicy.MANUAL_BY_TOPIC)
    qos.lifespan = Duration(nanoseconds=2 ** 63 - 1)   # rmw's infinite
    d = bag.qos_to_dict(qos)
    assert list(d) == ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                       'liveliness', 'liveliness_lease_duration',
                       'avoid_ros_namespace_conventions']
    assert d['history'] == 'keep_last' and d['depth'] == 7
    assert d['reliability'] == 'best_effort' and d['durability'] == 'transient_local'
    assert d['liveliness'] == 'manual_by_topic'
    assert d['deadline'] == {'sec': 1, 'nsec': 5}
    assert d['lifespan'] == {'sec': 9223372036, 'nsec': 854775807}
    back = bag.qos_from_dict(d, default_depth=1)
    assert (back.history, back.depth, back.reliability, back.durability, back.liveliness) == (
        qos.history, 7, qos.reliability, qos.durability, qos.liveliness)
    assert back.deadline == qos.deadline and back.lifespan == qos.lifespan


def test_qos_from_older_integer_layout_and_discovery_unknowns():
    # Humble/Iron (metadata version <= 8) wrote the policies as rmw enum integers.
    old = yaml.safe_load('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n'
                         '  deadline: {sec: 0, nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n'
                         '  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n'
                         '  avoid_ros_namespace_conventions: false\n')
    q = bag.qos_from_dict(bag.parse_qos_profiles(old)[0], default_depth=25)
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.VOLATILE
    assert q.history == HistoryPolicy.KEEP_LAST and q.depth == 25   # unknown history
    q = bag.qos_from_dict({'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
                           'durability': 'volatile'})
    assert q.history == HistoryPolicy.KEEP_LAST and q.depth == 10
    # Foxy-era Fast DDS wrote "infinite" as 0x7FFFFFFF s + 0xFFFFFFFF ns.
    q = bag.qos_from_dict({'deadline': {'sec': 2147483647, 'nsec': 4294967295},
                           'lifespan': {'sec': 3, 'nsec': 4}})
    assert q.deadline.nanoseconds == 2 ** 63 - 1
    assert q.lifespan.nanoseconds == 3_000_000_004


def test_malformed_qos_names_field_and_value():
    with pytest.raises(ValueError, match=r"reliability 'sometimes'"):
        bag.qos_from_dict({'reliability': 'sometimes'})
    with pytest.raises(ValueError, match=r'depth -3'):
        bag.qos_from_dict({'depth': -3})
    with pytest.raises(ValueError, match='offered_qos_profiles'):
        bag.parse_qos_profiles('just a string')


def _joint_state(k):
    m = JointState(name=['joint1', 'joint2'], position=[0.001 * k, -0.5])
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + k, 7
    return m


def _write_bag(bag_dir, n=50, chunk_size=1024, start_ns=1_000_000_000, step_ns=1_000_000):
    sent = []
    with bag.BagWriter(bag_dir, chunk_size_bytes=chunk_size) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState',
                    [QoSProfile(depth=10)])
        for k in range(n):
            data = serialize_message(_joint_state(k))
            t = start_ns + k * step_ns
            w.write('/joint_states', data, t, (100 + k) * 1_000_000_000 + 7)
            sent.append((data, t))
    return sent


def test_metadata_yaml_and_mcap_records_follow_rosbag2(tmp_path):
    d = tmp_path / 'run1'
    _write_bag(d, n=30)
    assert sorted(p.name for p in d.iterdir()) == ['metadata.yaml', 'run1_0.mcap']
    doc = yaml.safe_load((d / 'metadata.yaml').read_text())
    info = doc['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['message_count'] == 30
    assert info['starting_time'] == {'nanoseconds_since_epoch': 1_000_000_000}
    assert info['duration'] == {'nanoseconds': 29 * 1_000_000}
    assert info['relative_file_paths'] == ['run1_0.mcap']
    assert info['files'][0]['path'] == 'run1_0.mcap' and info['files'][0]['message_count'] == 30
    (topic,) = info['topics_with_message_count']
    assert topic['message_count'] == 30
    tm = topic['topic_metadata']
    assert tm['name'] == '/joint_states' and tm['type'] == 'sensor_msgs/msg/JointState'
    assert tm['serialization_format'] == 'cdr'
    assert tm['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert tm['type_description_hash'] == bag.type_hash('sensor_msgs/msg/JointState')

    with open(d / 'run1_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        (schema,) = summary.schemas.values()
        assert (schema.name, schema.encoding) == ('sensor_msgs/msg/JointState', 'ros2msg')
        (channel,) = summary.channels.values()
        assert channel.message_encoding == 'cdr'
        assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert yaml.safe_load(channel.metadata['offered_qos_profiles']) == \
            tm['offered_qos_profiles']
        assert channel.metadata['topic_type_hash'] == tm['type_description_hash']
        assert summary.chunk_indexes and all(
            c.compression == 'zstd' for c in summary.chunk_indexes)
        (record,) = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert yaml.safe_load(record.metadata['serialized_metadata']) == info
        msgs = list(reader.iter_messages())
    assert [m.log_time for _, _, m in msgs] == [1_000_000_000 + k * 1_000_000 for k in range(30)]
    assert [m.publish_time for _, _, m in msgs] == [(100 + k) * 1_000_000_000 + 7
                                                    for k in range(30)]
    assert [m.sequence for _, _, m in msgs] == list(range(1, 31))


def test_header_stamp_getter_reads_the_header():
    get = bag.header_stamp_getter(JointState)
    assert get(serialize_message(_joint_state(3))) == 103 * 1_000_000_000 + 7
    from std_msgs.msg import String
    assert bag.header_stamp_getter(String) is None


def test_writer_refuses_existing_directory_and_bad_compression(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(FileExistsError, match='taken'):
        bag.BagWriter(tmp_path / 'taken')
    with pytest.raises(ValueError, match="'brotli'"):
        bag.BagWriter(tmp_path / 'x', compression='brotli')


def test_reader_reads_back_bytes_times_and_topics(tmp_path):
    sent = _write_bag(tmp_path / 'b', n=40)
    reader = bag.BagReader(tmp_path / 'b')
    got = list(reader.messages())
    assert reader.problems == []
    assert [(m.data, m.log_time_ns) for m in got] == sent
    info = reader.info()
    assert info.topics['/joint_states'].message_count == 40
    assert info.topics['/joint_states'].type == 'sensor_msgs/msg/JointState'
    # The bare .mcap reads the same.
    assert [m.data for m in bag.BagReader(tmp_path / 'b' / 'b_0.mcap').messages()] == \
        [d for d, _ in sent]


def _chunks(path):
    with open(path, 'rb') as f:
        return sorted(make_reader(f).get_summary().chunk_indexes,
                      key=lambda c: c.chunk_start_offset)


def test_truncated_file_gives_every_complete_chunk_and_names_the_offset(tmp_path):
    sent = _write_bag(tmp_path / 'b', n=200, chunk_size=2048)
    path = tmp_path / 'b' / 'b_0.mcap'
    chunks = _chunks(path)
    assert len(chunks) >= 4
    cut_chunk = chunks[len(chunks) // 2]
    cut = cut_chunk.chunk_start_offset + cut_chunk.chunk_length // 2   # inside that chunk
    # Messages expected: those of the chunks that end before the cut (mcap's own index).
    expected = 0
    with open(path, 'rb') as f:
        reader = make_reader(f)
        for _, _, m in reader.iter_messages(log_time_order=False):
            if m.log_time <= max(c.message_end_time for c in chunks
                                 if c.chunk_start_offset + c.chunk_length <= cut):
                expected += 1
    data = path.read_bytes()
    path.write_bytes(data[:cut])
    (tmp_path / 'b' / 'metadata.yaml').unlink()            # as after a SIGKILL
    msgs, problems = bag.read_messages(tmp_path / 'b')
    assert len(msgs) == expected > 0
    assert [m.data for m in msgs] == [d for d, _ in sent[:expected]]
    assert len(problems) == 1
    p = problems[0]
    assert p.offset == cut_chunk.chunk_start_offset and 'truncated' in str(p)
    assert str(p.offset) in str(p) and 'b_0.mcap' in str(p)


def test_corrupt_chunk_is_skipped_with_its_offset_and_the_rest_is_read(tmp_path):
    sent = _write_bag(tmp_path / 'b', n=200, chunk_size=2048)
    path = tmp_path / 'b' / 'b_0.mcap'
    chunks = _chunks(path)
    bad = chunks[1]
    data = bytearray(path.read_bytes())
    pos = bad.chunk_start_offset + bad.chunk_length - 20     # inside the compressed data
    data[pos] ^= 0xFF
    path.write_bytes(bytes(data))
    reader = bag.BagReader(tmp_path / 'b')
    got = list(reader.messages())
    lost = {k for k, (_, t) in enumerate(sent)
            if bad.message_start_time <= t <= bad.message_end_time}
    assert lost and len(got) == len(sent) - len(lost)
    assert [m.data for m in got] == [d for k, (d, _) in enumerate(sent) if k not in lost]
    assert len(reader.problems) == 1
    p = reader.problems[0]
    assert p.offset == bad.chunk_start_offset and 'damaged chunk' in p.message


def test_not_an_mcap_and_missing_bag_are_named(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'definitely not mcap')
    msgs, problems = bag.read_messages(junk)
    assert msgs == [] and 'not an MCAP file' in str(problems[0]) and problems[0].offset == 0
    reader, reason = bag.open_bag(tmp_path / 'nowhere')
    assert reader is None and 'nowhere' in reason and 'no such file' in reason
    (tmp_path / 'empty').mkdir()
    reader, reason = bag.open_bag(tmp_path / 'empty')
    assert reader is None and 'no .mcap' in reason


def test_metadata_missing_file_is_named(tmp_path):
    _write_bag(tmp_path / 'b', n=5)
    (tmp_path / 'b' / 'b_0.mcap').rename(tmp_path / 'b' / 'elsewhere.mcap')
    reader, reason = bag.open_bag(tmp_path / 'b')
    assert reader is None and "'b_0.mcap' is missing" in reason


def test_default_bag_name_is_dated():
    assert bag.default_bag_name().startswith('parabot_' + time.strftime('%Y%m%d'))


def test_cli_info_and_reindex(tmp_path, capsys):
    _write_bag(tmp_path / 'b', n=12)
    assert bag._cli(['info', str(tmp_path / 'b')]) == 0
    out = capsys.readouterr().out
    assert 'messages: 12 over 0.011 s' in out
    assert '/joint_states  sensor_msgs/msg/JointState  12 messages' in out
    original = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    assert bag._cli(['reindex', str(tmp_path / 'b')]) == 2          # refuses to overwrite
    assert 'exists' in capsys.readouterr().out
    (tmp_path / 'b' / 'metadata.yaml').unlink()
    assert bag._cli(['reindex', str(tmp_path / 'b')]) == 0
    rebuilt = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    # The same document as the writer's, from the file alone.
    assert rebuilt == original
