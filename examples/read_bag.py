#!/usr/bin/env python3
"""
Read a parabot bag with rosbags (an independent reader of the rosbag2 / MCAP format).

In the parabot environment, from any directory:

    python examples/read_bag.py [BAG]       # default: the committed demo run, bags/demo

Lists the topics with their types and counts, then prints the first /joint_states message
and the largest motor torque on record.
"""

from pathlib import Path
import sys

from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

DEMO_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'demo'


def main(argv):
    path = Path(argv[0]) if argv else DEMO_BAG
    typestore = get_typestore(Stores.ROS2_JAZZY)      # the message definitions of Jazzy
    with Reader(path) as reader:
        print(f'{path}: {reader.message_count} messages, {reader.duration * 1e-9:.1f} s')
        for conn in reader.connections:
            print(f'  {conn.topic:30s} {conn.msgtype:40s} {conn.msgcount}')
        states = [c for c in reader.connections if c.topic == '/joint_states']
        first, peak = None, (0.0, '', 0.0)
        for conn, stamp_ns, raw in reader.messages(connections=states):
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            if first is None:
                first = msg
            for name, effort in zip(msg.name, msg.effort):
                if abs(effort) > abs(peak[0]):
                    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                    peak = (effort, name, t)
    if first is None:
        print('no /joint_states in this bag')
        return 1
    print('first /joint_states:')
    for name, pos, vel in zip(first.name, first.position, first.velocity):
        print(f'  {name}: position {pos:+.4f} rad, velocity {vel:+.4f} rad/s')
    print(f'largest motor torque: {peak[1]} {peak[0]:+.3f} N.m (stamp {peak[2]:.3f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
