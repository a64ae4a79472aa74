"""
parabot_model.scene: the displayed frames and the design's shapes (no ROS).

Independent expectations: the relative transforms composed down the tree give back the poses;
the two frames of the cut joint7 coincide (the parallelogram closes); at home (upper arm
vertical, forearm horizontal: the thesis's home) the elbow is d2 above the shoulder, the rear
end of the forearm d3 behind it and tool0 L = d4 + tool z ahead, lengths read from the YAML;
the tubes are as long and as thick as the design section says, the motors lie on their joint
axes (joint2/joint5: the shoulder axis y1; the wrist motor: z4 = the forearm's y3).
"""

import math
from pathlib import Path

import numpy as np
from parabot_model import load_robot
from parabot_model.scene import CUT_FRAME_COUPLER, CUT_FRAME_FOREARM, Scene
import pytest
import yaml

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'


@pytest.fixture(scope='module')
def cfg():
    with open(CONFIG_PATH) as f:
        return yaml.safe_load(f)


@pytest.fixture(scope='module')
def scene():
    return Scene(load_robot(CONFIG_PATH))


def _random_q(robot, n, seed=5):
    rng = np.random.default_rng(seed)
    lim = robot.description.limits
    q = np.array([[rng.uniform(lim[j].lower, lim[j].upper) for j in robot.motor_joints]
                  for _ in range(n)])
    return q


def _length(value, lengths):
    """Return a design length: a number, or a name of lengths_m, optionally negated ('-d3')."""
    if isinstance(value, str):
        return -lengths[value[1:]] if value.startswith('-') else lengths[value]
    return float(value)


def test_frames_are_the_urdf_links_plus_both_sides_of_the_cut(scene):
    names = [f.name for f in scene.frames]
    assert names[0] == 'base_link'
    assert set(names) == {'base_link', 'tool0', CUT_FRAME_COUPLER, CUT_FRAME_FOREARM} | {
        f'link{i}' for i in range(1, 7)}
    seen = {'base_link'}
    for f in scene.frames[1:]:
        assert f.parent in seen, f      # every parent before its children
        seen.add(f.name)


def test_transforms_compose_to_the_poses_and_the_loop_closes(scene):
    for q in _random_q(scene.robot, 20):
        poses = scene.poses(q)
        world = {'base_link': np.eye(4)}
        for parent, child, T in scene.transforms(q):
            world[child] = world[parent] @ T
        for name, T in poses.items():
            np.testing.assert_allclose(world[name], T, atol=1e-12)
        a, b = world[CUT_FRAME_COUPLER], world[CUT_FRAME_FOREARM]
        assert np.linalg.norm(a[:3, 3] - b[:3, 3]) <= 1e-9
        np.testing.assert_allclose(a[:3, :3], b[:3, :3], atol=1e-9)


def test_home_by_hand(scene, cfg):
    d2, d3, d4 = (cfg['lengths_m'][k] for k in ('d2', 'd3', 'd4'))
    L = d4 + cfg['tool']['xyz'][2]
    poses = scene.poses(np.array([0.0, -math.pi / 2, -math.pi, 0.0]))
    np.testing.assert_allclose(poses['link3'][:3, 3], [0.0, 0.0, d2], atol=1e-12)
    np.testing.assert_allclose(poses[CUT_FRAME_FOREARM][:3, 3], [-d3, 0.0, d2], atol=1e-12)
    np.testing.assert_allclose(poses['link6'][:3, 3], [-d3, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(poses['tool0'][:3, 3], [L, 0.0, d2], atol=1e-12)


def test_design_shapes(scene, cfg):
    lengths = cfg['lengths_m']
    prims = {p.name: p for p in scene.primitives}
    for body in cfg['design']['bodies'].values():
        for part in body['parts']:
            if part['shape'] == 'point_mass':
                continue
            p = prims[part['name']]
            ends = [_length(v, lengths) for v in (part['from_m'], part['to_m'])]
            assert p.size_m[2] == pytest.approx(abs(ends[1] - ends[0]), abs=1e-12)
            assert p.size_m[0] == part['outer_m']
            assert p.kind == ('box' if part['shape'] == 'square_tube' else 'cylinder')
    # the motors' long sides: the shoulder axis y1 (joints 2 and 5), the wrist axis y3
    for name in ('motor_joint2', 'motor_joint5', 'wrist_motor'):
        np.testing.assert_allclose(np.abs(prims[name].T_frame_primitive[:3, 2]),
                                   [0.0, 1.0, 0.0], atol=1e-12)
    # the forearm tube spans the rear end O7 (y3 = -d3) to the wrist O4 (y3 = d4) at home
    poses = scene.poses(np.array([0.0, -math.pi / 2, -math.pi, 0.0]))
    ends = prims['forearm_tube'].axis_ends(poses['link3'])
    xs = sorted(ends[:, 0])
    assert xs == pytest.approx([-lengths['d3'], lengths['d4']], abs=1e-12)
