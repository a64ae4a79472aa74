#!/usr/bin/env python3
"""
Ask ik_node for a full pose: a ComputeFK -> SolveIK round trip, then a pose written by hand.

tool0's convention (README, "The model library"): its z axis is the roll axis (joint4),
pointing out of the wrist along the forearm; at home (roll 0) x points up and y along -y of
base_link. A 4-DOF arm reaches a position and a roll: an orientation is reachable when tool0's
z axis lies along the forearm, i.e. in the vertical plane through the base axis and the tool
point, and the position fixes the forearm's angle: the tool point lies L = 0.4 m from the
elbow along z_tool, the elbow d2 = 0.4 m from the shoulder along the upper arm
(config/parabot.yaml lengths_m). So, written by hand: upper arm 60 deg above horizontal,
forearm (tool) pointing forward and 45 deg down, roll 0: z_tool = (cos 45, 0, -sin 45),
y_tool = (0, -1, 0) as at home, x_tool = y_tool x z_tool, position = elbow + L z_tool. The same
position with z_tool sideways (+y) is out of the arm plane: ORIENTATION_UNREACHABLE, with the
closest configurations still listed.

Start ik_node first (`make run NODE=ik_node`), then from any directory:

    python examples/solve_ik_orientation.py
"""

import math
import sys

import numpy as np
from parabot_control.client_util import call
from parabot_control.conversions import joint_state_motors, pose_stamped
from parabot_interfaces.srv import ComputeFK, SolveIK
import rclpy
from rclpy.executors import SingleThreadedExecutor


def solve(executor, client, pose):
    req = SolveIK.Request()          # position_only=False: the orientation counts
    req.pose_stamped.header.frame_id = 'base_link'
    req.pose_stamped.pose = pose
    return call(executor, client, req, timeout_s=10.0)


def report(title, resp):
    print(f'{title}: success={resp.success} error_code={resp.error_code} '
          f'position_error={resp.position_error:.3g} m '
          f'orientation_error={resp.orientation_error:.3g} rad {resp.message}')
    angles = ', '.join(f'{n}={v:+.4f}' for n, v in zip(resp.solution.name,
                                                       resp.solution.position))
    print(f'  best: {angles}')


def main():
    rclpy.init()
    node = rclpy.create_node('solve_ik_orientation_example')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        fk = node.create_client(ComputeFK, '/parabot/compute_fk')
        ik = node.create_client(SolveIK, '/parabot/solve_ik')
        # 1) round trip: the pose of a configuration, then the configuration of that pose
        q = [0.4, -1.2, -3.0, 0.7]                      # joint1, joint2, joint5, joint4 (rad)
        fk_resp = call(executor, fk, ComputeFK.Request(robot_state=joint_state_motors(q)),
                       timeout_s=10.0)
        if fk_resp is None:
            print('no answer from /parabot/compute_fk within 10 s: is ik_node running?')
            return 1
        resp = solve(executor, ik, fk_resp.pose_stamped.pose)
        report('round trip', resp)
        got = dict(zip(resp.solution.name, resp.solution.position))
        back = [got[j] for j in ('joint1', 'joint2', 'joint5', 'joint4')]
        print(f'  round-trip error {max(abs(a - b) for a, b in zip(q, back)):.2e} rad')
        # 2) written by hand from the convention: forward and 45 deg down, roll 0
        d2, L = 0.4, 0.4                       # upper arm; elbow to the tool point (m)
        up, down = math.radians(60.0), math.radians(45.0)
        elbow = d2 * np.array([math.cos(up), 0.0, math.sin(up)])
        z_tool = np.array([math.cos(down), 0.0, -math.sin(down)])
        y_tool = np.array([0.0, -1.0, 0.0])
        T = np.eye(4)
        T[:3, :3] = np.column_stack([np.cross(y_tool, z_tool), y_tool, z_tool])
        T[:3, 3] = elbow + L * z_tool          # (0.483, 0, 0.064)
        resp = solve(executor, ik, pose_stamped(T, None, 'base_link').pose)
        report('tool 45 deg down', resp)
        # 3) the same position, z_tool sideways (+y): no roll brings it back into the plane
        T[:3, :3] = np.column_stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        resp = solve(executor, ik, pose_stamped(T, None, 'base_link').pose)
        report('tool sideways', resp)
        print(f'  closest configurations listed: {len(resp.solutions)}')
        return 0
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
