"""
player_node: replays a rosbag2 MCAP bag, like `ros2 bag play`.

`bag` is a bag directory (metadata.yaml + .mcap files, as recorder_node or `ros2 bag record -s
mcap` write it) or a bare .mcap file. Each recorded topic is published with its recorded type
and QoS (the recorded `offered_qos_profiles`; keep_last depth at least `qos_depth`), in file
order, each message at its recorded log_time offset divided by `rate`. Options: `loop`, a
`topics` filter, `start_offset_s` (skip the first seconds of the bag), `publish_clock`
(rosgraph_msgs/Clock on /clock at `clock_rate_hz`, carrying the bag time).

Damaged input does not stop the replay: a topic whose type is not installed, or is not a
message type (a service or action type), is reported (topic and type, one line) and skipped;
a truncated file or a corrupt chunk/record is reported with its byte offset (see
parabot_control/bag/storage.py for how a damaged length is stepped over), and every message
that can be read is still played. A metadata.yaml naming a file outside the bag directory is
refused. The exit code is 0 when the whole bag played, 1 when something was skipped, 2 when
nothing could be played or a parameter is refused (one line naming it, no traceback).

Parameters: see config/player_node.yaml.
"""

from dataclasses import dataclass
import re
import sys
import threading
import time
from typing import Tuple

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from . import bag
from .conversions import ns_to_time
from .node_util import declare, init_with_stop_flag, node_main, refuse, StartupError
from .replay_status import StatusLine

NS_PER_S = 1_000_000_000
_COMPAT_KEYS = ('reliability', 'durability', 'deadline', 'liveliness',
                'liveliness_lease_duration')


@dataclass(frozen=True)
class PlayerParams:
    bag: str
    rate: float
    loop: bool
    topics: Tuple[str, ...]
    start_offset_s: float
    publish_clock: bool
    clock_rate_hz: float
    start_delay_s: float
    qos_depth: int
    wait_for_subscribers: int
    ack_timeout_s: float
    exit_when_done: bool


def validate_params(p: PlayerParams):
    """
    Return None if usable, else (parameter, value, what is allowed) for `refuse`.

    The numeric ranges are the descriptors' (checked by rclpy at declaration); this checks
    what a range cannot say.
    """
    if not p.bag:
        return 'bag', p.bag, 'a bag directory or an .mcap file (-p bag:=/abs/path)'
    for t in p.topics:
        if not t.startswith('/'):
            return 'topics', list(p.topics), 'absolute topic names (/name)'
    return None


def playback_qos(offers, depth: int) -> Tuple[QoSProfile, str]:
    """
    Return (publisher QoS, warning or '') from the recorded offers.

    rosbag2's rule: if all offers agree on the policies that decide compatibility, offer that
    profile; otherwise the default.
    """
    if not offers:
        return QoSProfile(depth=depth), ''
    first = {k: offers[0].get(k) for k in _COMPAT_KEYS}
    if any({k: o.get(k) for k in _COMPAT_KEYS} != first for o in offers[1:]):
        return QoSProfile(depth=depth), ('the recorded publishers offered different QoS; '
                                         'playing with the default QoS')
    return bag.qos_from_dict(offers[0], default_depth=depth), ''


class PlayerNode(Node):

    def __init__(self, **kwargs):
        super().__init__('player_node', **kwargs)
        # Typed but unset by default: an empty list literal would be taken as a byte array.
        try:
            topics = declare(self, 'topics', Parameter.Type.STRING_ARRAY,
                             'Only replay these topics (unset or empty = all)', read_only=True)
        except StartupError as exc:     # not a list of strings: say what is allowed
            raise StartupError(re.sub(r': allowed .*$', ': allowed a list of absolute topic '
                                      'names ([/a, /b])', exc.message)) from None
        self.params = PlayerParams(
            bag=declare(self, 'bag', '', 'Bag directory or .mcap file to replay',
                        read_only=True),
            rate=declare(self, 'rate', 1.0, 'Replay speed factor (2.0 = twice as fast)',
                         read_only=True, low=1e-3, high=1e3),
            loop=declare(self, 'loop', False, 'Start again at the end', read_only=True),
            topics=tuple(topics or ()),
            start_offset_s=declare(self, 'start_offset_s', 0.0,
                                   'Skip this much (s, bag time) from the start of the bag',
                                   read_only=True, low=0.0, high=1e9),
            publish_clock=declare(self, 'publish_clock', False,
                                  'Publish the bag time on /clock (rosgraph_msgs/Clock)',
                                  read_only=True),
            clock_rate_hz=declare(self, 'clock_rate_hz', 100.0,
                                  'Rate of /clock messages (Hz, wall time)', read_only=True,
                                  low=0.1, high=10000.0),
            start_delay_s=declare(self, 'start_delay_s', 1.0,
                                  'Wait this long (s) after creating the publishers, for '
                                  'subscribers to match, before the first message',
                                  read_only=True, low=0.0, high=3600.0),
            qos_depth=declare(self, 'qos_depth', 100,
                              'Smallest keep_last depth of the replay publishers (messages)',
                              read_only=True, low=1, high=100000),
            wait_for_subscribers=declare(self, 'wait_for_subscribers', 0,
                                         'Before playing, wait until every replayed topic has '
                                         'this many subscribers (0 = do not wait)',
                                         read_only=True, low=0, high=1000),
            ack_timeout_s=declare(self, 'ack_timeout_s', 2.0,
                                  'At the end, wait up to this long (s) for reliable '
                                  'subscribers to acknowledge the replay', read_only=True,
                                  low=0.0, high=3600.0),
            exit_when_done=declare(self, 'exit_when_done', True,
                                   'Exit when the bag has played (with loop: when a pass '
                                   'fails or plays no message)',
                                   read_only=True))
        refused = validate_params(self.params)
        if refused:
            refuse(self.get_name(), *refused)
        self.reader, reason = bag.open_bag(self.params.bag)
        if self.reader is None:
            refuse(self.get_name(), 'bag', self.params.bag,
                   f'a readable bag directory or .mcap file ({reason})')
        self.done = threading.Event()
        self._stop_event = threading.Event()
        self.skipped = False
        self.played = 0
        self._reported = 0
        self._replay_pubs = {}
        self._clock_pub = (self.create_publisher(Clock, '/clock', 10)
                           if self.params.publish_clock else None)
        info = self.reader.info()
        self._start_ns = self._bag_start(info)
        # a status line each second on a terminal (replay_status); nothing in a log file
        duration = ((info.metadata or {}).get('duration') or {}).get('nanoseconds')
        self._status = StatusLine(sys.stderr, duration / NS_PER_S
                                  if isinstance(duration, int) else 0.0)
        self._report_problems()
        self._create_publishers(info)
        self._thread = threading.Thread(target=self._run, name='player', daemon=True)
        self._thread.start()

    def _bag_start(self, info):
        meta = info.metadata or {}
        start = (meta.get('starting_time') or {}).get('nanoseconds_since_epoch')
        return int(start) if isinstance(start, int) else None

    def _create_publishers(self, info):
        log = self.get_logger()
        wanted = self.params.topics or tuple(info.topics)
        for name in wanted:
            topic = info.topics.get(name)
            if topic is None:
                log.error(f'topic {name}: not in the bag (it has: '
                          f'{", ".join(sorted(info.topics)) or "no topic"})')
                self.skipped = True
                continue
            cls, reason = bag.message_class(topic.type)
            if cls is None:
                log.error(f'topic {name}: unknown message type {topic.type!r} ({reason}); '
                          f'its messages are skipped')
                self.skipped = True
                continue
            if topic.serialization_format != bag.MESSAGE_ENCODING:
                log.error(f'topic {name}: serialization format '
                          f'{topic.serialization_format!r} is not cdr; skipped')
                self.skipped = True
                continue
            try:
                qos, warning = playback_qos(topic.offered_qos_profiles, self.params.qos_depth)
                if warning:
                    log.warning(f'topic {name}: {warning}')
                self._replay_pubs[name] = self.create_publisher(cls, name, qos)
            except Exception as exc:     # noqa: BLE001 - a bad recorded topic is one line
                log.error(f'topic {name}: cannot publish type {topic.type!r} '
                          f'({type(exc).__name__}: {exc}); its messages are skipped')
                self.skipped = True
        log.info(f'replaying {self.params.bag}: {", ".join(self._replay_pubs) or "nothing"} '
                 f'(rate {self.params.rate:g}{", loop" if self.params.loop else ""})')

    def _report_problems(self):
        problems = self.reader.problems
        for p in problems[self._reported:]:
            self.get_logger().error(f'bag damaged: {p}; the readable rest still plays')
            self.skipped = True
        self._reported = len(problems)

    def _sleep_until(self, t_wall):
        while not self._stop_event.is_set():
            dt = t_wall - time.monotonic()
            if dt <= 0.0:
                return True
            time.sleep(min(dt, 0.05))
        return False

    def _run(self):
        try:
            if not self._replay_pubs:
                self.get_logger().error('nothing to play: no requested topic can be replayed')
                return
            if self.params.start_delay_s > 0.0:
                self._stop_event.wait(self.params.start_delay_s)
            self._wait_for_subscribers()
            while not self._stop_event.is_set():
                played = self.played
                self._play_once()
                self._report_problems()
                if not self.params.loop:
                    break
                if self.played == played and not self._stop_event.is_set():
                    self.get_logger().error('loop: a pass played no message; stopping')
                    break
        except Exception as exc:  # a thread must not die silently
            self.get_logger().error(f'replay stopped: {type(exc).__name__}: {exc}')
            self.skipped = True
        finally:
            self._status.finish()
            self._wait_acked()
            self.get_logger().info(f'replay finished: {self.played} messages published')
            self.done.set()

    def _wait_for_subscribers(self):
        need = self.params.wait_for_subscribers
        if need <= 0:
            return
        t_log = time.monotonic()
        while not self._stop_event.is_set():
            missing = [n for n, pub in self._replay_pubs.items()
                       if pub.get_subscription_count() < need]
            if not missing:
                self._stop_event.wait(0.2)   # let the reliable handshakes complete
                return
            if time.monotonic() - t_log > 5.0:
                t_log = time.monotonic()
                self.get_logger().info(f'waiting for {need} subscriber(s) on '
                                       f'{", ".join(missing)}')
            self._stop_event.wait(0.05)

    def _wait_acked(self):
        """
        Before exiting, let reliable subscribers acknowledge what was sent.

        DDS drops a writer's unacknowledged samples when its process ends.
        """
        deadline = time.monotonic() + self.params.ack_timeout_s
        for name, pub in self._replay_pubs.items():
            left = deadline - time.monotonic()
            if left <= 0.0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                self.get_logger().warning(f'topic {name}: not every subscriber acknowledged '
                                          f'the replay within ack_timeout_s')
                return

    def _play_once(self):
        p = self.params
        offset_ns = int(round(p.start_offset_s * NS_PER_S))
        period = 1.0 / p.clock_rate_hz if self._clock_pub else None
        origin_ns = self._start_ns
        wall0 = None
        next_tick = None
        for msg in self.reader.messages(tuple(self._replay_pubs)):
            if self._stop_event.is_set():
                return
            if len(self.reader.problems) > self._reported:
                self._report_problems()
            if origin_ns is None:
                origin_ns = msg.log_time_ns
            first_ns = origin_ns + offset_ns
            if msg.log_time_ns < first_ns:
                continue
            if wall0 is None:
                wall0 = time.monotonic()
                next_tick = wall0
            target = wall0 + (msg.log_time_ns - first_ns) / NS_PER_S / p.rate
            while period is not None and next_tick <= target:
                if not self._sleep_until(next_tick):
                    return
                bag_ns = first_ns + int((next_tick - wall0) * p.rate * NS_PER_S)
                self._clock_pub.publish(Clock(clock=ns_to_time(bag_ns)))
                next_tick += period
            if not self._sleep_until(target):
                return
            self._replay_pubs[msg.topic].publish(msg.data)
            self.played += 1
            self._status.tick((msg.log_time_ns - origin_ns) / NS_PER_S, self.played)

    def stop(self):
        self._stop_event.set()
        self._thread.join(timeout=2.0)


@node_main
def main(args=None):
    stop = init_with_stop_flag(args)     # the node is destroyed before the context
    node = PlayerNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
            # with loop the replay ends only on a failure or an empty pass
            if node.done.is_set() and node.params.exit_when_done:
                break
        if node.played == 0:
            code = 2
        elif node.skipped:
            code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
