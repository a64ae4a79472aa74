"""
A node stopped by SIGINT exits 0 without a rosout error or a traceback (issue 15).

trajectory_node logged "Failed to publish log message to rosout: publisher's context is
invalid" at every shutdown (its last log line came after rclpy's signal handler had shut the
context down), and player_node's thread raised "publisher's context is invalid" waiting for
acknowledgements. Each node here runs in its own process, is stopped by its PID, and its
whole output is checked.
"""

from pathlib import Path
import time

from parabot_control.processes import config_dir, NodeProcess
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

REPO = Path(__file__).resolve().parents[1]
# (node, extra ROS arguments, a line its log has once it is up)
NODES = [
    ('trajectory_node', [], 'trajectory_node ready'),
    ('player_node', ['-p', f'bag:={REPO / "bags" / "demo"}', '-p', 'exit_when_done:=false'],
     'replaying'),
    ('dynamics_node', [], 'ready'),
]


@pytest.mark.parametrize('node, ros_args, ready', NODES, ids=[n[0] for n in NODES])
def test_sigint_leaves_no_rosout_error(ros_context, tmp_path, node, ros_args, ready):
    log = tmp_path / f'{node}.log'
    proc = NodeProcess(node, config_dir() / f'{node}.yaml', ros_args, log_path=log)
    probe = rclpy.create_node('shutdown_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    states = []
    # the player is stopped while it plays (a replay that played nothing exits 2)
    probe.create_subscription(JointState, '/joint_states', states.append, 10)
    try:
        deadline = time.monotonic() + 30.0
        while ready not in log.read_text() or (node == 'player_node' and not states):
            assert proc.running() and time.monotonic() < deadline, log.read_text()
            executor.spin_once(timeout_sec=0.05)
    finally:
        probe.destroy_node()
        executor.shutdown()
        code = proc.stop()
    text = log.read_text()
    assert code == 0, text
    for bad in ('rosout', 'Traceback', 'context is invalid', 'Error'):
        assert bad not in text, text
