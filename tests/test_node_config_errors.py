"""
A bad `robot_config` stops each node at start-up with one line naming it.

A bad `robot_config` stops each node at start-up with one line naming the node, the
parameter and the offending key and value (or the missing file), instead of a traceback or a
node that runs on a broken model. The nodes are built in-process with the real rclpy.
"""

from pathlib import Path
import re

from parabot_control.dynamics_node import DynamicsNode
from parabot_control.ik_node import IkNode
from parabot_control.node_util import installed_robot_config
from parabot_control.robot_sim_node import RobotSimNode
from parabot_control.trajectory_node import TrajectoryNode
import pytest
from rclpy.parameter import Parameter

NODES = [('ik_node', IkNode), ('trajectory_node', TrajectoryNode),
         ('dynamics_node', DynamicsNode), ('robot_sim_node', RobotSimNode)]


def bad_configs(tmp_path):
    text = Path(installed_robot_config()).read_text()
    negative = tmp_path / 'negative_d3.yaml'
    negative.write_text(re.sub(r'(?m)^(\s*d3:\s*)\S+', r'\g<1>-0.2', text, count=1))
    not_a_number = tmp_path / 'gravity_text.yaml'
    not_a_number.write_text(text.replace('gravity: [0.0, 0.0, -9.81]',
                                         'gravity: [0.0, 0.0, down]'))
    assert 'down' in not_a_number.read_text()
    # issue 16.6 / 16.1: a duplicate key, an overflowing length, a limit of +-1e308 (which
    # made ik_node's warm-up loop for ever): each refused at load, naming the key
    duplicate = tmp_path / 'duplicate_d2.yaml'
    duplicate.write_text(re.sub(r'(?m)^(\s*)(d2:\s*\S+)', r'\g<1>\g<2>\n\g<1>d2: 0.5', text,
                                count=1))
    huge = tmp_path / 'huge_d2.yaml'
    huge.write_text(re.sub(r'(?m)^(\s*d2:\s*)\S+', r'\g<1>1e308', text, count=1))
    wide = tmp_path / 'wide_limit.yaml'
    wide.write_text(re.sub(r'(?m)^(\s*joint4: \{position: )\[[^]]*\]', r'\g<1>[-1e308, 1e308]',
                           text, count=1))
    return [(negative, ['lengths_m.d3', '-0.2']),
            (not_a_number, ['gravity', 'down']),
            (tmp_path / 'missing.yaml', ['missing.yaml']),
            (duplicate, ["duplicate key 'd2'", 'first at line']),
            (huge, ['lengths_m.d2', '1e+308']),
            (wide, ['limits.joint4.position[0]', '-1e+308'])]


@pytest.mark.parametrize('name,node_class', [n for n in NODES if n[0] != 'ik_node'])
def test_bad_design_stops_the_nodes_using_the_dynamics(ros_context, tmp_path, name,
                                                       node_class):
    # issue 16.6: trajectory_node printed a 20-line traceback here, dynamics_node one line
    text = Path(installed_robot_config()).read_text()
    path = tmp_path / 'negative_density.yaml'
    path.write_text(re.sub(r'(?m)^(\s*density_kg_m3:\s*)\S+', r'\g<1>-2700.0', text, count=1))
    with pytest.raises(SystemExit) as info:
        node_class(context=ros_context, parameter_overrides=[
            Parameter('robot_config', value=str(path))])
    assert str(info.value) == (f'{name}: robot_config: design.material.density_kg_m3: must '
                               f'be > 0, got -2700.0')


@pytest.mark.parametrize('name,node_class', NODES)
def test_bad_robot_config_stops_the_node_with_the_key(ros_context, tmp_path, name, node_class):
    for path, needles in bad_configs(tmp_path):
        with pytest.raises(SystemExit) as info:
            node_class(context=ros_context, parameter_overrides=[
                Parameter('robot_config', value=str(path))])
        message = str(info.value)
        assert message.startswith(f'{name}: robot_config: '), message
        for needle in needles:
            assert needle in message, message


def test_identified_parameters_off_the_fast_path_are_logged(node_processes, tmp_path):
    """
    Identified parameters off the fast path: dynamics_node runs and says so.

    Identified parameters the generated dynamics cannot take (a product of inertia it
    assumes zero): dynamics_node still runs, on the reference recursion, and says so.
    """
    import time
    import yaml
    raw = yaml.safe_load(Path(installed_robot_config()).read_text())
    raw['design']['standard_parameters'] = {'body3': {
        'mass_kg': 1.2, 'first_moment_kg_m': [0.0, 0.3, 0.0],
        'inertia_kg_m2': [0.12, 0.001, 0.0, 0.01, 0.0, 0.12]}}
    path = tmp_path / 'identified.yaml'
    path.write_text(yaml.safe_dump(raw))
    log = tmp_path / 'dynamics_node.log'
    proc = node_processes('dynamics_node', ros_args=['-p', f'robot_config:={path}'],
                          log_path=log)
    deadline = time.monotonic() + 20.0
    while 'ready' not in log.read_text() and time.monotonic() < deadline:
        assert proc.running(), log.read_text()
        time.sleep(0.1)
    text = log.read_text()
    assert 'fast path is off' in text and 'XY3 = 0.001' in text, text
    assert proc.running()
