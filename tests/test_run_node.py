"""
scripts/run_node.sh (`make run`): the node's YAML is kept when the user adds --ros-args.

Issue 15's trap: `make run NODE=x ARGS='--ros-args -p ...'` used to drop config/<node>.yaml
silently. The node's parameters are read back over its own GetParameters service: a value
only the YAML sets (dynamics_node's realtime_priority: 10 in config/dynamics_node.yaml, 0
built in) and a value only the command line sets (late_periods:=3.0; 2.0 in the YAML).
"""

import os
from pathlib import Path

from parabot_control.client_util import call
from parabot_control.processes import ManagedProcess
import pytest
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
import yaml

REPO = Path(__file__).resolve().parents[1]
RUN_NODE = REPO / 'scripts' / 'run_node.sh'


def _parameters(context, node_name, names, proc, log):
    node = rclpy.create_node('run_node_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(GetParameters, f'/{node_name}/get_parameters')
        resp = call(executor, client, GetParameters.Request(names=list(names)), timeout_s=30.0)
        assert resp is not None, f'{node_name} did not answer: {log.read_text()}'
        out = {}
        for name, value in zip(names, resp.values):
            out[name] = {1: None, 2: value.integer_value, 3: value.double_value}.get(
                value.type, value.string_value)
        return out
    finally:
        node.destroy_node()
        executor.shutdown()


@pytest.mark.parametrize('use_config', [True, False], ids=['yaml_kept', 'no_node_config'])
def test_ros_args_keep_the_node_yaml(ros_context, tmp_path, use_config):
    yaml_file = yaml.safe_load((REPO / 'config' / 'dynamics_node.yaml').read_text())
    from_yaml = yaml_file['dynamics_node']['ros__parameters']
    assert from_yaml['realtime_priority'] == 10 and from_yaml['late_periods'] == 2.0
    log = tmp_path / 'run_node.log'
    args = [] if use_config else ['--no-node-config']
    proc = ManagedProcess('dynamics_node', ['bash', str(RUN_NODE), 'dynamics_node', *args,
                                            '--ros-args', '-p', 'late_periods:=3.0'],
                          env=dict(os.environ), log_path=log)
    try:
        got = _parameters(ros_context, 'dynamics_node',
                          ['realtime_priority', 'late_periods', 'stale_periods'], proc, log)
    finally:
        assert proc.stop() == 0, log.read_text()
    text = log.read_text()
    assert got['late_periods'] == 3.0                       # the command line wins
    if use_config:
        assert got['realtime_priority'] == 10, text         # the YAML is kept
        assert 'run_node: dynamics_node: parameter files: config/dynamics_node.yaml' in text
    else:
        assert got['realtime_priority'] == 0, text          # the node's built-in default
        assert 'run_node: dynamics_node: parameter files: none' in text


def test_a_params_file_of_ones_own_comes_after_the_node_yaml(ros_context, tmp_path):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('dynamics_node:\n  ros__parameters:\n    stale_periods: 50.0\n')
    log = tmp_path / 'run_node.log'
    proc = ManagedProcess('dynamics_node', ['bash', str(RUN_NODE), 'dynamics_node',
                                            '--ros-args', '--params-file', str(mine)],
                          env=dict(os.environ), log_path=log)
    try:
        got = _parameters(ros_context, 'dynamics_node', ['realtime_priority', 'stale_periods'],
                          proc, log)
    finally:
        assert proc.stop() == 0, log.read_text()
    assert got == {'realtime_priority': 10, 'stale_periods': 50.0}
    assert (f'parameter files: config/dynamics_node.yaml, then {mine}') in log.read_text()
