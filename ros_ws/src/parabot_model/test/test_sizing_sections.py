"""Tube section properties against hand calculations (thesis §4.5 sections)."""

import math

from parabot_model.sizing.sections import RoundTube, SquareTube, with_wall
import pytest


def test_round_tube_thesis_body3_by_hand():
    # D = 64 mm, d = 60 mm: D^2 - d^2 = 0.004096 - 0.0036 = 0.000496 m^2,
    # D^4 - d^4 = 1.6777216e-5 - 1.296e-5 = 3.817216e-6 m^4
    t = RoundTube(0.064, 0.060)
    assert t.area_m2 == pytest.approx(math.pi / 4 * 0.000496, rel=1e-12)
    assert t.second_moment_m4 == pytest.approx(math.pi / 64 * 3.817216e-6, rel=1e-12)
    assert t.torsion_constant_m4 == pytest.approx(math.pi / 32 * 3.817216e-6, rel=1e-12)
    assert t.outer_fibre_m == 0.032
    assert t.wall_m == pytest.approx(0.002)
    # thesis §4.6: M3 = rho pi/4 (L1 + L2)(D^2 - d^2) = 0.631 kg
    assert 2700 * 0.6 * t.area_m2 == pytest.approx(0.631, abs=5e-4)


def test_square_tube_second_moment_by_parallel_axis_of_its_four_walls():
    a, t = 0.074, 0.002
    tube = SquareTube(a, a - 2 * t)
    # two walls parallel to the axis (width a, thickness t) at distance (a - t) / 2,
    # two walls across it (thickness t, height a - 2t) centred on the axis
    flanges = 2 * (a * t ** 3 / 12 + a * t * ((a - t) / 2) ** 2)
    webs = 2 * (t * (a - 2 * t) ** 3 / 12)
    assert tube.second_moment_m4 == pytest.approx(flanges + webs, rel=1e-12)
    assert tube.area_m2 == pytest.approx(4 * a * t - 4 * t * t, rel=1e-12)
    # thesis §4.6: M2 = rho L3 (a^2 - b^2) = 0.622 kg, M6 = 0.298 kg
    assert 2700 * 0.4 * tube.area_m2 == pytest.approx(0.622, abs=5e-4)
    assert 2700 * 0.4 * SquareTube(0.026, 0.020).area_m2 == pytest.approx(0.298, abs=5e-4)


def test_shear_factors_limits():
    # solid sections: 4/3 (circle) and 3/2 (rectangle), the textbook values
    assert RoundTube(0.05, 0.0).shear_factor == pytest.approx(4 / 3)
    assert SquareTube(0.05, 0.0).shear_factor == pytest.approx(1.5)
    # thin walls: 2 for a thin round tube
    assert RoundTube(0.1, 0.0999).shear_factor == pytest.approx(2.0, rel=1e-3)
    # thin square tube: V Q / (I 2t), Q ~ a^2 t / 2 + 2 t (a/2)^2 / 2 = 3 a^2 t / 4,
    # I ~ 2 a t (a/2)^2 + 2 t a^3 / 12 = 2 a^3 t / 3, A ~ 4 a t -> k = A Q / (2 t I) = 9/4
    assert SquareTube(0.1, 0.0999).shear_factor == pytest.approx(9 / 4, rel=1e-3)


def test_torsion_thin_wall_bredt_and_round():
    tube = SquareTube(0.04, 0.036)          # t = 2 mm, mid-line side 38 mm
    assert tube.torsion_stress_pa(10.0) == pytest.approx(10.0 / (2 * 0.038 ** 2 * 0.002))
    r = RoundTube(0.04, 0.0)
    # solid shaft: tau = 16 T / (pi D^3)
    assert r.torsion_stress_pa(10.0) == pytest.approx(16 * 10.0 / (math.pi * 0.04 ** 3))


def test_bending_stress_is_m_c_over_i():
    r = RoundTube(0.064, 0.060)
    assert r.bending_stress_pa(3.0, 4.0) == pytest.approx(5.0 * 0.032 / r.second_moment_m4)
    s = SquareTube(0.026, 0.020)
    assert s.bending_stress_pa(0.0, 2.0) == pytest.approx(2.0 * 0.013 * 12 /
                                                          (0.026 ** 4 - 0.020 ** 4))


def test_bad_dimensions_named():
    with pytest.raises(ValueError, match='inner_diameter_m'):
        RoundTube(0.05, 0.06)
    with pytest.raises(ValueError, match='outer_side_m'):
        SquareTube(float('nan'), 0.01)
    with pytest.raises(ValueError, match='kind'):
        with_wall('hexagon', 0.05, 0.002)
