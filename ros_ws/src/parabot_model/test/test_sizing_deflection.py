"""Tool-point deflection (virtual work) against textbook beam formulas."""

import math

from parabot_model.inertia import Material
from parabot_model.sizing.beam import BeamLoads, bending_deflection_integral, internal_loads
from parabot_model.sizing.deflection import tool_deflection
from parabot_model.sizing.loads import ArmDesign, LoopLoads
from parabot_model.sizing.sections import RoundTube, SquareTube
import pytest

E = 70e9
ALU = Material('aluminium', 2700.0, E, 250e6)
RIGID = RoundTube(5.0, 0.0)          # I ~ 0.3 m^4: deflection contributions ~1e-12 of a tube
HOME = (-math.pi / 2, -math.pi)
P = 9.81


def _design(**sections):
    secs = {'body2': RIGID, 'body3': RIGID, 'body5': RIGID, 'body6': RIGID}
    secs.update(sections)
    return ArmDesign(0.4, 0.2, 0.4, secs, ALU)


def _payload_only():
    return LoopLoads(gravity_m_s2=P, own_weight=False, payload_kg=1.0, include_wrist_mass=False)


def test_cantilever_unit_load_gives_pl3_over_3ei():
    L, F = 0.3, 20.0
    sec = SquareTube(0.02, 0.016)

    def cantilever(load):
        b = BeamLoads(length_m=L)
        b.add_point(0.0, (0.0, load, 0.0), (0.0, 0.0, load * L))
        b.add_point(L, (0.0, -load, 0.0))
        return internal_loads(b, n_points=2001)

    bend, axial = bending_deflection_integral(cantilever(F), cantilever(1.0), sec, E)
    assert bend == pytest.approx(F * L ** 3 / (3 * E * sec.second_moment_m4), rel=1e-5)
    assert axial == 0.0


def test_forearm_overhang_alone():
    """
    Check the tool deflection from the forearm overhang alone (body 3 flexible).

    Body 3 flexible only: beam on supports R (rear, via body 6) and O3 (elbow) with an
    overhang a = d4 carrying P at its end: delta = P a^2 (l + a) / (3 E I), l = d3.
    """
    sec = RoundTube(0.064, 0.060)
    d = tool_deflection(_design(body3=sec), *HOME, _payload_only())
    expected = P * 0.4 ** 2 * (0.2 + 0.4) / (3 * E * sec.second_moment_m4)
    assert -d.total_w_m == pytest.approx(expected, rel=1e-4)
    assert -d.bending_m['body3'][1] == pytest.approx(expected, rel=1e-4)
    assert d.total_u_m == pytest.approx(0.0, abs=1e-12)


def test_crank_bending_alone_amplified_by_the_lever():
    """
    Check the tool deflection from the crank bending alone, amplified by the lever d4 / d3.

    Crank flexible only: the coupler force P d4 / d3 bends the crank as a cantilever,
    tip deflection F d3^3 / (3 E I); body 3 turns about O3: tool moves by that * d4 / d3.
    """
    sec = SquareTube(0.014, 0.010)
    d = tool_deflection(_design(body5=sec), *HOME, _payload_only())
    F = P * 0.4 / 0.2
    expected = F * 0.2 ** 3 / (3 * E * sec.second_moment_m4) * 0.4 / 0.2
    assert -d.total_w_m == pytest.approx(expected, rel=1e-4)


def test_upper_arm_and_coupler_axial_strain():
    """
    Check the tool drop from the axial strain of the upper arm and the coupler.

    Body 2 shortens by R2 d2 / (E A2), body 6 stretches by R1 d2 / (E A6); body 3 turns
    about its other pin: tool drop = dl2 (d3 + d4)/d3 + dl6 d4/d3.
    """
    s2, s6 = SquareTube(0.074, 0.070), SquareTube(0.026, 0.020)
    d = tool_deflection(_design(body2=s2, body6=s6), *HOME, _payload_only())
    R2, R1 = P * 0.6 / 0.2, P * 0.4 / 0.2
    dl2 = R2 * 0.4 / (E * s2.area_m2)
    dl6 = R1 * 0.4 / (E * s6.area_m2)
    assert -d.total_w_m == pytest.approx(dl2 * 0.6 / 0.2 + dl6 * 0.4 / 0.2, rel=1e-4)


@pytest.mark.parametrize('theta2', [-math.pi / 4, -math.pi / 3, -2.0])
def test_upper_arm_bending_when_tilted(theta2):
    """
    Only body 2 flexible, forearm horizontal (theta5 = -pi).

    Body 6 is a two-force link, so body 2 gets the payload P at O3 plus an axial force; its
    transverse part P cos(theta2) bends it as a cantilever: O3 moves by delta = P cos(theta2) d2^3
    / (3 E I) along -n2, n2 = (sin t2, cos t2). Body 6 turns about C so body 3 translates with O3
    (the loop stays a parallelogram): the tool moves by -delta n2, vertically -P cos^2(theta2) d2^3
    / (3 E I).
    """
    sec = SquareTube(0.03, 0.026)
    d = tool_deflection(_design(body2=sec), theta2, -math.pi, _payload_only())
    delta = P * math.cos(theta2) * 0.4 ** 3 / (3 * E * sec.second_moment_m4)
    bend = d.bending_m['body2']       # (the axial shortening of body 2 is reported apart)
    assert bend[1] == pytest.approx(-delta * math.cos(theta2), rel=1e-4)
    assert bend[0] == pytest.approx(-delta * math.sin(theta2), rel=1e-4)
