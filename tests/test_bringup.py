"""Bring-up: starts the nodes with their parameter files and stops them all on Ctrl-C."""

import contextlib
import os
import re
import signal
import subprocess
import time

from parabot_control.client_util import call
from parabot_control.conversions import joint_state_motors
from parabot_control.processes import node_executable
from parabot_interfaces.srv import ComputeFK
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead for our purpose (its parent has not reaped it yet).
    with open(f'/proc/{pid}/stat') as f:
        return f.read().split(')')[-1].split()[0] != 'Z'


HOME = [0.0, -1.5707963267948966, -3.141592653589793, 0.0]


@contextlib.contextmanager
def _bringup(tmp_path, *args, timeout_s=30.0):
    """
    Run the installed bringup in its own session; yield (process, read_log).

    Stopped by its PID (SIGINT, then wait) whatever the test does.
    """
    path = tmp_path / 'bringup.log'
    log = open(path, 'w+')
    proc = subprocess.Popen([node_executable('bringup'), *args], stdout=log,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)

    def read_log():
        log.flush()
        return path.read_text()
    try:
        yield proc, read_log
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout_s)
        log.close()


def _fk_answers(executor, node, read_log):
    client = node.create_client(ComputeFK, '/parabot/compute_fk')
    resp = call(executor, client, ComputeFK.Request(robot_state=joint_state_motors(HOME)),
                timeout_s=30.0)
    assert resp is not None and resp.success, read_log()


def _started_pids(text, n):
    pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', text)]
    assert len(pids) == n, text
    return pids


def _assert_gone(pids):
    deadline = time.monotonic() + 5.0
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids)


def test_bringup_starts_nodes_and_stops_all_on_sigint(ros_context, tmp_path):
    with _bringup(tmp_path, '--nodes', 'ik_node,reference_echo_node') as (proc, read_log):
        node = rclpy.create_node('bringup_probe', context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        _fk_answers(executor, node, read_log)
        pids = _started_pids(read_log(), 2)
        node.destroy_node()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30.0) == 0
        text = read_log()
    assert 'stopped' in text and 'ik_node (0)' in text and 'reference_echo_node (0)' in text, text
    _assert_gone(pids)


def test_default_bringup_with_record_starts_every_node_and_leaves_a_bag(ros_context, tmp_path):
    """
    `make bringup ARGS=--record` starts every node, stops cleanly and leaves a bag.

    `make bringup ARGS=--record`: the four nodes of config/ and the recorder come up (the
    IK service answers, /joint_states flows), Ctrl-C stops each with code 0, recorder first,
    and the bag it leaves is complete (metadata.yaml, /joint_states messages).
    """
    from parabot_control import bag
    from sensor_msgs.msg import JointState
    with _bringup(tmp_path, '--record', '--bag-dir', str(tmp_path / 'bags'),
                  timeout_s=60.0) as (proc, read_log):
        node = rclpy.create_node('bringup_probe_all', context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        states = []
        node.create_subscription(JointState, '/joint_states', states.append, 10)
        _fk_answers(executor, node, read_log)
        deadline = time.monotonic() + 10.0
        while len(states) < 50 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert len(states) >= 50, read_log()
        # the recorder has subscribed to /joint_states, and 100 more states flowed since
        deadline = time.monotonic() + 20.0
        while 'recorder_node' not in [i.node_name for i in
                                      node.get_subscriptions_info_by_topic('/joint_states')]:
            assert time.monotonic() < deadline, f'no recorder subscription: {read_log()}'
            executor.spin_once(timeout_sec=0.05)
        seen = len(states)
        while len(states) < seen + 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert len(states) >= seen + 100, read_log()
        node.destroy_node()
        pids = _started_pids(read_log(), 5)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60.0) == 0, read_log()
        text = read_log()
    stopped = text[text.index('bringup: stopped'):]
    order = re.findall(r'(\w+_node) \((-?\d+)\)', stopped)
    assert order[0] == ('recorder_node', '0'), text
    assert sorted(order) == sorted((n, '0') for n in (
        'robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node', 'recorder_node')), text
    _assert_gone(pids)
    bags = list((tmp_path / 'bags').iterdir())
    assert len(bags) == 1 and (bags[0] / 'metadata.yaml').is_file(), bags
    msgs, problems = bag.read_messages(bags[0], topics=['/joint_states'])
    assert problems == [] and len(msgs) > 50


def test_launch_file_starts_the_bringup_nodes():
    """
    The launch file starts the same default nodes as the embedded bring-up.

    The launch file (only usable on a full ROS install: no `launch` wheel) names the same
    default nodes as the embedded bring-up and the same options.
    """
    import ast
    from parabot_control.bringup import DEFAULT_NODES
    from parabot_control.processes import config_dir
    path = config_dir().parent / 'launch' / 'parabot.launch.py'
    if not path.is_file():      # installed layout: share/parabot_control/launch
        path = config_dir().parent / 'ros_ws' / 'src' / 'parabot_control' / 'launch' / \
            'parabot.launch.py'
    tree = ast.parse(path.read_text())
    nodes = [ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
             and [t.id for t in n.targets] == ['NODES']]
    assert nodes == [DEFAULT_NODES]
    text = path.read_text()
    for arg in ('sim_mode', 'record', 'bag_dir'):
        assert f"DeclareLaunchArgument('{arg}'" in text


def test_robot_config_reaches_every_node(ros_context, tmp_path):
    """
    `bringup --robot-config PATH` gives the nodes that robot (issue 15).

    The robot YAML with d2 = 0.35 m instead of 0.4: at home (upper arm vertical, forearm
    horizontal) the tool is at (d4, 0, d2) = (0.4, 0, 0.35) (hand geometry), which is what
    ik_node's ComputeFK must answer; a file that does not load is one line, exit status 2,
    and no node starts.
    """
    from parabot_control.processes import config_dir
    text = (config_dir() / 'parabot.yaml').read_text()
    assert text.count('  d2: 0.4 ') == 1
    mine = tmp_path / 'my_robot.yaml'
    mine.write_text(text.replace('  d2: 0.4 ', '  d2: 0.35 '))
    with _bringup(tmp_path, '--nodes', 'ik_node', '--robot-config', str(mine)) as (
            proc, read_log):
        node = rclpy.create_node('bringup_probe_config', context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        client = node.create_client(ComputeFK, '/parabot/compute_fk')
        resp = call(executor, client, ComputeFK.Request(robot_state=joint_state_motors(HOME)),
                    timeout_s=30.0)
        assert resp is not None and resp.success, read_log()
        p = resp.pose_stamped.pose.position
        assert (p.x, p.y, p.z) == (pytest.approx(0.4, abs=1e-12), pytest.approx(0.0, abs=1e-12),
                                   pytest.approx(0.35, abs=1e-12))
        node.destroy_node()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30.0) == 0, read_log()
    bad = tmp_path / 'bad.yaml'
    bad.write_text(text.replace('  d2: 0.4 ', '  d2: -1.0 '))
    with _bringup(tmp_path, '--nodes', 'ik_node', '--robot-config', str(bad)) as (
            proc, read_log):
        assert proc.wait(30.0) == 2
        out = read_log()
    assert out.startswith('bringup: --robot-config ') and 'lengths_m.d2' in out, out
    assert 'started' not in out and len(out.strip().splitlines()) == 1, out


def test_launch_file_takes_robot_config():
    from parabot_control.processes import config_dir
    path = config_dir().parent / 'ros_ws' / 'src' / 'parabot_control' / 'launch' / \
        'parabot.launch.py'
    text = path.read_text()
    assert "DeclareLaunchArgument('robot_config'" in text
    assert "params.append({'robot_config': os.path.abspath(robot_config)})" in text
