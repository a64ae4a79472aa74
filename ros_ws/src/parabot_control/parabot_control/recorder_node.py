"""
recorder_node: records topics into a rosbag2 bag directory (MCAP), like `ros2 bag record`.

The bag is `<output_dir>/<bag_name>/` with `metadata.yaml` and `<bag_name>_0.mcap` (layout in
parabot_control/bag/). A topic is subscribed as soon as a publisher for it is discovered,
with a QoS compatible with every publisher's offer (reliable only if all publishers are,
transient_local only if all are); the offers are stored as `offered_qos_profiles`, as rosbag2
does, so that the player can publish with the recorded QoS.

Subscriptions are raw (the bytes that came over the wire go into the file; nothing is
re-serialised). log_time is the receive time the middleware reports (system clock; the node
clock under use_sim_time); publish_time is the header stamp for types that start with a
std_msgs/Header, else the receive time.

SIGINT / SIGTERM: the messages received before the signal that still wait in the queues are
written (for at most drain_timeout_s), then the file is finished (last chunk, indexes,
summary, metadata.yaml). The writer
closes a chunk whenever it reaches chunk_size_kib or flush_period_s has passed, so a SIGKILL
loses at most that last chunk; the rest of the .mcap stays readable (the player and
bag.BagReader read a file without a summary, `ros2 bag reindex` rebuilds metadata.yaml).

Parameters: see config/recorder_node.yaml. Every numeric one has a range; a bad value is
refused at start-up with one line naming the parameter, the value and what is allowed (exit
status 2, no traceback).
"""

from dataclasses import dataclass
import functools
import os
from pathlib import Path
import signal
import threading
import time
from typing import Tuple

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from . import bag
from .node_util import declare, node_main, refuse, set_realtime_priority

DEFAULT_TOPICS = ('/joint_states', '/parabot/reference', '/parabot/feedforward',
                  '/parabot/planned_trajectory', '/diagnostics')


@dataclass(frozen=True)
class RecorderParams:
    topics: Tuple[str, ...]
    output_dir: str
    bag_name: str
    qos_depth: int
    chunk_size_kib: int
    flush_period_s: float
    discovery_period_s: float
    compression: str
    drain_timeout_s: float
    realtime_priority: int


def default_output_dir() -> str:
    """<repository>/bags when running from a checkout (PARABOT_ROOT), else ./bags."""
    root = os.environ.get('PARABOT_ROOT')
    return str(Path(root) / 'bags') if root else str(Path.cwd() / 'bags')


def validate_params(p: RecorderParams):
    """
    Return None if usable, else (parameter, value, what is allowed) for `refuse`.

    The numeric ranges are the descriptors' (checked by rclpy at declaration); this checks
    what a range cannot say.
    """
    if not p.topics or any(not t.startswith('/') for t in p.topics):
        return 'topics', list(p.topics), 'a non-empty list of absolute topic names (/name)'
    if len(set(p.topics)) != len(p.topics):
        return 'topics', list(p.topics), 'each topic once (it has duplicates)'
    if p.compression not in ('zstd', 'lz4', 'none'):
        return 'compression', p.compression, 'zstd, lz4 or none'
    if '/' in p.bag_name or p.bag_name in ('.', '..'):
        return 'bag_name', p.bag_name, 'a plain directory name (no /, not . or ..)'
    bag_dir = Path(p.output_dir) / p.bag_name
    if os.path.lexists(bag_dir):
        return 'bag_name', p.bag_name, f'a name not yet taken ({str(bag_dir)!r} already exists)'
    return None


def subscription_qos(offers, depth: int) -> QoSProfile:
    """
    Return a request that matches every publisher's offer (rosbag2's rule).

    Reliable only if all offer reliable, transient_local only if all do; keep_last(depth).
    """
    reliable = bool(offers) and all(
        o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(
        o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE))


class _Topic:
    """Per-topic state of one recorded topic (kept small: the callback is the hot path)."""

    __slots__ = ('name', 'type', 'stamp_of', 'subscription', 'count')

    def __init__(self, name, type_name, stamp_of):
        self.name = name
        self.type = type_name
        self.stamp_of = stamp_of
        self.subscription = None
        self.count = 0


class RecorderNode(Node):

    def __init__(self, **kwargs):
        super().__init__('recorder_node', **kwargs)
        self.params = RecorderParams(
            topics=tuple(declare(self, 'topics', list(DEFAULT_TOPICS),
                                 'Absolute names of the topics to record', read_only=True)),
            output_dir=declare(self, 'output_dir', '',
                               "Directory that receives the bag directory ('' = <repo>/bags "
                               'or ./bags)', read_only=True) or default_output_dir(),
            bag_name=declare(self, 'bag_name', '',
                             "Name of the bag directory ('' = parabot_<date>_<time>)",
                             read_only=True) or bag.default_bag_name(),
            qos_depth=declare(self, 'qos_depth', 1000,
                              'Subscription queue depth (messages) per topic', read_only=True,
                              low=1, high=1_000_000),
            chunk_size_kib=declare(self, 'chunk_size_kib', 256,
                                   'MCAP chunk size (KiB): at most this much is lost on SIGKILL',
                                   read_only=True, low=1, high=1024 * 1024),
            flush_period_s=declare(self, 'flush_period_s', 1.0,
                                   'Close the current chunk and flush the file at least this '
                                   'often (s): bounds what a SIGKILL loses', read_only=True,
                                   low=0.01, high=3600.0),
            discovery_period_s=declare(self, 'discovery_period_s', 0.2,
                                       'How often (s) to look for publishers of topics not yet '
                                       'subscribed', read_only=True, low=0.01, high=60.0),
            compression=declare(self, 'compression', 'zstd',
                                'MCAP chunk compression: zstd, lz4 or none', read_only=True),
            drain_timeout_s=declare(self, 'drain_timeout_s', 10.0,
                                    'On SIGINT/SIGTERM, keep writing what arrived before the '
                                    'signal for at most this long (s)', read_only=True,
                                    low=0.0, high=600.0),
            realtime_priority=declare(self, 'realtime_priority', 0,
                                      'SCHED_FIFO priority of the recording thread (0 = normal '
                                      'scheduling)', read_only=True, low=0, high=99))
        refused = validate_params(self.params)
        if refused:
            refuse(self.get_name(), *refused)
        p = self.params
        self.bag_dir = Path(p.output_dir) / p.bag_name
        try:
            self.writer = bag.BagWriter(self.bag_dir, chunk_size_bytes=p.chunk_size_kib * 1024,
                                        compression=p.compression)
        except OSError as exc:      # not writable, or taken since the check
            refuse(self.get_name(), 'output_dir', p.output_dir,
                   f'a directory where {p.bag_name!r} can be created ({exc})')
        self._recorded = {}
        self._pending = list(p.topics)
        self._failed = set()
        # log_time: the middleware's receive time (system clock), unaffected by how long a
        # message waited in the queue; the node clock when it runs on simulated time.
        self._rmw_receive_time = not self.get_parameter('use_sim_time').value
        self._stop_ns = None       # set by stop(): messages received later are not written
        self._last_write = time.monotonic()
        self._discovery_timer = self.create_timer(p.discovery_period_s, self._discover)
        self._flush_timer = self.create_timer(p.flush_period_s, self._flush)
        self.get_logger().info(f'recording {", ".join(p.topics)} into {self.bag_dir}')
        self._discover()

    # Discovery: subscribe each topic once a publisher shows its type and QoS.
    def _discover(self):
        if not self._pending:
            return
        for name in list(self._pending):
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            types = sorted({i.topic_type for i in infos})
            if len(types) != 1:
                self._fail(name, f'publishers disagree on the type ({", ".join(types)})')
                continue
            type_name = types[0]
            cls, reason = bag.message_class(type_name)
            if cls is None:
                self._fail(name, f'cannot record type {type_name}: {reason}')
                continue
            offers = [i.qos_profile for i in infos]
            hashes = {str(i.topic_type_hash) for i in infos} - {'INVALID'}
            try:
                self.writer.add_topic(name, type_name, offers,
                                      type_description_hash=(hashes.pop() if len(hashes) == 1
                                                             else None))
            except LookupError as exc:
                self._fail(name, f'cannot record type {type_name}: {exc}')
                continue
            topic = _Topic(name, type_name, bag.header_stamp_getter(cls))
            topic.subscription = self.create_subscription(
                cls, name, functools.partial(self._on_message, topic),
                subscription_qos(offers, self.params.qos_depth), raw=True)
            self._recorded[name] = topic
            self._pending.remove(name)
            self.get_logger().info(f'subscribed {name} ({type_name}, '
                                   f'{len(offers)} publisher(s))')

    def _fail(self, name, reason):
        if name not in self._failed:
            self._failed.add(name)
            self.get_logger().error(f'topic {name}: {reason}; not recorded')
        self._pending.remove(name)

    def _on_message(self, topic, data, info):
        now_ns = info.get('received_timestamp', 0) if self._rmw_receive_time else 0
        if not now_ns:
            now_ns = self.get_clock().now().nanoseconds
        if self._stop_ns is not None and now_ns > self._stop_ns:
            return
        self._last_write = time.monotonic()
        stamp_ns = now_ns
        if topic.stamp_of is not None:
            try:
                stamp_ns = topic.stamp_of(data)
            except Exception:  # undecodable payload: keep it, timed by its arrival
                stamp_ns = now_ns
        self.writer.write(topic.name, data, now_ns, stamp_ns)
        topic.count += 1

    def _flush(self):
        try:
            self.writer.flush()
        except OSError as exc:
            self.get_logger().error(f'writing {self.writer.path} failed: {exc}',
                                    throttle_duration_sec=10.0)

    def stop(self):
        """From now on, only messages received before this call are written."""
        self._stop_ns = time.time_ns() if self._rmw_receive_time else \
            self.get_clock().now().nanoseconds

    def drain(self, executor):
        """
        After stop(): run the callbacks until the backlog is written.

        The backlog is the messages that arrived before stop(); done when no such message
        came for 0.3 s, or drain_timeout_s has passed.
        """
        deadline = time.monotonic() + self.params.drain_timeout_s
        self._last_write = time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - self._last_write < 0.3:
            executor.spin_once(timeout_sec=0.05)
        if time.monotonic() >= deadline:
            rclpy.logging.get_logger('parabot_bag').warning(
                f'drain_timeout_s ({self.params.drain_timeout_s} s) reached while writing '
                f'the backlog; messages still queued are not in the bag')

    def set_realtime(self):
        set_realtime_priority(self, self.params.realtime_priority)

    def counts(self):
        return {name: t.count for name, t in self._recorded.items()}

    def close(self):
        """Finish the bag (idempotent); returns its directory."""
        if not self.writer.closed:
            self.writer.close()
            total = self.writer.message_count
            # After SIGINT the context is shut down: a logger without /rosout still prints.
            rclpy.logging.get_logger('parabot_bag').info(
                f'bag {self.bag_dir} closed: {total} messages '
                f'({", ".join(f"{n} {c}" for n, c in self.counts().items()) or "no topic seen"})')
        return self.bag_dir


@node_main
def main(args=None):
    # Our own SIGINT/SIGTERM handling: rclpy's would shut the context down at once, before
    # the messages already received (queued in the subscriptions) are written.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    node = RecorderNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.set_realtime()
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        node.stop()
        if rclpy.ok():
            node.drain(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
