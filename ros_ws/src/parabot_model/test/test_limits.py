"""
The one limits check: hand-computed boundary cases of each window and of the parallelogram.

A small hand-made description (windows chosen for easy arithmetic) gives the boundaries; the
shipped config is checked against its documented degrees.
"""

import math
import re
from types import SimpleNamespace

import numpy as np
from parabot_model import limits, load_robot, MOTOR_JOINTS
from parabot_model.description import JointLimits
import pytest

WINDOWS = {'joint1': (-1.0, 1.0), 'joint2': (-2.5, -0.5), 'joint5': (-4.0, -2.0),
           'joint4': (-3.0, 3.0)}


def make_desc(psi_range=(0.4, 2.6), windows=None):
    windows = windows or WINDOWS
    return SimpleNamespace(
        motor_joints=MOTOR_JOINTS, parallelogram_range=psi_range,
        limits={j: JointLimits(lo, hi, 1.0, 1.0, 1.0) for j, (lo, hi) in windows.items()})


DESC = make_desc()
# inside everything: psi = -1.5 - (-3.0) = 1.5
INSIDE = (0.0, -1.5, -3.0, 0.0)


def with_value(i, v):
    q = list(INSIDE)
    q[i] = v
    return q


def test_a_configuration_inside_every_window():
    found = limits.check_limits(DESC, INSIDE)
    assert found == ('', '') and found.ok
    assert isinstance(found, limits.LimitCheck)
    assert limits.within_limits(DESC, INSIDE) is True


@pytest.mark.parametrize('i, joint', [(0, 'joint1'), (3, 'joint4')])
def test_each_window_edge_of_joints_outside_the_loop(i, joint):
    lo, hi = WINDOWS[joint]
    for v in (lo, hi, lo - 0.5e-12, hi + 0.5e-12):      # on the edge, or within the tolerance
        assert limits.check_limits(DESC, with_value(i, v)).ok, v
    for v in (lo - 1e-9, hi + 1e-9):
        found = limits.check_limits(DESC, with_value(i, v))
        assert found.reason == limits.REASON_JOINT_LIMITS and not found.ok
        assert found.message == f'{joint} = {v!r} outside its limits [{lo!r}, {hi!r}]'


def test_joint2_and_joint5_window_edges():
    # joint2 at its edges with joint5 chosen to keep psi = 1.5 inside [0.4, 2.6]
    for t2 in (-2.5, -0.5):
        assert limits.check_limits(DESC, (0.0, t2, t2 - 1.5, 0.0)).ok
    found = limits.check_limits(DESC, (0.0, -0.5 + 1e-9, -2.0, 0.0))
    assert found.reason == limits.REASON_JOINT_LIMITS and found.message.startswith('joint2 = ')
    # joint5 just below -4 (psi = -2.5 + 4 = 1.5 would be fine)
    found = limits.check_limits(DESC, (0.0, -2.5, -4.0 - 1e-9, 0.0))
    assert found.reason == limits.REASON_JOINT_LIMITS and found.message.startswith('joint5 = ')
    assert limits.check_limits(DESC, (0.0, -2.5, -4.0, 0.0)).ok


def test_the_parallelogram_range_edges():
    # psi = t2 - t5 with both joints inside their windows
    on_min, on_max = (0.0, -1.6, -2.0, 0.0), (0.0, -1.4, -4.0, 0.0)   # psi 0.4 and 2.6
    assert limits.check_limits(DESC, on_min).ok and limits.check_limits(DESC, on_max).ok
    below = (0.0, -1.6 - 1e-9, -2.0, 0.0)       # psi = 0.4 - 1e-9
    above = (0.0, -1.4 + 1e-9, -4.0, 0.0)       # psi = 2.6 + 1e-9
    for q, edge in ((below, 0.4), (above, 2.6)):
        found = limits.check_limits(DESC, q)
        assert found.reason == limits.REASON_PARALLELOGRAM
        psi = q[1] - q[2]
        assert abs(psi - edge) < 2e-9
        # the fewest digits that show psi outside: 0.4 - 1e-9 needs nine, 2.6 + 1e-9 ten
        shown = {0.4: '0.399999999', 2.6: '2.600000001'}[edge]
        assert found.message == (f'parallelogram angle joint2 - joint5 = {shown} outside '
                                 f'[0.4, 2.6]')


def test_a_joint_outside_is_named_before_the_parallelogram():
    # joint1 outside and psi = -0.5 - (-2.0) = 1.5 fine; then joint2 outside and psi 3.5
    assert limits.check_limits(DESC, (1.5, -1.5, -3.0, 0.0)).message.startswith('joint1')
    assert limits.check_limits(DESC, (0.0, -0.4, -3.9, 0.0)).message.startswith('joint2')


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_is_invalid_input(bad):
    found = limits.check_limits(DESC, with_value(2, bad))
    assert found.reason == limits.REASON_INVALID_INPUT
    assert found.message == f'joint5 = {bad!r} is not finite'
    assert limits.within_limits(DESC, with_value(2, bad)) is False


def test_shapes():
    with pytest.raises(ValueError, match='shape'):
        limits.check_limits(DESC, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match=r'within_limits takes \(N, 4\)'):
        limits.check_limits(DESC, np.zeros((2, 4)))
    with pytest.raises(ValueError, match='shape'):
        limits.within_limits(DESC, np.zeros((2, 3)))


def test_vectorised_form_agrees_with_the_check():
    rng = np.random.default_rng(3)
    lo = np.array([WINDOWS[j][0] for j in MOTOR_JOINTS])
    hi = np.array([WINDOWS[j][1] for j in MOTOR_JOINTS])
    q = rng.uniform(lo - 0.3, hi + 0.3, size=(4000, 4))
    # plus the hand-made edge cases and a NaN row
    edges = np.array([INSIDE, (0.0, -1.6, -2.0, 0.0), (0.0, -1.6 - 1e-9, -2.0, 0.0),
                      (1.0, -0.5, -2.0, 3.0), (1.0 + 1e-9, -0.5, -2.0, 3.0),
                      (0.0, math.nan, -3.0, 0.0)])
    q = np.vstack([q, edges])
    mask = limits.within_limits(DESC, q)
    assert mask.shape == (len(q),) and mask.dtype == bool
    expected = np.array([limits.check_limits(DESC, x).ok for x in q])
    np.testing.assert_array_equal(mask, expected)
    assert 0.1 < mask[:4000].mean() < 0.9         # both outcomes occur
    np.testing.assert_array_equal(mask[-6:], [True, True, False, True, False, False])


def test_feasible_polygon_by_hand():
    # box t2 in [-2.5, -0.5], t5 in [-4, -2]; psi = t2 - t5 <= 2.6 cuts the corner (-0.5, -4)
    # (psi 3.5) at (-1.4, -4) and (-0.5, -3.1); psi >= 0.4 cuts (-2.5, -2) (psi -0.5) at
    # (-1.6, -2) and (-2.5, -2.9). Area: 4 - 2 * 0.9^2 / 2 = 3.19.
    poly = limits.feasible_polygon(DESC)
    expected = [(-2.5, -4.0), (-1.4, -4.0), (-0.5, -3.1), (-0.5, -2.0), (-1.6, -2.0),
                (-2.5, -2.9)]
    assert poly.shape == (6, 2)
    start = int(np.argmin(np.hypot(poly[:, 0] + 2.5, poly[:, 1] + 4.0)))
    np.testing.assert_allclose(np.roll(poly, -start, axis=0), expected, atol=1e-12)
    x, y = poly[:, 0], poly[:, 1]
    signed = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert signed == pytest.approx(3.19, abs=1e-12)          # > 0: counter-clockwise
    # every vertex passes the check (joint1, joint4 at 0)
    q = np.column_stack([np.zeros(6), x, y, np.zeros(6)])
    assert limits.within_limits(DESC, q).all()


def test_feasible_polygon_through_a_corner_and_empty():
    # psi_max = 3.5 passes exactly through the corner (-0.5, -4): kept once, 5 vertices
    poly = limits.feasible_polygon(make_desc(psi_range=(0.4, 3.5)))
    assert len(poly) == 5
    assert min(np.hypot(*(p - (-0.5, -4.0))) for p in poly) < 1e-12
    # psi in [0.4, 0.5] but the box has psi >= -2.5 + 3.5 = 1.0 everywhere
    windows = dict(WINDOWS, joint5=(-4.0, -3.5))
    assert limits.feasible_polygon(make_desc(psi_range=(0.4, 0.5), windows=windows)).shape \
        == (0, 2)


def test_the_shipped_config_in_degrees():
    robot = load_robot()
    desc = robot.description
    # config: joint2 in [-160, -20] deg, psi in [20, 160] deg
    assert desc.limits['joint2'].lower == pytest.approx(math.radians(-160))
    home = robot.home
    assert robot.check_limits(home) == limits.check_limits(desc, home) == ('', '')
    q = (0.0, math.radians(-19.9), math.radians(-120.0), 0.0)
    found = robot.check_limits(q)
    assert found.reason == limits.REASON_JOINT_LIMITS and 'joint2' in found.message
    # psi = -20 - (-190) = 170 deg > 160
    q = (0.0, math.radians(-20.0), math.radians(-190.0), 0.0)
    assert robot.check_limits(q).reason == limits.REASON_PARALLELOGRAM
    assert robot.within_limits(np.array([home, q])).tolist() == [True, False]


def test_messages_print_the_fewest_digits_that_show_the_value_outside():
    """
    Check the digits of a limit message (issue 15: limits printed with 16 digits).

    The README's example: joint2 = 0.429 against [-160, -20] deg prints three digits; a value
    1e-9 beyond a limit prints the digits that show it (the printed value parsed back still
    lies outside the printed bounds); a round value keeps its '.0'.
    """
    robot = load_robot()
    assert robot.check_limits([0.0, 0.429, -3.0, 0.0]).message == \
        'joint2 = 0.429 outside its limits [-2.79, -0.349]'
    assert robot.check_limits([10.0, -1.5, -3.0, 0.0]).message == \
        'joint1 = 10.0 outside its limits [-2.97, 2.97]'
    hi = robot.description.limits['joint2'].upper
    message = robot.check_limits([0.0, hi + 1e-9, -3.0, 0.0]).message
    v, lo_s, hi_s = re.match(r'joint2 = (\S+) outside its limits \[(\S+), (\S+)\]',
                             message).groups()
    assert float(v) > float(hi_s) and len(v.lstrip('-').replace('.', '')) <= 12, message
    assert limits.format_outside(5.0, 0.0, 1.0) == ('5.0', '0.0', '1.0')
