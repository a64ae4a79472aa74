"""
The operator side's client for tests/test_multi_host.py, run as its own process on a host.

  multi_host_operator.py cycle [--ready-timeout S]
      waits (bounded) until the robot side's /joint_states flows, the IK service and the Move
      server answer and the recorder has subscribed, then runs the demo's pick-and-place cycle
      (parabot_control.demo: DemoClient, run_cycles; both profiles, once); prints one line
      `RESULT {json}` (ok, reason, per move: profile, target, seconds, ok, message) and exits
      0 when every move succeeded.
  multi_host_operator.py graph --wait S [--expect NODE,...]
      spins for S seconds (or until every --expect node is seen) and prints `RESULT {json}`:
      the node names and topic names this process discovered.
The discovery settings are the process's environment (ROS_AUTOMATIC_DISCOVERY_RANGE,
ROS_STATIC_PEERS, ROS_DISCOVERY_SERVER, ...), as on a real operator machine.
"""

import argparse
import json
import sys
import time

from parabot_control.demo import DemoClient, run_cycles
from parabot_control.node_util import installed_robot_config
from parabot_model import load_robot
import rclpy
from rclpy.executors import SingleThreadedExecutor


def cycle(args):
    robot = load_robot(installed_robot_config())
    rclpy.init()
    client = DemoClient(robot)
    try:
        t0 = time.monotonic()
        reason = client.wait_ready([], timeout_s=args.ready_timeout)
        ready_s = time.monotonic() - t0
        moves = []
        if not reason:
            run, reason = run_cycles(client, robot, 1, 1.0)
            moves = [{'profile': m.profile, 'target': m.target, 'ok': m.ok,
                      'seconds': (m.end_ns - m.start_ns) / 1e9, 'message': m.message}
                     for m in run.moves]
        ok = not reason and bool(moves) and all(m['ok'] for m in moves)
        print('RESULT ' + json.dumps({'ok': ok, 'reason': reason, 'ready_s': ready_s,
                                      'moves': moves}), flush=True)
        return 0 if ok else 1
    finally:
        client.close()
        rclpy.try_shutdown()


def graph(args):
    rclpy.init()
    node = rclpy.create_node('graph_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    expect = set(filter(None, args.expect.split(',')))
    nodes, topics = set(), set()
    deadline = time.monotonic() + args.wait
    try:
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            nodes.update(node.get_node_names())
            topics.update(name for name, _ in node.get_topic_names_and_types())
            if expect and expect <= nodes:
                break
        nodes.discard(node.get_name())
        print('RESULT ' + json.dumps({'nodes': sorted(nodes), 'topics': sorted(topics)}),
              flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    c = sub.add_parser('cycle')
    c.add_argument('--ready-timeout', type=float, default=40.0)
    g = sub.add_parser('graph')
    g.add_argument('--wait', type=float, required=True)
    g.add_argument('--expect', default='')
    args = p.parse_args(argv)
    return cycle(args) if args.cmd == 'cycle' else graph(args)


if __name__ == '__main__':
    sys.exit(main())
