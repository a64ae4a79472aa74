"""Euler buckling against the textbook formula."""

import math

from parabot_model.sizing.buckling import buckling_utilisation, euler_critical_load_n
from parabot_model.sizing.sections import SquareTube
import pytest


def test_euler_pinned_pinned_and_cantilever():
    # E = 70 GPa, I = 1e-8 m^4, L = 1 m: P_cr = pi^2 * 700 N
    assert euler_critical_load_n(70e9, 1e-8, 1.0, 1.0) == pytest.approx(math.pi ** 2 * 700.0)
    # clamped-free: effective length 2L -> a quarter
    assert euler_critical_load_n(70e9, 1e-8, 1.0, 2.0) == pytest.approx(
        math.pi ** 2 * 700.0 / 4)


def test_thesis_body2_buckling_by_hand():
    # a = 74 mm, b = 70 mm: I = (0.074^4 - 0.070^4) / 12 = (2.9986576e-5 - 2.401e-5) / 12
    tube = SquareTube(0.074, 0.070)
    second_moment = (2.9986576e-5 - 2.401e-5) / 12
    assert tube.second_moment_m4 == pytest.approx(second_moment, rel=1e-12)
    p_cr = math.pi ** 2 * 70e9 * second_moment / (2 * 0.4) ** 2
    assert buckling_utilisation(44.82, tube, 0.4, 70e9, 2.0, 2.0) == pytest.approx(
        2 * 44.82 / p_cr)
    assert buckling_utilisation(-10.0, tube, 0.4, 70e9, 2.0, 2.0) == 0.0


def test_bad_input_named():
    with pytest.raises(ValueError, match='k_factor'):
        euler_critical_load_n(70e9, 1e-8, 1.0, 0.0)
    with pytest.raises(ValueError, match='length_m'):
        euler_critical_load_n(70e9, 1e-8, float('nan'), 1.0)
