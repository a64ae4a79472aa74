"""
Tests of the trajectories and the dynamic beam loads.

Trajectories and dynamic beam loads: quintic law (thesis 4.45–4.47), region vertices, and
the dynamic model's joint reactions against the independent loop statics at rest.
"""

import math

import numpy as np
from parabot_model.limits import feasible_polygon
from parabot_model.robot import load_robot
from parabot_model.sizing.beam import batch_stresses, internal_loads, stresses
from parabot_model.sizing.config import arm_design, gravity_m_s2
from parabot_model.sizing.dynamic import (demanding_moves, dynamic_beams, quintic_duration,
                                          quintic_move)
from parabot_model.sizing.loads import BODIES, LoopLoads, solve_loop
import pytest


@pytest.fixture(scope='module')
def robot():
    return load_robot()


def test_quintic_peaks_are_15_over_8_and_10_over_sqrt3(robot):
    """
    Check that the quintic's peak rate is 15/8 and its peak acceleration 10/sqrt(3).

    Thesis 4.46–4.47: r' max = 15/8 at s = 1/2, r'' max = 10/sqrt(3) at
    s = (3 - sqrt(3))/6 (by hand from r = 10 s^3 - 15 s^4 + 6 s^5).
    """
    desc = robot.description
    mv = quintic_move('m', (0, -1.0, -3.0, 0), (0, -2.0, -3.0, 0), desc, 20001)
    tf = mv.t_s[-1]
    D = 1.0
    assert np.max(np.abs(mv.qd[:, 1])) == pytest.approx(15 * D / (8 * tf), rel=1e-6)
    assert np.max(np.abs(mv.qdd[:, 1])) == pytest.approx(10 * D / (math.sqrt(3) * tf ** 2),
                                                         rel=1e-6)
    # the governing limit is met exactly: joint2 acceleration 5 rad/s^2 -> t_f^2 = 10/(sqrt3 5)
    lim = desc.limits['joint2']
    expected_tf = max(15 * D / (8 * lim.velocity),
                      math.sqrt(10 * D / (math.sqrt(3) * lim.acceleration)))
    assert tf == pytest.approx(expected_tf)
    # boundary conditions: rest to rest
    assert mv.q[0] == pytest.approx([0, -1.0, -3.0, 0]) and mv.q[-1] == pytest.approx(
        [0, -2.0, -3.0, 0])
    assert np.allclose(mv.qd[[0, -1]], 0.0) and np.allclose(mv.qdd[[0, -1]], 0.0)
    # derivatives consistent with the positions (finite differences)
    dt = mv.t_s[1] - mv.t_s[0]
    assert np.allclose(np.gradient(mv.q[:, 1], dt), mv.qd[:, 1], atol=1e-6)


def test_quintic_duration_picks_the_binding_limit():
    # velocity-bound: D = 8, v = 1, a = 1000 -> t_f = 15
    assert quintic_duration([8.0], [1.0], [1000.0]) == pytest.approx(15.0)
    # acceleration-bound: D = sqrt(3)/10, a = 1 -> t_f = 1
    assert quintic_duration([math.sqrt(3) / 10], [1000.0], [1.0]) == pytest.approx(1.0)


def test_feasible_polygon_inside_limits_and_parallelogram(robot):
    desc = robot.description
    verts = feasible_polygon(desc)
    assert len(verts) >= 3
    l2, l5 = desc.limits['joint2'], desc.limits['joint5']
    pmin, pmax = desc.parallelogram_range
    for t2, t5 in verts:
        assert l2.lower - 1e-9 <= t2 <= l2.upper + 1e-9
        assert l5.lower - 1e-9 <= t5 <= l5.upper + 1e-9
        assert pmin - 1e-9 <= t2 - t5 <= pmax + 1e-9
    # with the configured limits (-160..-20, -250..-120, psi 20..160 deg) the corner
    # (q2, q5) = (-20, -250) has psi = 230 deg and is cut off: (-20, -180) is a vertex
    assert any(math.isclose(t2, math.radians(-20)) and math.isclose(t5, math.radians(-180))
               for t2, t5 in verts)
    moves = demanding_moves(desc, 11)
    assert len(moves) == 2 * len(verts) * (len(verts) - 1)


def test_dynamic_beams_at_rest_match_the_loop_statics(robot):
    """
    Check that the dynamic beam loads at rest match the independent loop statics.

    Newton-Euler + closure force (dynamics.py) and the planar frame statics (loads.py)
    are independent derivations: at rest they must give the same internal loads.
    """
    design, payload = arm_design(robot.description)
    loads = LoopLoads(gravity_m_s2=gravity_m_s2(robot.description), payload_kg=payload)
    q = np.array([[0.0, -1.2, -2.9, 0.0], [0.7, -2.6, -4.2, 1.0], [0.0, -0.5, -2.3, 0.0]])
    batches = dynamic_beams(robot, design, q, np.zeros_like(q), np.zeros_like(q))
    for i, qi in enumerate(q):
        sol = solve_loop(design, qi[1], qi[2], loads)
        for b in BODIES:
            a = internal_loads(batches[b].beam(i))
            ref = internal_loads(sol.beams[b], s_m=a.s_m)
            scale = 1.0 + np.max(np.abs(ref.bending_nm))
            assert np.allclose(a.bending_nm[:, 1], ref.bending_nm[:, 1], atol=1e-9 * scale)
            assert np.allclose(a.axial_n, ref.axial_n, atol=1e-9 * (1 + np.abs(ref.axial_n).max()))
            assert np.allclose(a.bending_nm[:, 0], 0.0, atol=1e-9 * scale)   # no out-of-plane


def test_dynamic_beams_in_motion_are_in_equilibrium(robot):
    design, _ = arm_design(robot.description)
    mv = demanding_moves(robot.description, 21)[1]          # with the base sweep
    batches = dynamic_beams(robot, design, mv.q, mv.qd, mv.qdd)
    for b in BODIES:
        loads = np.max(np.abs(batches[b].forces_n))
        for i in range(len(mv.t_s)):
            f, m = batches[b].beam(i).residual
            # what is left is the tubes' neglected cross-section rotary inertia
            assert np.max(np.abs(f)) < 1e-4 * loads
            assert np.max(np.abs(m)) < 5e-3 * loads * design.length_m(b) + 1e-9
        # the batch stresses equal the one-by-one path
        sig, tau, _ = batch_stresses(batches[b], design.sections[b])
        one = stresses(internal_loads(batches[b].beam(7), 61), design.sections[b])
        assert sig[7] == pytest.approx(one.normal_pa, rel=1e-9)
        assert tau[7] == pytest.approx(one.shear_pa, rel=1e-9)


def test_base_spin_forearm_tension_is_the_centripetal_force_of_the_outboard_masses(robot):
    """
    Check that a base spin tensions the forearm by the outboard masses' centripetal force.

    Hand case for the dynamic beam loads: the arm at home (upper arm vertical, so the elbow
    O3 is on the base axis; forearm horizontal forward, wrist O4 at radius d4) turning about the
    base axis at a constant omega = 3 rad/s (the joint-1 velocity limit), joints 2, 5, 4
    still. Every point moves on a horizontal circle: acceleration omega^2 r towards the axis,
    along the forearm. Cut the front span at x (0 <= x < d4) from the elbow: the outboard part
    (tube mu dx at radius x..d4, wrist motor 0.6 kg and payload 1 kg at O4) is pulled inwards
    only through the cut, so the forearm is in tension
        N(x) = omega^2 (mu (d4^2 - x^2) / 2 + (m_wrist + m_payload) d4)   (6.52 N at x = 0);
    gravity is vertical and adds no axial force there, and the spin adds no bending: the
    front-span bending equals that at rest.
    """
    design, payload = arm_design(robot.description)
    w, d3, d4 = 3.0, design.d3_m, design.d4_m
    mu = design.material.density_kg_m3 * design.sections['body3'].area_m2
    q = np.array([[0.0, -0.5 * math.pi, -math.pi, 0.0]] * 2)
    qd = np.array([[w, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    batches = dynamic_beams(robot, design, q, qd, np.zeros_like(q))
    x = np.linspace(0.0, 0.99 * d4, 12)
    spin = internal_loads(batches['body3'].beam(0), s_m=d3 + x)     # s from the rear end O7
    rest = internal_loads(batches['body3'].beam(1), s_m=d3 + x)
    hand = w ** 2 * (mu * (d4 ** 2 - x ** 2) / 2 + (design.wrist_mass_kg + payload) * d4)
    assert hand[0] == pytest.approx(6.52, abs=0.01)
    np.testing.assert_allclose(spin.axial_n, hand, rtol=1e-5)
    np.testing.assert_allclose(rest.axial_n, 0.0, atol=1e-9)
    np.testing.assert_allclose(spin.bending_nm, rest.bending_nm, atol=1e-6)
