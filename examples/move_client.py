#!/usr/bin/env python3
"""
Send a Move goal to trajectory_node, print its feedback, wait for the result.

Start the nodes first (`make bringup`; trajectory_node alone is enough), then from any
directory:

    python examples/move_client.py [joint1 joint2 joint5 joint4]   # rad; default below

The goal is a joint-space move, jerk-limited, at half speed; feedback (progress, time left)
is printed as it comes, then the result (error_code SUCCESS 1, REJECTED -1, ...) and the
final state. A target outside the limits ends at once REJECTED with the reason.
"""

import sys
import time

from parabot_control.client_util import joint_goal, spin_until
from parabot_interfaces.action import Move
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor


def main(argv):
    q = [float(v) for v in argv] if argv else [0.5, -1.3, -3.3, 1.0]
    rclpy.init()
    node = rclpy.create_node('move_client_example')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        client = ActionClient(node, Move, '/parabot/move')
        deadline = time.monotonic() + 10.0
        while not client.server_is_ready():          # wait for trajectory_node
            if time.monotonic() > deadline:
                print('no /parabot/move action server within 10 s: is trajectory_node running?')
                return 1
            executor.spin_once(timeout_sec=0.1)
        goal = joint_goal(q, profile='jerk_limited', speed_scale=0.5)

        def on_feedback(msg):
            fb = msg.feedback
            left = fb.time_left.sec + fb.time_left.nanosec * 1e-9
            print(f'feedback: progress {fb.progress:5.1%}, time left {left:.2f} s')

        sent = client.send_goal_async(goal, feedback_callback=on_feedback)
        if not spin_until(executor, sent, 10.0):
            print('the goal was not acknowledged within 10 s')
            return 1
        handle = sent.result()
        print(f'goal accepted: {handle.accepted}')
        done = handle.get_result_async()
        if not spin_until(executor, done, 60.0):         # the feedback prints meanwhile
            print('no result within 60 s')
            return 1
        result = done.result().result
        final = ', '.join(f'{n}={v:+.4f}' for n, v in zip(result.final_state.name,
                                                          result.final_state.position))
        print(f'result: success={result.success} error_code={result.error_code} '
              f'message={result.message!r}')
        print(f'final state: {final}')
        client.destroy()
        return 0 if result.success else 2
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
