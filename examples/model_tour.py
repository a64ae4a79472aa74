#!/usr/bin/env python3
"""
The model library without ROS: fk, ik, the Jacobian and the motor torques of a planned move.

In the parabot environment (`source scripts/env.sh`), from any directory:

    python examples/model_tour.py

Every array is in motor order (joint1, joint2, joint5, joint4), radians and SI units.
"""

import numpy as np
from parabot_model import ik, load_robot, trajectory as tj


def main():
    np.set_printoptions(precision=4, suppress=True)
    robot = load_robot()                     # the shipped config/parabot.yaml (or a path)
    q = np.array([0.3, -1.2, -3.0, 0.5])     # joint1, joint2, joint5, joint4 (rad)

    # direct model: the 4x4 pose of tool0 in base_link
    T = robot.fk(q)
    print('fk(q) =\n', T)
    print('passive joints (theta3, theta6, theta7):', np.array(robot.passive(q)))

    # inverse model: every configuration that reaches T, nearest the seed first
    res = robot.ik(T, seed=q)
    print(f'ik(T): success={res.success}, {len(res.solutions)} solution(s), best {res.q}, '
          f'position error {res.position_error:.1e} m, orientation error '
          f'{res.orientation_error:.1e} rad')
    # strict by default: an orientation the arm cannot reach is refused...
    T_tilted = T.copy()
    c, s = np.cos(0.3), np.sin(0.3)
    T_tilted[:3, :3] = T[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # 0.3 rad
    strict = robot.ik(T_tilted, seed=q)
    print(f'ik(tilted T): success={strict.success}, reason={strict.reason!r}: '
          f'{strict.message}')
    # ...unless asked for the closest reachable orientation
    loose = robot.ik(T_tilted, seed=q, orientation_tolerance=ik.LOOSE)
    print(f'ik(tilted T, LOOSE): success={loose.success}, orientation error '
          f'{loose.orientation_error:.3f} rad')

    # differential model: the 6x4 Jacobian [v; w] of the tool point, and a velocity
    J = robot.jacobian(q)
    print('jacobian(q) =\n', J)
    twist = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])   # 5 cm/s along x, no rotation
    qd = robot.ik_velocity(q, twist[:3])                 # a linear velocity (3,)
    print('motor velocities for 5 cm/s along x:', qd, 'rad/s; check J qd =', (J @ qd)[:3])
    print(f'singularity measure {robot.singularity_measure(q):.3f} (0 = singular)')

    # a planned move and the motor torques along it (inverse dynamics, friction included)
    q0, q1 = np.array(robot.home), q
    plan = tj.plan_move(robot.description, tj.MotionState.at_rest(q0), q1, 'quintic').plan
    samples = tj.sample(plan, 100.0)          # sampled at 100 Hz (a rate, not a count)
    tau = robot.motor_torques(samples.q, samples.qd, samples.qdd)     # (N, 4) N.m
    peak = np.max(np.abs(tau), axis=0)
    print(f'quintic home -> q: {plan.duration_s:.2f} s, {len(samples.t)} samples; '
          f'peak |tau| per motor {peak} N.m')
    print(f'holding torque at home: {robot.motor_torques(q0, np.zeros(4), np.zeros(4))} N.m')


if __name__ == '__main__':
    main()
