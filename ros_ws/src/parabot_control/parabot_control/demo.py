"""`make demo`: the main job.

Smoke version (workspace foundation): starts ik_node as its own process, makes a ComputeFK
round trip at the home configuration from this process, checks the answer against the model,
stops the node by its PID (SIGINT) and exits 0.
"""

import sys
import time

import numpy as np
from parabot_interfaces.srv import ComputeFK
from parabot_model import load_robot
import rclpy
from rclpy.executors import SingleThreadedExecutor

from .client_util import call
from .conversions import joint_state_motors
from .node_util import installed_robot_config
from .processes import config_dir, NodeProcess


def main(argv=None):
    robot = load_robot(installed_robot_config())
    print('demo: starting ik_node ...', flush=True)
    proc = NodeProcess('ik_node', config_dir() / 'ik_node.yaml')
    rclpy.init()
    node = rclpy.create_node('parabot_demo')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 1
    try:
        client = node.create_client(ComputeFK, '/parabot/compute_fk')
        req = ComputeFK.Request(robot_state=joint_state_motors(robot.home))
        t0 = time.monotonic()
        resp = call(executor, client, req, timeout_s=20.0)
        if resp is None:
            print('demo: /parabot/compute_fk did not answer within 20 s', file=sys.stderr)
        elif not resp.success:
            print(f'demo: compute_fk failed: {resp.message}', file=sys.stderr)
        else:
            p = resp.pose_stamped.pose.position
            expected = robot.fk(robot.home)[:3, 3]
            err = float(np.linalg.norm(np.array([p.x, p.y, p.z]) - expected))
            print(f'demo: compute_fk(home) -> tool0 at ({p.x:.3f}, {p.y:.3f}, {p.z:.3f}) m in '
                  f'{resp.pose_stamped.header.frame_id} after {time.monotonic() - t0:.2f} s '
                  f'(model mismatch {err:.1e} m)', flush=True)
            code = 0 if err < 1e-9 else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        rc = proc.stop()
        print(f'demo: ik_node stopped (exit code {rc})', flush=True)
    return code


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
