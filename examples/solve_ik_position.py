#!/usr/bin/env python3
"""
Ask ik_node for the motor angles that put tool0 at a position (SolveIK, position_only).

Start ik_node first (`make run NODE=ik_node` or `make bringup`), then, in the parabot
environment (`source scripts/env.sh`), from any directory:

    python examples/solve_ik_position.py [x y z]      # metres, base_link; default 0.5 0 0.3

Prints the answer and every configuration (branch) that reaches the position.
"""

import sys

from parabot_control.client_util import call
from parabot_interfaces.srv import SolveIK
import rclpy
from rclpy.executors import SingleThreadedExecutor


def main(argv):
    x, y, z = (float(v) for v in argv) if argv else (0.5, 0.0, 0.3)
    rclpy.init()
    node = rclpy.create_node('solve_ik_position_example')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        client = node.create_client(SolveIK, '/parabot/solve_ik')
        req = SolveIK.Request(position_only=True)       # the quaternion is ignored
        req.pose_stamped.header.frame_id = 'base_link'
        p = req.pose_stamped.pose.position
        p.x, p.y, p.z = x, y, z
        req.timeout.nanosec = 2_000_000                  # 2 ms; 0 = no limit
        resp = call(executor, client, req, timeout_s=10.0)   # spins until the answer
        if resp is None:
            print('no answer from /parabot/solve_ik within 10 s: is ik_node running?')
            return 1
        print(f'success={resp.success} error_code={resp.error_code} message={resp.message!r}')
        if resp.success:
            print(f'position_error={resp.position_error:.3g} m, '
                  f'singularity_measure={resp.singularity_measure:.3f}')
            for i, js in enumerate(resp.solutions):      # nearest the seed (home) first
                angles = ', '.join(f'{n}={v:+.4f}' for n, v in zip(js.name, js.position))
                print(f'solution {i}: {angles}')
        return 0 if resp.success else 2
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
