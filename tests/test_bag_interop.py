"""
Interop: our bags open in the readers users have, and their bags play through our player.

- A bag recorded by recorder_node (its own process; messages published from here) is read back
  by rosbags (rosbag2 Reader on the directory, with its Jazzy typestore, and AnyReader with the
  definitions embedded in the bag) and by the mcap reader with mcap-ros2-support's decoder
  (which builds its decoder from our ros2msg schema text); every message decodes and equals
  what was published.
- A bag written by rosbags' own rosbag2 Writer (MCAP, version 9) plays through player_node:
  a subscriber here receives every message, equal to what was written, on the recorded QoS.
"""

import time

from builtin_interfaces.msg import Duration as DurationMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, \
    QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

MOTORS = ['joint1', 'joint2', 'joint5', 'joint4']
TOPICS = {'/joint_states': JointState, '/parabot/reference': JointTrajectory,
          '/diagnostics': DiagnosticArray}
TYPE_NAMES = {'/joint_states': 'sensor_msgs/msg/JointState',
              '/parabot/reference': 'trajectory_msgs/msg/JointTrajectory',
              '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}


def _plain(value):
    """Normalise a field value of any of the three message representations."""
    if isinstance(value, (bytes, bytearray)) and len(value) == 1:
        return value[0]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return [_plain(v) for v in value]
    return value


def assert_same(ours, theirs, path='msg'):
    """Field by field (recursively) over our rclpy message's fields."""
    for name in ours.get_fields_and_field_types():
        a, b = getattr(ours, name), getattr(theirs, name)
        if hasattr(a, 'get_fields_and_field_types'):
            assert_same(a, b, f'{path}.{name}')
        elif isinstance(a, list) and a and hasattr(a[0], 'get_fields_and_field_types'):
            assert len(a) == len(b), f'{path}.{name}: {len(a)} != {len(b)}'
            for i, (x, y) in enumerate(zip(a, b)):
                assert_same(x, y, f'{path}.{name}[{i}]')
        else:
            assert _plain(a) == _plain(b), f'{path}.{name}: {a!r} != {b!r}'


def _messages(k):
    js = JointState(name=MOTORS, position=[0.01 * k, -1.5, -3.1, 0.2],
                    velocity=[0.1, 0.0, -0.1, 0.0], effort=[1.5 * k, 2.0, -3.0, 0.25])
    js.header.stamp.sec, js.header.stamp.nanosec = 1000 + k, 500
    js.header.frame_id = 'base_link'
    ref = JointTrajectory(joint_names=MOTORS, points=[
        JointTrajectoryPoint(positions=[0.1 * k, -1.5, -3.0, 0.0], velocities=[0.5] * 4,
                             accelerations=[0.0, 1.0, 2.0, 3.0],
                             time_from_start=DurationMsg(sec=0, nanosec=1_000_000 * k)),
        JointTrajectoryPoint(positions=[0.2, -1.4, -2.9, 0.1], effort=[9.0, 8.0, 7.0, 6.0],
                             time_from_start=DurationMsg(sec=1, nanosec=5))])
    ref.header.stamp.sec = 2000 + k
    diag = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name='parabot/motor_joint2', message=f'load {k} %',
        hardware_id='m2', values=[KeyValue(key='torque_nm', value=str(10.0 + k)),
                                  KeyValue(key='limit_nm', value='600')])])
    diag.header.stamp.sec = 3000 + k
    return {'/joint_states': js, '/parabot/reference': ref, '/diagnostics': diag}


def _record(ros_context, node_processes, tmp_path, n=25):
    node = rclpy.create_node('interop_peer', context=ros_context)
    pubs = {t: node.create_publisher(cls, t, QoSProfile(depth=50))
            for t, cls in TOPICS.items()}
    proc = node_processes('recorder_node', ros_args=[
        '-p', f'output_dir:={tmp_path}', '-p', 'bag_name:=interop',
        '-p', f'topics:=[{",".join(TOPICS)}]'], log_path=tmp_path / 'rec.log')
    deadline = time.monotonic() + 20.0
    while not all(p.get_subscription_count() for p in pubs.values()):
        assert time.monotonic() < deadline and proc.running(), (tmp_path / 'rec.log').read_text()
        time.sleep(0.05)
    sent = {t: [] for t in TOPICS}
    for k in range(n):
        for topic, msg in _messages(k).items():
            pubs[topic].publish(msg)
            sent[topic].append(msg)
        time.sleep(0.004)
    for pub in pubs.values():             # delivered to the recorder's queues
        assert pub.wait_for_all_acked(Duration(seconds=10))
    assert proc.stop() == 0, (tmp_path / 'rec.log').read_text()
    node.destroy_node()
    return tmp_path / 'interop', sent


def test_recorded_bag_reads_back_in_rosbags_and_mcap_ros2(ros_context, node_processes,
                                                          tmp_path):
    bag_dir, sent = _record(ros_context, node_processes, tmp_path)
    n = len(sent['/joint_states'])
    typestore = get_typestore(Stores.ROS2_JAZZY)

    # rosbags' rosbag2 Reader on the directory (metadata.yaml + mcap storage).
    with Reader(bag_dir) as reader:
        assert reader.message_count == 3 * n
        assert reader.ros_distro == 'jazzy'
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == set(TOPICS)
        for topic, cls in TOPICS.items():
            c = conns[topic]
            assert c.msgtype == TYPE_NAMES[topic]
            assert c.msgcount == n
            # The RIHS01 hash rosbags computes from its own definitions equals ours.
            assert c.digest == typestore.hash_rihs01(c.msgtype)
            (qos,) = c.ext.offered_qos_profiles
            assert qos.reliability == QosReliability.RELIABLE
            assert qos.durability == QosDurability.VOLATILE
        got = {t: [] for t in TOPICS}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(typestore.deserialize_cdr(raw, conn.msgtype))
    for topic in TOPICS:
        assert len(got[topic]) == n
        for ours, theirs in zip(sent[topic], got[topic]):
            assert_same(ours, theirs, topic)

    # rosbags' AnyReader builds its types from the definitions embedded in the bag.
    with AnyReader([bag_dir]) as reader:
        got = {t: [] for t in TOPICS}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    for topic in TOPICS:
        for ours, theirs in zip(sent[topic], got[topic], strict=True):
            assert_same(ours, theirs, topic)

    # mcap + mcap-ros2-support: decoders generated from our ros2msg schema text.
    with open(bag_dir / 'interop_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        got = {t: [] for t in TOPICS}
        times = {t: [] for t in TOPICS}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            got[channel.topic].append(decoded)
            times[channel.topic].append(message.publish_time)
    for topic in TOPICS:
        for ours, theirs in zip(sent[topic], got[topic], strict=True):
            assert_same(ours, theirs, topic)
        assert times[topic] == [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                                for m in sent[topic]]


def _rosbags_bag(path, n):
    """Write a bag entirely with rosbags (its typestore serialises the messages)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    JS = typestore.types['sensor_msgs/msg/JointState']
    Header = typestore.types['std_msgs/msg/Header']
    Time = typestore.types['builtin_interfaces/msg/Time']
    StringT = typestore.types['std_msgs/msg/String']
    infinite = QosTime(sec=9223372036, nsec=854775807)
    latched = Qos(QosHistory.KEEP_LAST, 5, QosReliability.RELIABLE,
                  QosDurability.TRANSIENT_LOCAL, infinite, infinite, QosLiveliness.AUTOMATIC,
                  infinite, False)
    written = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        js_conn = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                        typestore=typestore)
        str_conn = writer.add_connection('/parabot/note', 'std_msgs/msg/String',
                                         typestore=typestore, offered_qos_profiles=[latched])
        t0 = 5_000_000_000
        for k in range(n):
            msg = JS(header=Header(stamp=Time(sec=k, nanosec=9), frame_id='base_link'),
                     name=MOTORS, position=np.array([0.1 * k, -1.5, -3.1, 0.0]),
                     velocity=np.array([], dtype=np.float64),
                     effort=np.array([1.0, 2.0, 3.0, 4.0 * k]))
            writer.write(js_conn, t0 + k * 20_000_000,
                         typestore.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
            written.append(msg)
        writer.write(str_conn, t0 + n * 20_000_000,
                     typestore.serialize_cdr(StringT(data='done'), 'std_msgs/msg/String'))
    return written


def test_rosbags_written_bag_plays_through_player(ros_context, node_processes, tmp_path):
    n = 40
    written = _rosbags_bag(tmp_path / 'theirs', n)
    node = rclpy.create_node('play_peer', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received, notes = [], []
    node.create_subscription(JointState, '/joint_states', received.append, QoSProfile(depth=100))
    node.create_subscription(String, '/parabot/note', notes.append,
                             QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    proc = node_processes('player_node', ros_args=[
        '-p', f'bag:={tmp_path / "theirs"}', '-p', 'wait_for_subscribers:=1'],
        log_path=tmp_path / 'play.log')
    deadline = time.monotonic() + 30.0
    offer = None
    while (len(received) < n or not notes) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if offer is None:
            infos = node.get_publishers_info_by_topic('/parabot/note')
            offer = infos[0].qos_profile if infos else None
    rc = proc.proc.wait(20.0)
    log = (tmp_path / 'play.log').read_text()
    node.destroy_node()
    assert rc == 0, log
    assert len(received) == n, log
    for ours, theirs in zip(received, written):
        assert_same(ours, theirs)
    assert [m.data for m in notes] == ['done']
    # The recorded QoS of /parabot/note (reliable, transient_local) is what the player offers.
    assert offer is not None
    assert offer.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert offer.reliability == ReliabilityPolicy.RELIABLE


def test_committed_demo_bag_opens_in_rosbags_and_mcap():
    """
    The committed bags/demo opens in rosbags and mcap-ros2-support and is complete.

    bags/demo, the bag a newcomer replays first (`make replay BAG=bags/demo`): rosbags'
    rosbag2 Reader and mcap-ros2-support decode every message; our reader finds no problem;
    the counts agree with metadata.yaml; the five default topics are there.
    """
    from pathlib import Path
    import yaml
    from parabot_control import bag
    demo = Path(__file__).resolve().parents[1] / 'bags' / 'demo'
    meta = yaml.safe_load((demo / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in meta['topics_with_message_count']}
    assert set(expected) == {'/joint_states', '/parabot/reference', '/parabot/feedforward',
                             '/parabot/planned_trajectory', '/diagnostics'}
    assert all(n > 0 for n in expected.values()) and meta['message_count'] == \
        sum(expected.values())
    typestore = get_typestore(Stores.ROS2_JAZZY)
    counts = dict.fromkeys(expected, 0)
    with Reader(demo) as reader:
        for conn, _, raw in reader.messages():
            typestore.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
    assert counts == expected
    decoded = dict.fromkeys(expected, 0)
    with open(demo / 'demo_0.mcap', 'rb') as f:
        for _, channel, _, _ in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            decoded[channel.topic] += 1
    assert decoded == expected
    msgs, problems = bag.read_messages(demo)
    assert problems == [] and len(msgs) == sum(expected.values())
