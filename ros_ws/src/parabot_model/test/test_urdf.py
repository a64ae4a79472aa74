"""
Tests of the URDF of the cut tree.

URDF of the cut tree: committed file is fresh, an independent parser (yourdfpy) reproduces
the model's forward kinematics and the closed parallelogram.
"""

import io
import math
from pathlib import Path
import xml.etree.ElementTree as ET

from hypothesis import assume, given, settings, strategies as st
import numpy as np
from parabot_model import load_robot
from parabot_model.description import load_description
from parabot_model.urdf import main, urdf_from_description, urdf_string
import pytest
import yaml
import yourdfpy

REPO = Path(__file__).resolve().parents[4]
CONFIG_PATH = REPO / 'config' / 'parabot.yaml'
URDF_PATH = REPO / 'ros_ws' / 'src' / 'parabot_model' / 'urdf' / 'parabot.urdf'
ROBOT = load_robot(CONFIG_PATH)
GEO = ROBOT.geometry
LIM = ROBOT.description.limits
LO = np.array([LIM[j].lower for j in ROBOT.motor_joints])
HI = np.array([LIM[j].upper for j in ROBOT.motor_joints])
PSI_MIN, PSI_MAX = ROBOT.description.parallelogram_range
D2, D3 = 0.4, 0.2

URDF = yourdfpy.URDF.load(str(URDF_PATH), load_meshes=False)


def test_committed_urdf_is_fresh():
    fresh = urdf_from_description(load_description(CONFIG_PATH))
    assert URDF_PATH.read_text() == fresh, (
        'regenerate: python -m parabot_model.urdf config/parabot.yaml '
        '-o ros_ws/src/parabot_model/urdf/parabot.urdf')


def test_command_writes_the_same_file(tmp_path):
    out = tmp_path / 'sub' / 'parabot.urdf'
    assert main([str(CONFIG_PATH), '-o', str(out)]) == 0
    assert out.read_text() == URDF_PATH.read_text()


def test_structure():
    assert set(URDF.link_map) == {'base_link', 'link1', 'link2', 'link3', 'link4', 'link5',
                                  'link6', 'tool0'}
    assert URDF.base_link == 'base_link'
    assert sorted(URDF.actuated_joint_names) == [f'joint{i}' for i in range(1, 7)]
    assert all(URDF.joint_map[f'joint{i}'].type == 'revolute' for i in range(1, 7))
    assert 'joint7' not in URDF.joint_map              # the cut joint
    parents = {j.child: j.parent for j in URDF.joint_map.values()}
    assert parents == {'link1': 'base_link', 'link2': 'link1', 'link3': 'link2',
                       'link4': 'link3', 'link5': 'link1', 'link6': 'link5', 'tool0': 'link4'}


def test_limits():
    for joint in ROBOT.motor_joints:
        lim = URDF.joint_map[joint].limit
        assert (lim.lower, lim.upper) == (LIM[joint].lower, LIM[joint].upper)
        assert lim.velocity == LIM[joint].velocity
    # passive: theta6 = psi in [20, 160] deg, theta3 = 90 deg - psi in [-70, 70] deg
    l6, l3 = URDF.joint_map['joint6'].limit, URDF.joint_map['joint3'].limit
    assert (l6.lower, l6.upper) == pytest.approx((PSI_MIN, PSI_MAX), abs=1e-15)
    assert (l3.lower, l3.upper) == pytest.approx((math.radians(-70), math.radians(70)),
                                                 abs=1e-12)


@st.composite
def motor_configs(draw):
    t2 = draw(st.floats(LO[1], HI[1]))
    t5 = t2 - draw(st.floats(PSI_MIN, PSI_MAX))
    assume(LO[2] <= t5 <= HI[2])
    return np.array([draw(st.floats(LO[0], HI[0])), t2, t5, draw(st.floats(LO[3], HI[3]))])


@settings(max_examples=50, deadline=None)
@given(motor_configs())
def test_urdf_fk_matches_model(q):
    theta = ROBOT.joint_angles(q)
    # The reference parser's scene graph (trimesh) stores a joint transform within 1e-8 of the
    # identity as the identity, so a joint angle below ~1e-8 rad is lost there: keep away
    # from those (a precision limit of the checker, not of the URDF).
    assume(np.min(np.abs(np.angle(np.exp(1j * theta[:6])))) > 1e-6)
    # the JointState a robot_state_publisher would get: joint1..joint6 = theta1..theta6
    URDF.update_cfg({f'joint{i + 1}': float(theta[i]) for i in range(6)})
    frames = GEO.frames(q)
    np.testing.assert_allclose(URDF.get_transform('tool0', 'base_link'), ROBOT.fk(q),
                               atol=1e-12)
    for j in range(1, 7):
        np.testing.assert_allclose(URDF.get_transform(f'link{j}', 'base_link'), frames[j],
                                   atol=1e-12)
    # the cut loop closes in the URDF too: the coupler end (link6, x6 = d2) meets the rear
    # end of the forearm (link3, y3 = -d3)
    A = URDF.get_transform('link6', 'base_link') @ np.array([D2, 0.0, 0.0, 1.0])
    B = URDF.get_transform('link3', 'base_link') @ np.array([0.0, -D3, 0.0, 1.0])
    np.testing.assert_allclose(A, B, atol=1e-12)


def test_home_tool_by_hand():
    theta = ROBOT.joint_angles(ROBOT.home)
    URDF.update_cfg({f'joint{i + 1}': float(theta[i]) for i in range(6)})
    T = URDF.get_transform('tool0', 'base_link')
    np.testing.assert_allclose(T[:3, 3], [0.4, 0.0, 0.4], atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-15)


def test_inertials_hook():
    desc = load_description(CONFIG_PATH)
    text = urdf_string(desc, inertials={
        'link2': {'mass': 1.5, 'com': (0.2, 0.0, 0.0),
                  'inertia': (1e-4, 0.0, 0.0, 2e-2, 0.0, 2e-2)}})
    u = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False)
    inertial = u.link_map['link2'].inertial
    assert inertial.mass == 1.5
    np.testing.assert_allclose(inertial.origin[:3, 3], [0.2, 0.0, 0.0])
    np.testing.assert_allclose(np.diag(inertial.inertia), [1e-4, 2e-2, 2e-2])
    assert u.link_map['link3'].inertial is None
    with pytest.raises(ValueError, match='link9'):
        urdf_string(desc, inertials={'link9': {'mass': 1.0, 'com': (0, 0, 0),
                                               'inertia': (1, 0, 0, 1, 0, 1)}})
    with pytest.raises(ValueError, match='mass'):
        urdf_string(desc, inertials={'link2': {'mass': -1.0, 'com': (0, 0, 0),
                                               'inertia': (1, 0, 0, 1, 0, 1)}})


def test_inertial_blocks_carry_the_dynamic_parameters():
    """
    Check that the URDF inertials give back the dynamic model's standard parameters.

    Each link's URDF inertial (mass, centre of mass and inertia tensor in the link frame)
    gives back the body's Khalil standard parameters M_j, MS_j = M_j * c_j and J_j of the
    dynamic model.
    """
    bodies = ROBOT.inertial_model.bodies
    for j in range(1, 7):
        link = URDF.link_map[f'link{j}']
        b = bodies[j]
        if b.mass_kg <= 0.0:
            assert link.inertial is None
            continue
        assert link.inertial.mass == pytest.approx(b.mass_kg, rel=1e-12)
        com = link.inertial.origin[:3, 3]
        np.testing.assert_allclose(link.inertial.mass * com, b.first_moment_kg_m, atol=1e-12)
        # the URDF tensor is about the centre of mass, axes of the link frame: moved to O_j by
        # the parallel-axis theorem it is the standard J_j (about O_j, frame j)
        np.testing.assert_allclose(link.inertial.origin[:3, :3], np.eye(3), atol=1e-15)
        Jc = np.asarray(link.inertial.inertia, dtype=float)
        np.testing.assert_allclose(Jc, Jc.T, atol=0)
        m = link.inertial.mass
        J_O = Jc + m * (com @ com * np.eye(3) - np.outer(com, com))
        np.testing.assert_allclose(J_O, b.inertia_kg_m2, rtol=1e-9, atol=1e-12)
        # physically consistent: principal moments >= 0 and each <= the sum of the other two
        # (a slender part modelled as a line mass has one principal moment 0)
        lam = np.linalg.eigvalsh(Jc)
        assert lam[0] >= -1e-15 and lam[2] <= lam[0] + lam[1] + 1e-15, (j, lam)


# ----------------------------------------------------------------- issue 15: a real-robot path
CONFIG = yaml.safe_load(CONFIG_PATH.read_text())      # read here, not through the model
MOTORS = ('joint1', 'joint2', 'joint5', 'joint4')


def test_effort_and_velocity_limits_are_the_configs():
    drives = CONFIG['design']['drives']
    for joint in MOTORS:
        lim = URDF.joint_map[joint].limit
        assert lim.effort == drives[joint]['peak_torque_nm'] == 9.0
        assert lim.velocity == CONFIG['limits'][joint]['velocity']
    for joint in ('joint3', 'joint6'):                 # passive: no drive
        assert URDF.joint_map[joint].limit.effort == 0.0


def test_ros2_control_block():
    root = ET.fromstring(URDF_PATH.read_text())
    blocks = root.findall('ros2_control')
    assert len(blocks) == 1 and blocks[0].get('type') == 'system'
    assert blocks[0].find('hardware/plugin').text == 'mock_components/GenericSystem'
    joints = blocks[0].findall('joint')
    assert tuple(j.get('name') for j in joints) == MOTORS
    home = dict(zip(MOTORS, CONFIG['configurations']['home']))
    for j in joints:
        name = j.get('name')
        peak = CONFIG['design']['drives'][name]['peak_torque_nm']
        commands = j.findall('command_interface')
        assert [c.get('name') for c in commands] == ['effort']
        params = {p.get('name'): float(p.text) for p in commands[0].findall('param')}
        assert params == {'min': -peak, 'max': peak}
        states = j.findall('state_interface')
        assert [s.get('name') for s in states] == ['position', 'velocity']
        assert float(states[0].find("param[@name='initial_value']").text) == home[name]


def test_controller_yaml_matches_the_urdf_and_dynamics_node():
    """
    Check config/ros2_control.yaml against the URDF and what dynamics_node publishes.

    The effort controller's joints are the URDF's effort-commanded joints, in the order of
    dynamics_node's Float64MultiArray (simulation.FEEDFORWARD_JOINTS); the broadcaster's
    joints and interfaces are the URDF's state interfaces.
    """
    from parabot_model.simulation import FEEDFORWARD_JOINTS
    cfg = yaml.safe_load((REPO / 'config' / 'ros2_control.yaml').read_text())
    manager = cfg['controller_manager']['ros__parameters']
    assert manager['effort_controller']['type'] == \
        'effort_controllers/JointGroupEffortController'
    assert manager['joint_state_broadcaster']['type'] == \
        'joint_state_broadcaster/JointStateBroadcaster'
    effort_joints = cfg['effort_controller']['ros__parameters']['joints']
    assert tuple(effort_joints) == tuple(FEEDFORWARD_JOINTS) == ('joint1', 'joint2', 'joint5')
    root = ET.fromstring(URDF_PATH.read_text())
    commanded = {j.get('name') for j in root.findall('ros2_control/joint')
                 if j.find("command_interface[@name='effort']") is not None}
    assert set(effort_joints) <= commanded
    jsb = cfg['joint_state_broadcaster']['ros__parameters']
    assert tuple(jsb['joints']) == MOTORS and jsb['interfaces'] == ['position', 'velocity']


def _on_an_axis(xyz, tol=1e-12):
    """Return the index of the link axis the point lies on (-1: the origin), else None."""
    nonzero = [i for i in range(3) if abs(xyz[i]) > tol]
    return -1 if not nonzero else (nonzero[0] if len(nonzero) == 1 else None)


def test_visual_and_collision_origins_on_the_link_axes():
    """
    Check every shape's origin lies on an axis of its link frame, tubes as in the design.

    Visual and collision equal; every origin on an axis of the link (or at its origin); a
    tube centred between its from_m and to_m on its axis, its long side (the shape's z) along
    that axis, its section and length the design's (config/parabot.yaml, read as YAML here).
    """
    lengths = CONFIG['lengths_m']

    def length(v):
        if isinstance(v, str):
            return -lengths[v[1:]] if v.startswith('-') else lengths[v]
        return float(v)

    tubes = {p['name']: p for body in CONFIG['design']['bodies'].values()
             for p in body['parts'] if p['shape'] != 'point_mass'}
    seen = set()
    for link in URDF.link_map.values():
        assert len(link.visuals) == len(link.collisions)
        for vis, col in zip(link.visuals, link.collisions):
            np.testing.assert_array_equal(vis.origin, col.origin)
            assert _on_an_axis(vis.origin[:3, 3]) is not None, (link.name, vis.origin)
            if vis.name not in tubes:
                continue
            part = tubes[vis.name]
            seen.add(vis.name)
            k = 'xyz'.index(part['axis'])
            a, b = length(part['from_m']), length(part['to_m'])
            centre = np.zeros(3)
            centre[k] = 0.5 * (a + b)
            np.testing.assert_allclose(vis.origin[:3, 3], centre, atol=1e-12)
            np.testing.assert_allclose(abs(vis.origin[k, 2]), 1.0, atol=1e-12)
            if part['shape'] == 'square_tube':
                np.testing.assert_allclose(vis.geometry.box.size,
                                           [part['outer_m'], part['outer_m'], b - a],
                                           atol=1e-12)
            else:
                assert vis.geometry.cylinder.radius == pytest.approx(0.5 * part['outer_m'])
                assert vis.geometry.cylinder.length == pytest.approx(b - a, abs=1e-12)
    assert seen == set(tubes)
