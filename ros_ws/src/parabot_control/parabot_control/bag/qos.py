"""
QoS profiles <-> the dictionaries rosbag2 writes (metadata version 9: policies as strings).

rosbag2_storage's qos conversions: what a recorder stores as `offered_qos_profiles` and what
a player reads back into an rclpy QoSProfile (version 9 strings and the integers of older
bags, Foxy-era "infinite" durations).
"""

from typing import Dict

import yaml

# rmw's RMW_DURATION_INFINITE (INT64_MAX ns), as rosbag2 writes it: sec / nsec split.
INFINITE_NS = 0x7FFFFFFFFFFFFFFF


def _duration_dict(d) -> Dict[str, int]:
    ns = int(d.nanoseconds)
    if ns >= INFINITE_NS:
        ns = INFINITE_NS
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_to_dict(qos) -> dict:
    """Return an rclpy QoSProfile as rosbag2 (version 9) serialises it, in its key order."""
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
    """
    Return the QoSProfile of one rosbag2 entry (version 9 strings or <= 8 integers).

    A keep_last depth below `default_depth` is raised to it. Raises ValueError naming the
    field for a malformed entry.
    """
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
    """
    Return the recorded offers as a list of dicts.

    `value` is a YAML string (channel metadata, metadata.yaml up to version 8) or the list of
    a version 9 metadata.yaml.
    """
    if value is None or value == '':
        return []
    if isinstance(value, str):
        value = yaml.safe_load(value)
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        raise ValueError(f'offered_qos_profiles: expected a list of profiles, got {value!r}')
    return value
