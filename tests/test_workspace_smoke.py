"""Workspace foundation: real rclpy across processes, and a parabot_interfaces service."""

import os
from pathlib import Path
import subprocess
import time

import numpy as np
from parabot_control.client_util import call
from parabot_control.conversions import joint_state_motors
from parabot_control.processes import config_dir
from parabot_interfaces.srv import ComputeFK
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

ROOT = Path(__file__).resolve().parents[1]


def test_domain_id_is_this_runs_own(tmp_path):
    """
    The run's domain id is locked against other runs.

    The run's domain is locked against other runs: another process cannot take it, and a
    second reservation, here or elsewhere, gets another id.
    """
    import subprocess
    import sys
    domain = int(os.environ['ROS_DOMAIN_ID'])
    assert 1 <= domain <= 101
    probe = ('import sys; from parabot_control.processes import reserve_domain_id; '
             'print(reserve_domain_id(start=int(sys.argv[1]) - 1, lock_dir=sys.argv[2]))')
    if os.environ.get('PARABOT_TEST_DOMAIN_LOCKED') == '1':
        # another process, starting its search at our id, skips it
        import tempfile
        other = subprocess.run([sys.executable, '-c', probe, str(domain),
                                tempfile.gettempdir()], capture_output=True, text=True,
                               check=True)
        assert int(other.stdout) != domain
    # two reservations by this process in a fresh lock dir, and one by a child: all distinct
    from parabot_control.processes import reserve_domain_id
    a = reserve_domain_id(start=0, lock_dir=tmp_path)
    b = reserve_domain_id(start=0, lock_dir=tmp_path)
    child = subprocess.run([sys.executable, '-c', probe, str(a), str(tmp_path)],
                           capture_output=True, text=True, check=True)
    assert len({a, b, int(child.stdout)}) == 3, (a, b, child.stdout)


def test_two_processes_exchange_messages(ros_context, node_processes, tmp_path):
    """
    Messages come back from reference_echo_node (another process) with their stamps and positions.

    This process publishes /parabot/reference; reference_echo_node (another process)
    republishes each message; we receive them back with the same stamps and positions.
    """
    echo = node_processes('reference_echo_node', log_path=tmp_path / 'echo.log')
    node = rclpy.create_node('smoke_peer', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received = []
    sub = node.create_subscription(JointState, '/parabot/reference_echo', received.append, 10)
    pub = node.create_publisher(JointTrajectory, '/parabot/reference', 10)

    def reference(sec, position0):
        msg = JointTrajectory()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 123
        msg.joint_names = ['joint1', 'joint2', 'joint5', 'joint4']
        msg.points = [JointTrajectoryPoint(positions=[position0, -1.5, -3.1, 0.0])]
        return msg

    # Discovery: wait until both directions are matched, then until one ping comes back.
    deadline = time.monotonic() + 20.0
    while not received and time.monotonic() < deadline:
        if pub.get_subscription_count() and sub.get_publisher_count():
            pub.publish(reference(1, 0.0))
        executor.spin_once(timeout_sec=0.1)
    assert echo.running(), (tmp_path / 'echo.log').read_text()
    assert received, 'no echo within 20 s'
    # Warm-up pings (stamp sec 1) may still be echoed late: count only the stream (sec >= 100).

    def streamed():
        return [m for m in received if m.header.stamp.sec >= 100]

    sent = []
    for k in range(20):   # one at a time, so that no queue depth can drop any
        msg = reference(100 + k, 0.1 * k)
        pub.publish(msg)
        sent.append(msg)
        deadline = time.monotonic() + 5.0
        while len(streamed()) < len(sent) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    node.destroy_node()
    assert len(streamed()) == len(sent)
    for a, b in zip(sent, streamed()):
        assert (b.header.stamp.sec, b.header.stamp.nanosec) == (a.header.stamp.sec, 123)
        assert list(b.position) == list(a.points[0].positions)


def test_interfaces_service_answers(ros_context, node_processes, tmp_path):
    """ik_node in its own process answers ComputeFK; the answer is the hand-computed pose."""
    node_processes('ik_node', config_dir() / 'ik_node.yaml', log_path=tmp_path / 'ik.log')
    node = rclpy.create_node('smoke_client', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    client = node.create_client(ComputeFK, '/parabot/compute_fk')
    # Upper arm vertical (d2 = 0.4 m up), forearm horizontal (d4 = 0.4 m forward), base yaw
    # 90 deg: the wrist is 0.4 m along +y and 0.4 m up.
    q = [np.pi / 2, -np.pi / 2, -np.pi, 0.0]
    resp = call(executor, client, ComputeFK.Request(robot_state=joint_state_motors(q)), 20.0)
    assert resp is not None, (tmp_path / 'ik.log').read_text()
    assert resp.success, resp.message
    p = resp.pose_stamped.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], [0.0, 0.4, 0.4], atol=1e-12)
    assert resp.pose_stamped.header.frame_id == 'base_link'
    assert list(resp.joint_state.name) == [f'joint{i}' for i in range(1, 8)]
    # A bad request is answered, not dropped, and names the field.
    bad = joint_state_motors(q)
    bad.name[2] = 'joint9'
    resp = call(executor, client, ComputeFK.Request(robot_state=bad), 5.0)
    assert resp is not None and not resp.success
    assert 'robot_state.name[2]' in resp.message and 'joint9' in resp.message
    node.destroy_node()


def _fake_path(tmp_path, keep):
    """Make a PATH holding only the named tools (symlinks), to test the set-up's error messages."""
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    for tool in keep:
        real = subprocess.run(['bash', '-c', f'command -v {tool}'], capture_output=True,
                              text=True).stdout.strip()
        if real:
            (bin_dir / tool).symlink_to(real)
    return str(bin_dir)


def _run_setup(tmp_path, keep):
    env = {k: v for k, v in os.environ.items() if k not in ('ROS_DISTRO', 'PYTHON')}
    env['PATH'] = _fake_path(tmp_path, keep)
    return subprocess.run(['/bin/bash', str(ROOT / 'scripts' / 'setup_env.sh')],
                          capture_output=True, text=True, env=env, timeout=60)


BASE_TOOLS = ['python3', 'dirname', 'cat', 'sha1sum', 'cut', 'find', 'sort', 'xargs', 'rm']


def test_setup_names_missing_cmake(tmp_path):
    r = _run_setup(tmp_path, BASE_TOOLS + ['cc', 'c++'])
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1
    assert 'cmake not found' in lines[0] and 'apt-get install cmake' in lines[0]


def test_setup_names_missing_compiler(tmp_path):
    r = _run_setup(tmp_path, BASE_TOOLS + ['cmake'])
    assert r.returncode != 0
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert 'no C compiler' in r.stderr


def test_setup_names_missing_python(tmp_path):
    r = _run_setup(tmp_path, ['dirname', 'cmake', 'cc', 'c++'])
    assert r.returncode != 0
    assert 'no Python 3.10-3.13 found' in r.stderr and len(r.stderr.strip().splitlines()) == 1
