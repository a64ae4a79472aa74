"""
Tests of player_node in its own process, on good and damaged bags.

player_node in its own process: timing, rate, topic filter, start offset, /clock, loop, and
damaged input (unknown type, corrupt chunk, truncated file, bad parameters).

Bags are written here with bag.BagWriter at chosen log times; a subscriber in this process
receives the replay. Timing checks compare receive-time gaps with the recorded gaps / rate,
with a tolerance of tens of milliseconds (scheduling on a shared machine), on gaps of 0.2 s+.
"""

import time

from mcap.reader import make_reader
from parabot_control import bag
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

T0 = 1_700_000_000_000_000_000     # a plausible epoch start, ns


def _js(k):
    m = JointState(name=['joint1'], position=[float(k)])
    m.header.stamp.sec = k
    return m


def _write(bag_dir, events, chunk_size=256 * 1024, extra_topics=()):
    """events: [(topic, log offset s, message)] -> bag at bag_dir."""
    with bag.BagWriter(bag_dir, chunk_size_bytes=chunk_size) as w:
        for name, type_name, definition in extra_topics:
            w.add_topic(name, type_name, [QoSProfile(depth=10)], type_description_hash='',
                        definition=definition)
        for topic, t_s, msg in events:
            if topic not in w.topics:
                type_name = {JointState: 'sensor_msgs/msg/JointState',
                             String: 'std_msgs/msg/String'}.get(type(msg))
                w.add_topic(topic, type_name, [QoSProfile(depth=10)])
            data = msg if isinstance(msg, bytes) else serialize_message(msg)
            w.write(topic, data, T0 + int(round(t_s * 1e9)))
    return bag_dir


class _Sink:
    """Subscribers in this process, recording (receive time, message)."""

    def __init__(self, context, topics):
        self.node = rclpy.create_node('play_sink', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.got = {t: [] for t in topics}
        for topic, cls in topics.items():
            self.node.create_subscription(
                cls, topic, lambda m, t=topic: self.got[t].append((time.monotonic(), m)),
                QoSProfile(depth=1000))

    def spin_until(self, done, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
        return done()

    def drain(self, proc, timeout_s=30.0):
        """Spin while the player runs and a moment after it exits; its exit code."""
        self.spin_until(lambda: not proc.running(), timeout_s)
        self.spin_until(lambda: False, 0.5)
        return proc.proc.wait(5.0)

    def close(self):
        self.node.destroy_node()


def _player(node_processes, tmp_path, bag_path, *params, name='play'):
    args = ['-p', f'bag:={bag_path}', '-p', 'start_delay_s:=0.5', '-p', 'wait_for_subscribers:=1']
    for p in params:
        args += ['-p', p]
    return node_processes('player_node', ros_args=args, log_path=tmp_path / f'{name}.log')


def test_keeps_recorded_timing_scaled_by_rate(ros_context, node_processes, tmp_path):
    offsets = [0.0, 0.2, 0.5, 0.9, 1.4]
    path = _write(tmp_path / 'timing', [('/joint_states', t, _js(k))
                                        for k, t in enumerate(offsets)])
    sink = _Sink(ros_context, {'/joint_states': JointState})
    proc = _player(node_processes, tmp_path, path, 'rate:=2.0')
    ok = sink.spin_until(lambda: len(sink.got['/joint_states']) == 5, 30.0)
    log = (tmp_path / 'play.log').read_text()
    assert ok, log
    assert proc.proc.wait(10.0) == 0, log
    sink.close()
    got = sink.got['/joint_states']
    assert [m.position[0] for _, m in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    gaps = [b[0] - a[0] for a, b in zip(got, got[1:])]
    expected = [(b - a) / 2.0 for a, b in zip(offsets, offsets[1:])]   # 0.1 .. 0.25 s
    for g, e in zip(gaps, expected):
        assert abs(g - e) < 0.04, (gaps, expected)


def test_topic_filter_and_start_offset(ros_context, node_processes, tmp_path):
    events = []
    for k in range(10):
        events.append(('/a', 0.05 * k, _js(k)))
        events.append(('/b', 0.05 * k + 0.01, String(data=f'b{k}')))
    path = _write(tmp_path / 'filter', events)
    sink = _Sink(ros_context, {'/a': JointState, '/b': String})
    proc = _player(node_processes, tmp_path, path, 'topics:=[/a]', 'start_offset_s:=0.25')
    assert sink.drain(proc) == 0, (tmp_path / 'play.log').read_text()
    sink.close()
    # Bag time 0.25 s on: /a messages 5..9 (their log offsets are 0.25 .. 0.45 s), no /b.
    assert [m.position[0] for _, m in sink.got['/a']] == [5.0, 6.0, 7.0, 8.0, 9.0]
    assert sink.got['/b'] == []


def test_publishes_bag_time_on_clock(ros_context, node_processes, tmp_path):
    path = _write(tmp_path / 'clock', [('/joint_states', 0.1 * k, _js(k)) for k in range(11)])
    sink = _Sink(ros_context, {'/clock': Clock, '/joint_states': JointState})
    proc = _player(node_processes, tmp_path, path, 'publish_clock:=true', 'clock_rate_hz:=50.0')
    sink.spin_until(lambda: len(sink.got['/joint_states']) == 11, 30.0)
    assert proc.proc.wait(10.0) == 0, (tmp_path / 'play.log').read_text()
    sink.close()
    clocks = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for _, c in sink.got['/clock']]
    # 1 s of bag at 50 Hz: about 50 ticks, from the bag's start, never backwards, in range.
    assert 35 <= len(clocks) <= 55, len(clocks)
    assert clocks[0] == T0
    assert all(b >= a for a, b in zip(clocks, clocks[1:]))
    assert T0 <= max(clocks) <= T0 + 1_000_000_000


def test_loop_plays_again_until_stopped(ros_context, node_processes, tmp_path):
    path = _write(tmp_path / 'loop', [('/joint_states', 0.05 * k, _js(k)) for k in range(3)])
    sink = _Sink(ros_context, {'/joint_states': JointState})
    proc = _player(node_processes, tmp_path, path, 'loop:=true')
    ok = sink.spin_until(lambda: len(sink.got['/joint_states']) >= 9, 30.0)
    assert proc.running()
    assert proc.stop() == 0
    sink.close()
    assert ok, (tmp_path / 'play.log').read_text()
    values = [m.position[0] for _, m in sink.got['/joint_states']]
    assert values[:9] == [0.0, 1.0, 2.0] * 3


def test_unknown_type_and_corrupt_chunk_are_named_the_rest_plays(ros_context, node_processes,
                                                                 tmp_path):
    n = 60
    events = [('/joint_states', 0.005 * k, _js(k)) for k in range(n)]
    events.insert(10, ('/mystery', 0.051, b'\x00\x01\x00\x00\x07\x00\x00\x00'))
    path = _write(tmp_path / 'damaged', events, chunk_size=600,
                  extra_topics=[('/mystery', 'nonexistent_msgs/msg/Thing', 'int32 x\n')])
    mcap_path = path / 'damaged_0.mcap'
    with open(mcap_path, 'rb') as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    bad = chunks[2]
    data = bytearray(mcap_path.read_bytes())
    data[bad.chunk_start_offset + bad.chunk_length - 10] ^= 0x55
    mcap_path.write_bytes(bytes(data))
    lost = [k for k in range(n)
            if bad.message_start_time <= T0 + int(round(0.005 * k * 1e9)) <= bad.message_end_time]
    assert lost
    sink = _Sink(ros_context, {'/joint_states': JointState})
    proc = _player(node_processes, tmp_path, path)
    rc = sink.drain(proc)
    sink.close()
    log = (tmp_path / 'play.log').read_text()
    assert rc == 1, log
    assert "topic /mystery: unknown message type 'nonexistent_msgs/msg/Thing'" in log
    assert f'at byte offset {bad.chunk_start_offset}: damaged chunk' in log
    assert [m.position[0] for _, m in sink.got['/joint_states']] == \
        [float(k) for k in range(n) if k not in lost]


def test_truncated_bare_mcap_plays_what_is_complete(ros_context, node_processes, tmp_path):
    n = 60
    path = _write(tmp_path / 'cut', [('/joint_states', 0.005 * k, _js(k)) for k in range(n)],
                  chunk_size=600)
    mcap_path = path / 'cut_0.mcap'
    with open(mcap_path, 'rb') as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    last_ok = chunks[-3]
    cut = chunks[-2].chunk_start_offset + 30
    mcap_path.write_bytes(mcap_path.read_bytes()[:cut])
    expected = [float(k) for k in range(n)
                if T0 + int(round(0.005 * k * 1e9)) <= last_ok.message_end_time]
    sink = _Sink(ros_context, {'/joint_states': JointState})
    proc = _player(node_processes, tmp_path, mcap_path)
    rc = sink.drain(proc)
    sink.close()
    log = (tmp_path / 'play.log').read_text()
    assert rc == 1, log
    assert f'at byte offset {chunks[-2].chunk_start_offset}' in log and 'truncated' in log
    assert [m.position[0] for _, m in sink.got['/joint_states']] == expected


def _refusal(log):
    """
    Return the one refusal line of a log.

    The one refusal line of a log (node_util.refuse): no traceback, nothing else from us.
    """
    assert 'Traceback' not in log, log
    lines = [line for line in log.splitlines() if line.startswith('player_node: parameter ')]
    assert len(lines) == 1, log
    return lines[0]


def test_bad_parameters_are_named(node_processes, tmp_path):
    proc = node_processes('player_node', log_path=tmp_path / 'nobag.log')
    assert proc.proc.wait(20.0) == 2
    assert _refusal((tmp_path / 'nobag.log').read_text()).startswith(
        "player_node: parameter bag='': allowed a bag directory")
    proc = _player(node_processes, tmp_path, tmp_path / 'missing', name='missing')
    assert proc.proc.wait(20.0) == 2
    line = _refusal((tmp_path / 'missing.log').read_text())
    assert str(tmp_path / 'missing') in line and 'no such file' in line
    path = _write(tmp_path / 'ok', [('/joint_states', 0.0, _js(0))])
    # Out of the descriptor's range (rate in [1e-3, 1e3]; qos_depth an integer >= 1).
    for name, param, expected in (
            ('rate', 'rate:=-1.0', 'player_node: parameter rate=-1.0: allowed [0.001, 1000]'),
            ('depth', 'qos_depth:=0', 'player_node: parameter qos_depth=0: allowed [1, 100000]'),
            ('depth_type', 'qos_depth:=2.5', 'player_node: parameter qos_depth=2.5: allowed '
             'an integer in [1, 100000]'),
            ('topics_type', 'topics:=5', 'player_node: parameter topics=5: allowed a list of '
             'absolute topic names ([/a, /b])'),
            ('topics_relative', 'topics:=[joint_states]', 'player_node: parameter '
             "topics=['joint_states']: allowed absolute topic names (/name)")):
        proc = _player(node_processes, tmp_path, path, param, name=name)
        assert proc.proc.wait(20.0) == 2
        assert _refusal((tmp_path / f'{name}.log').read_text()) == expected


def test_nothing_playable_is_named_and_exits(ros_context, node_processes, tmp_path):
    path = _write(tmp_path / 'one', [('/joint_states', 0.0, _js(0))])
    for name, extra in (('absent', []), ('absent_loop', ['loop:=true'])):
        proc = _player(node_processes, tmp_path, path, "topics:=['/nothere']", *extra,
                       name=name)
        assert proc.proc.wait(20.0) == 2
        log = (tmp_path / f'{name}.log').read_text()
        assert 'topic /nothere: not in the bag (it has: /joint_states)' in log, log
        assert 'nothing to play' in log and 'replay stopped' not in log, log


def test_the_shipped_parameter_file_plays_every_topic(ros_context, node_processes, tmp_path):
    """config/player_node.yaml as `make run NODE=player_node` passes it (topics: [] = all)."""
    from parabot_control.processes import config_dir
    events = [('/joint_states', 0.05 * k, _js(k)) for k in range(5)]
    events += [('/chatter', 0.05 * k + 0.01, String(data=f'm{k}')) for k in range(5)]
    path = _write(tmp_path / 'two', events)
    sink = _Sink(ros_context, {'/joint_states': JointState, '/chatter': String})
    proc = node_processes('player_node', config_dir() / 'player_node.yaml',
                          ros_args=['-p', f'bag:={path}', '-p', 'wait_for_subscribers:=1'],
                          log_path=tmp_path / 'shipped.log')
    rc = sink.drain(proc)
    sink.close()
    assert rc == 0, (tmp_path / 'shipped.log').read_text()
    assert [m.position[0] for _, m in sink.got['/joint_states']] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert [m.data for _, m in sink.got['/chatter']] == [f'm{k}' for k in range(5)]
