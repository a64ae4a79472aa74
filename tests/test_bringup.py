"""Bring-up: starts the nodes with their parameter files and stops them all on Ctrl-C."""

import os
import re
import signal
import subprocess
import time

from parabot_control.client_util import call
from parabot_control.conversions import joint_state_motors
from parabot_control.processes import node_executable
from parabot_interfaces.srv import ComputeFK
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


def test_bringup_starts_nodes_and_stops_all_on_sigint(ros_context, tmp_path):
    log = open(tmp_path / 'bringup.log', 'w+')
    proc = subprocess.Popen([node_executable('bringup'), '--nodes', 'ik_node,reference_echo_node'],
                            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        node = rclpy.create_node('bringup_probe', context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        client = node.create_client(ComputeFK, '/parabot/compute_fk')
        resp = call(executor, client, ComputeFK.Request(
            robot_state=joint_state_motors([0.0, -1.5707963267948966, -3.141592653589793, 0.0])),
            timeout_s=30.0)
        assert resp is not None and resp.success, open(tmp_path / 'bringup.log').read()
        log.flush()
        text = open(tmp_path / 'bringup.log').read()
        pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', text)]
        assert len(pids) == 2, text
        node.destroy_node()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30.0) == 0
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(30.0)
        log.close()
    text = open(tmp_path / 'bringup.log').read()
    assert 'stopped' in text and 'ik_node (0)' in text and 'reference_echo_node (0)' in text, text
    deadline = time.monotonic() + 5.0
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids)
