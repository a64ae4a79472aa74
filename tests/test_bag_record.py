"""
recorder_node in its own process: what it records, how it stops, what a SIGKILL leaves.

The messages are published from this process over DDS; the expected content of the bag is what
was published (counts, values, header stamps), the publishers' QoS, and the receive window.

PARABOT_BAG_RATE_TEST_S sets the length of the 1 kHz zero-loss test (default 60 s).
"""

import os
from pathlib import Path
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from parabot_control import bag
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

RATE_TEST_S = float(os.environ.get('PARABOT_BAG_RATE_TEST_S', '60'))
MOTORS = ['joint1', 'joint2', 'joint5', 'joint4']


def _recorder(node_processes, tmp_path, topics, name='rec', extra=()):
    args = ['-p', f'output_dir:={tmp_path}', '-p', f'bag_name:={name}',
            '-p', f'topics:=[{",".join(topics)}]'] + list(extra)
    return node_processes('recorder_node', ros_args=args, log_path=tmp_path / f'{name}.log')


def _wait_matched(pubs, proc, log, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in pubs):
            return
        assert proc.running(), log.read_text()
        time.sleep(0.05)
    raise AssertionError(f'recorder did not subscribe within {timeout_s} s:\n{log.read_text()}')


def _joint_state(k, stamp_ns):
    m = JointState(name=MOTORS, position=[float(k), 0.1, -0.2, 0.3],
                   velocity=[0.5, 0.0, 0.0, 0.0], effort=[1.0, 2.0, 3.0, 4.0])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return m


def test_records_what_was_published_with_qos_stamps_and_latched(ros_context, node_processes,
                                                                tmp_path):
    node = rclpy.create_node('rec_peer', context=ros_context)
    latched_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    plan_pub = node.create_publisher(JointTrajectory, '/parabot/planned_trajectory',
                                     latched_qos)
    plan = JointTrajectory(joint_names=MOTORS, points=[JointTrajectoryPoint(
        positions=[0.0, -1.5, -3.1, 0.0])])
    plan.header.stamp.sec = 42
    plan_pub.publish(plan)         # before the recorder exists: only durability brings it
    js_pub = node.create_publisher(JointState, '/joint_states', QoSProfile(depth=50))
    diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    proc = _recorder(node_processes, tmp_path,
                     ['/joint_states', '/diagnostics', '/parabot/planned_trajectory'])
    _wait_matched([js_pub, diag_pub, plan_pub], proc, tmp_path / 'rec.log')
    t_first = time.time_ns()
    sent = []
    for k in range(100):
        msg = _joint_state(k, 1_000_000_000 * (500 + k) + 123)
        js_pub.publish(msg)
        sent.append(msg)
        time.sleep(0.002)
    diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='x',
                                                    message='hot')])
    diag.header.stamp.sec = 7
    diag_pub.publish(diag)
    t_last = time.time_ns()
    for pub in (js_pub, diag_pub, plan_pub):     # delivered to the recorder's queues
        assert pub.wait_for_all_acked(Duration(seconds=10))
    assert proc.stop() == 0, (tmp_path / 'rec.log').read_text()
    node.destroy_node()

    msgs, problems = bag.read_messages(tmp_path / 'rec')
    assert problems == []
    by_topic = {}
    for m in msgs:
        by_topic.setdefault(m.topic, []).append(m)
    js = by_topic['/joint_states']
    assert len(js) == 100
    for m, s in zip(js, sent):
        got = deserialize_message(m.data, JointState)
        assert list(got.position) == list(s.position) and list(got.name) == MOTORS
        assert m.publish_time_ns == 1_000_000_000 * (500 + int(s.position[0])) + 123
        assert t_first <= m.log_time_ns <= t_last + 1_000_000_000
    (d,) = by_topic['/diagnostics']
    assert deserialize_message(d.data, DiagnosticArray).status[0].message == 'hot'
    assert d.publish_time_ns == 7 * 1_000_000_000
    (p,) = by_topic['/parabot/planned_trajectory']
    assert deserialize_message(p.data, JointTrajectory).header.stamp.sec == 42
    meta = yaml.safe_load((tmp_path / 'rec' / 'metadata.yaml').read_text())
    topics = {t['topic_metadata']['name']: t
              for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    plan_qos = topics['/parabot/planned_trajectory']['topic_metadata']['offered_qos_profiles']
    assert [q['durability'] for q in plan_qos] == ['transient_local']
    assert [q['reliability'] for q in plan_qos] == ['reliable']
    assert topics['/joint_states']['message_count'] == 100


def test_best_effort_publisher_is_matched(ros_context, node_processes, tmp_path):
    """
    The recorder asks for best effort, so it matches a best-effort publisher.

    A reliable request does not match a best-effort offer: the recorder must ask for
    best effort (the rule rosbag2 uses) or it records nothing.
    """
    node = rclpy.create_node('be_peer', context=ros_context)
    pub = node.create_publisher(JointState, '/joint_states', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    proc = _recorder(node_processes, tmp_path, ['/joint_states'], name='be')
    _wait_matched([pub], proc, tmp_path / 'be.log')
    for k in range(20):
        pub.publish(_joint_state(k, k))
        time.sleep(0.01)
    time.sleep(0.5)   # sleep-ok: best effort has no acknowledgement to wait on
    assert proc.stop() == 0
    node.destroy_node()
    msgs, _ = bag.read_messages(tmp_path / 'be')
    assert len(msgs) >= 15          # best effort over loopback: in practice all 20
    meta = yaml.safe_load((tmp_path / 'be' / 'metadata.yaml').read_text())
    (topic,) = meta['rosbag2_bagfile_information']['topics_with_message_count']
    assert [q['reliability'] for q in topic['topic_metadata']['offered_qos_profiles']] == \
        ['best_effort']


def test_sigterm_finishes_the_file(ros_context, node_processes, tmp_path):
    node = rclpy.create_node('term_peer', context=ros_context)
    pub = node.create_publisher(JointState, '/joint_states', 10)
    proc = _recorder(node_processes, tmp_path, ['/joint_states'], name='term')
    _wait_matched([pub], proc, tmp_path / 'term.log')
    for k in range(20):
        pub.publish(_joint_state(k, k))
        time.sleep(0.005)
    assert pub.wait_for_all_acked(Duration(seconds=10))   # delivered to the recorder's queue
    proc.proc.send_signal(signal.SIGTERM)
    assert proc.proc.wait(10.0) == 0, (tmp_path / 'term.log').read_text()
    node.destroy_node()
    assert (tmp_path / 'term' / 'metadata.yaml').is_file()
    with open(tmp_path / 'term' / 'term_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == 20


def test_sigint_writes_the_backlog_received_before_it(ros_context, node_processes, tmp_path):
    """A burst, then SIGINT at once: what was queued in the subscription is still written."""
    node = rclpy.create_node('burst_peer', context=ros_context)
    pub = node.create_publisher(JointState, '/joint_states', QoSProfile(depth=1000))
    proc = _recorder(node_processes, tmp_path, ['/joint_states'], name='burst')
    _wait_matched([pub], proc, tmp_path / 'burst.log')
    n = 800                       # below the recorder's queue depth (1000)
    for k in range(n):
        pub.publish(_joint_state(k, k))
    pub.wait_for_all_acked(Duration(seconds=10))   # delivered to the recorder's queue
    assert proc.stop() == 0, (tmp_path / 'burst.log').read_text()
    node.destroy_node()
    msgs, problems = bag.read_messages(tmp_path / 'burst')
    assert problems == []
    assert [deserialize_message(m.data, JointState).position[0] for m in msgs] == \
        [float(k) for k in range(n)]


def _count_with_mcap_stream_reader(path):
    """Messages mcap's own stream reader yields before it hits the end of the file."""
    n = 0
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f).records:
                n += isinstance(record, Message)
        except EndOfFile:
            return n
    raise AssertionError(f'{path} is complete: expected it to end without a footer')


def test_sigkill_leaves_a_readable_file(ros_context, node_processes, tmp_path):
    """
    A SIGKILLed recorder leaves every chunk flushed before the kill readable.

    Killed without warning, the recorder leaves no metadata.yaml and no summary, but
    every chunk flushed before the kill (flush_period_s) is readable.
    """
    node = rclpy.create_node('kill_peer', context=ros_context)
    pub = node.create_publisher(JointState, '/joint_states', QoSProfile(depth=100))
    proc = _recorder(node_processes, tmp_path, ['/joint_states'], name='kill',
                     extra=['-p', 'flush_period_s:=0.2', '-p', 'chunk_size_kib:=4'])
    _wait_matched([pub], proc, tmp_path / 'kill.log')
    for k in range(300):
        pub.publish(_joint_state(k, k))
        time.sleep(0.003)
    assert pub.wait_for_all_acked(Duration(seconds=10))   # delivered to the recorder's queue
    time.sleep(1.0)   # sleep-ok: several flush periods (0.2 s) pass: the loss bound is measured
    proc.proc.send_signal(signal.SIGKILL)
    proc.proc.wait(5.0)
    node.destroy_node()
    bag_dir = tmp_path / 'kill'
    assert not (bag_dir / 'metadata.yaml').exists()
    mcap_path = bag_dir / 'kill_0.mcap'
    assert _count_with_mcap_stream_reader(mcap_path) == 300
    msgs, problems = bag.read_messages(bag_dir)
    assert [deserialize_message(m.data, JointState).position[0] for m in msgs] == \
        [float(k) for k in range(300)]
    assert len(problems) == 1 and 'without a footer' in problems[0].message
    # Reindexed (as `ros2 bag reindex` would), the directory opens in rosbags again.
    killed = mcap_path.read_bytes()
    problems, reason = bag.reindex(bag_dir)
    assert reason == '' and len(problems) == 1
    assert (bag_dir / 'kill_0.mcap.damaged').read_bytes() == killed    # the original, kept
    with Reader(bag_dir) as reader:
        assert reader.message_count == 300
        assert [c.msgcount for c in reader.connections] == [300]
        typestore = get_typestore(Stores.ROS2_JAZZY)
        values = [typestore.deserialize_cdr(raw, c.msgtype).position[0]
                  for c, _, raw in reader.messages()]
    assert values == [float(k) for k in range(300)]
    assert 'exists' in bag.reindex(bag_dir)[1]


def test_sigkill_while_publishing_loses_at_most_the_open_chunk(ros_context, node_processes,
                                                               tmp_path):
    """
    A recorder killed mid-stream loses at most what it had not yet flushed.

    Killed in the middle of a 333 Hz stream, the recorder loses only what it had not yet
    flushed: the file holds the first m messages in order, with m no less than what was sent
    up to one flush period (0.2 s) plus one chunk (4 KiB) before the kill.
    """
    node = rclpy.create_node('kill_live_peer', context=ros_context)
    pub = node.create_publisher(JointState, '/joint_states', QoSProfile(depth=100))
    proc = _recorder(node_processes, tmp_path, ['/joint_states'], name='live',
                     extra=['-p', 'flush_period_s:=0.2', '-p', 'chunk_size_kib:=4'])
    _wait_matched([pub], proc, tmp_path / 'live.log')
    sent_at = []
    for k in range(600):
        if k == 450:
            proc.proc.send_signal(signal.SIGKILL)
            t_kill = time.monotonic()
        pub.publish(_joint_state(k, k))
        sent_at.append(time.monotonic())
        time.sleep(0.003)
    proc.proc.wait(5.0)
    node.destroy_node()
    bag_dir = tmp_path / 'live'
    assert not (bag_dir / 'metadata.yaml').exists()
    msgs, problems = bag.read_messages(bag_dir)
    values = [deserialize_message(m.data, JointState).position[0] for m in msgs]
    m = len(values)
    assert values == [float(k) for k in range(m)]          # a prefix: no gap, no garbage
    assert len(problems) == 1 and 'without a footer' in problems[0].message
    per_chunk = 4096 // len(serialize_message(_joint_state(0, 0)))   # uncompressed bound
    sent_before_flush = sum(1 for t in sent_at if t <= t_kill - 0.2)
    print(f'\nSIGKILL at message 450: {m} recorded; bound {sent_before_flush - per_chunk - 1}')
    assert sent_before_flush - per_chunk - 1 <= m <= 451, (m, sent_before_flush, per_chunk)


def test_one_kilohertz_without_loss(ros_context, node_processes, tmp_path, realtime_thread):
    """
    The recorder keeps every message of a 1 kHz JointState stream.

    RATE_TEST_S seconds of JointState at 1 kHz: every message published is in the bag,
    once, in order; the publisher really kept 1 kHz (absolute deadlines, checked).
    """
    node = rclpy.create_node('khz_peer', context=ros_context)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, '/joint_states', qos)
    # The recorder at SCHED_FIFO 5, as config/recorder_node.yaml runs it: at normal priority a
    # loaded 2-core machine can starve it for more than its 1000-message queue.
    proc = _recorder(node_processes, tmp_path, ['/joint_states'], name='khz',
                     extra=['-p', 'realtime_priority:=5'])
    _wait_matched([pub], proc, tmp_path / 'khz.log')
    n = int(round(RATE_TEST_S * 1000))
    msg = _joint_state(0, 0)
    late = 0
    with realtime_thread(10):
        t0 = time.perf_counter()
        for k in range(n):
            target = t0 + k * 1e-3
            dt = target - time.perf_counter()
            if dt > 0:
                time.sleep(dt)
            elif dt < -0.01:
                late += 1
            msg.position[0] = float(k)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(),
                                                                    1_000_000_000)
            pub.publish(msg)
        elapsed = time.perf_counter() - t0
    assert pub.wait_for_all_acked(Duration(seconds=20))   # delivered to the recorder's queue
    assert proc.stop(timeout_s=20.0) == 0, (tmp_path / 'khz.log').read_text()
    node.destroy_node()
    msgs, problems = bag.read_messages(tmp_path / 'khz')
    assert problems == []
    values = [deserialize_message(m.data, JointState).position[0] for m in msgs]
    recorded = len(values)
    print(f'\n1 kHz test: published {n} in {elapsed:.1f} s ({late} sent >10 ms late), '
          f'recorded {recorded}, lost {n - recorded}; '
          f'bag {sum(f.stat().st_size for f in (tmp_path / "khz").iterdir())} bytes')
    # the stimulus was 1 kHz: n messages in n ms (the deadlines are absolute, so it cannot
    # be faster), with at most 1 % of them sent more than 10 ms behind their deadline
    assert elapsed < RATE_TEST_S * 1.01 + 0.05 and late <= 0.01 * n, (elapsed, late)
    assert recorded == n
    assert values == [float(k) for k in range(n)]


def test_bad_parameters_are_named(node_processes, tmp_path):
    proc = _recorder(node_processes, tmp_path, ['joint_states'], name='bad')
    assert proc.proc.wait(20.0) == 2
    log = (tmp_path / 'bad.log').read_text()
    assert 'Traceback' not in log, log
    assert "recorder_node: parameter topics=['joint_states']: allowed a non-empty list of " \
        'absolute topic names' in log, log
    (tmp_path / 'taken').mkdir()
    proc = _recorder(node_processes, tmp_path, ['/x'], name='taken')
    assert proc.proc.wait(20.0) == 2
    assert 'already exists' in (tmp_path / 'taken.log').read_text()
    assert not list(Path(tmp_path / 'taken').iterdir())
    # An integer parameter has an integer range (realtime_priority: SCHED_FIFO 0..99).
    proc = node_processes('recorder_node', ros_args=[
        '-p', f'output_dir:={tmp_path}', '-p', 'bag_name:=prio', '-p', 'realtime_priority:=150'],
        log_path=tmp_path / 'prio.log')
    assert proc.proc.wait(20.0) == 2
    log = (tmp_path / 'prio.log').read_text()
    assert 'recorder_node: parameter realtime_priority=150: allowed [0, 99]' in log, log
    assert 'Traceback' not in log and not (tmp_path / 'prio').exists()
