"""Workspace figures against hand calculations; the section agrees with the IK."""

import math
from pathlib import Path

from matplotlib.path import Path as MplPath
import numpy as np
from parabot_model import load_robot
from parabot_model.workspace import feasible_polygon, main, reach_figures, section_path
import pytest

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
ROBOT = load_robot(CONFIG_PATH)
DESC = ROBOT.description
FIG = reach_figures(DESC, n_per_edge=20001)
D2 = D4 = 0.4
deg = math.radians


def test_reach_by_hand():
    # |p| = 2 d sin(psi / 2) (d2 = d4 = d); psi = joint2 - joint5 spans its whole allowed
    # range [20, 160] deg inside the limit box (joint2 in [-160, -20], joint5 in [-250, -120])
    assert FIG['max_reach_m'] == pytest.approx(0.8 * math.sin(deg(80)), abs=1e-9)
    assert FIG['min_reach_m'] == pytest.approx(0.8 * math.sin(deg(10)), abs=1e-9)


def test_height_and_horizontal_by_hand():
    # z = -d2 sin t2 + d4 sin t5: max at t2 = -90, t5 = -250 deg (psi = 160, allowed)
    assert FIG['max_height_m'] == pytest.approx(0.4 + 0.4 * math.sin(deg(110)), abs=1e-9)
    # min at the corner t2 = -20, t5 = -120 deg (psi = 100)
    assert FIG['min_height_m'] == pytest.approx(0.4 * math.sin(deg(20)) - 0.4 * math.sin(deg(60)),
                                                abs=1e-9)
    # rho = d2 cos t2 - d4 cos t5: forward max at t2 = -20, t5 = -180 (psi = 160)
    assert FIG['max_forward_m'] == pytest.approx(0.4 * math.cos(deg(20)) + 0.4, abs=1e-9)
    # behind: t2 = -160, t5 = -250 (psi = 90)
    assert FIG['max_backward_m'] == pytest.approx(
        0.4 * math.cos(deg(20)) - 0.4 * math.cos(deg(70)), abs=1e-9)


def test_section_area_equals_jacobian_integral():
    # area = integral over the feasible (t2, t5) polygon of |det| = d2 d4 sin(t2 - t5)
    poly = MplPath(feasible_polygon(DESC))
    n = 1200
    a, b = DESC.limits['joint2'].lower, DESC.limits['joint2'].upper
    c, d = DESC.limits['joint5'].lower, DESC.limits['joint5'].upper
    t2 = a + (np.arange(n) + 0.5) * (b - a) / n
    t5 = c + (np.arange(n) + 0.5) * (d - c) / n
    G2, G5 = np.meshgrid(t2, t5)
    inside = poly.contains_points(np.column_stack([G2.ravel(), G5.ravel()]))
    integrand = D2 * D4 * np.sin(G2.ravel() - G5.ravel()) * inside
    area = integrand.sum() * (b - a) * (d - c) / n ** 2
    assert FIG['section_area_m2'] == pytest.approx(area, rel=2e-3)


def test_section_agrees_with_ik():
    sec = section_path(DESC)
    path = MplPath(sec)
    rng = np.random.default_rng(11)
    pts = rng.uniform([-0.85, -0.85], [0.85, 0.85], size=(3000, 2))
    # keep points at least 2 mm from the boundary
    dist = np.min(np.hypot(pts[:, None, 0] - sec[None, ::7, 0],
                           pts[:, None, 1] - sec[None, ::7, 1]), axis=1)
    pts = pts[dist > 2e-3]
    inside = path.contains_points(pts)
    P = np.column_stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]])
    res = ROBOT.ik(P, position_only=True, seed=[0.0, -1.5, -3.1, 0.0])
    np.testing.assert_array_equal(res.success, inside)
    assert inside.sum() > 300 and (~inside).sum() > 300


def test_command_writes_png(tmp_path, capsys):
    out = tmp_path / 'ws.png'
    assert main(['--config', str(CONFIG_PATH), '--out', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'max_reach_m' in capsys.readouterr().out
