"""
The vectorised sizing paths (issue 17 speed) against the per-pose ones and the scalar beam.

The batch beam loads are checked against ``internal_loads`` (the scalar cumulative sums of
beam.py, a separate implementation), the batch loop statics pose by pose against one-pose
solves (indexing), and the static utilisations against check_pose.
"""

import math

import numpy as np
from parabot_model.inertia import Material
from parabot_model.sizing.beam import batch_internal_loads, BatchBeam, internal_loads, \
    sample_grid
from parabot_model.sizing.deflection import tool_deflection, tool_deflections
from parabot_model.sizing.loads import ArmDesign, LoopLoads, solve_loop, solve_loops
from parabot_model.sizing.sections import RoundTube, SquareTube
from parabot_model.sizing.strength import check_pose, pose_utilisations
import pytest

ALU = Material('aluminium', 2700.0, 70e9, 250e6)
DESIGN = ArmDesign(0.4, 0.2, 0.4, {'body3': RoundTube(0.064, 0.060),
                                   'body6': SquareTube(0.026, 0.020),
                                   'body2': SquareTube(0.074, 0.070),
                                   'body5': SquareTube(0.014, 0.010)}, ALU,
                   wrist_mass_kg=0.6, tool_z_m=0.05)
LOADS = LoopLoads(gravity_m_s2=9.81, own_weight=True, payload_kg=1.0, include_wrist_mass=True)
K = {'body2': 2.0, 'body5': 2.0, 'body6': 1.0}


def _poses(n=7, seed=0):
    rng = np.random.default_rng(seed)
    t2 = rng.uniform(-2.7, -0.4, n)
    psi = rng.uniform(0.4, 2.7, n)
    return t2, t2 - psi


def test_batch_internal_loads_equal_the_scalar_cumulative_sums():
    rng = np.random.default_rng(1)
    L, n = 0.7, 5
    stations = np.array([0.0, 0.2, 0.45, L])
    batch = BatchBeam(L, stations, rng.normal(size=(n, 4, 3)), rng.normal(size=(n, 4, 3)),
                      rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    grid = sample_grid(L, list(stations), 41)
    il = batch_internal_loads(batch, grid)
    for i in range(n):
        ref = internal_loads(batch.beam(i), s_m=grid)
        np.testing.assert_allclose(il.axial_n[i], ref.axial_n, atol=1e-12)
        np.testing.assert_allclose(il.shear_n[i], ref.shear_n, atol=1e-12)
        np.testing.assert_allclose(il.torsion_nm[i], ref.torsion_nm, atol=1e-12)
        np.testing.assert_allclose(il.bending_nm[i], ref.bending_nm, atol=1e-12)


def test_loop_batch_pose_by_pose():
    t2, t5 = _poses()
    batch = solve_loops(DESIGN, t2, t5, LOADS)
    for i in range(t2.size):
        one = solve_loop(DESIGN, t2[i], t5[i], LOADS)
        assert batch.tau2_nm[i] == pytest.approx(one.tau2_nm, abs=1e-12)
        assert batch.tau5_nm[i] == pytest.approx(one.tau5_nm, abs=1e-12)
        for name, f in one.pin_forces_n.items():
            np.testing.assert_allclose(batch.pin_forces_n[name][i], f, atol=1e-12)
        for b in one.beams:
            force, moment = batch.beams[b].beam(i).residual
            assert np.allclose(force, 0.0, atol=1e-9) and np.allclose(moment, 0.0, atol=1e-9)


def test_static_utilisations_and_deflections_pose_by_pose():
    t2, t5 = _poses(5, seed=2)
    util, _ = pose_utilisations(DESIGN, t2, t5, LOADS, 2.0, K)
    defl = tool_deflections(DESIGN, t2, t5, LOADS, n_points=101)
    for i in range(t2.size):
        checks = check_pose(DESIGN, t2[i], t5[i], LOADS, 2.0, K)
        for b, c in checks.items():
            assert util[b][i] == pytest.approx(c.utilisation, rel=1e-12)
        d = tool_deflection(DESIGN, t2[i], t5[i], LOADS, n_points=101)
        assert defl.magnitude_m[i] == pytest.approx(d.magnitude_m, rel=1e-12)
    assert math.isfinite(float(np.max(defl.magnitude_m)))


def test_mirror_poses_tie_and_the_tie_goes_to_the_smaller_pose():
    """
    Mirror poses load the upper arm alike; a tie goes to the smaller pose (q2, q5).

    With the forearm horizontal (q5 = -180 deg) the upper arm at q2 = -160 deg and at -20 deg
    is tilted by the same 70 deg from the vertical on either side: the same bending, the same
    axial load (the loop is its own mirror image), so the same utilisation up to rounding. An
    argmax broke that tie by the last bits, which differ between CPUs; worst_index takes the
    smallest key among values equal within TIE_RTOL (the first index without keys).
    """
    from parabot_model.sizing.analysis import TIE_RTOL, worst_index
    t2 = np.radians([-20.0, -160.0])
    t5 = np.radians([-180.0, -180.0])
    util, _ = pose_utilisations(DESIGN, t2, t5, LOADS, 2.0, K)
    assert util['body2'][0] == pytest.approx(util['body2'][1], rel=1e-12)
    poses = list(zip(t2, t5))
    assert worst_index(util['body2'], poses) == 1                  # q2 = -160 deg
    assert worst_index(util['body2'][::-1], poses[::-1]) == 0
    assert worst_index([1.0, 3.0, 3.0 * (1 - 1e-12), 2.0]) == 1
    assert worst_index([1.0, 3.0 * (1 - 1e-12), 3.0, 2.0]) == 1
    assert worst_index([1.0, 3.0, 3.0 * (1 - 1e-12)], [(0,), (2,), (1,)]) == 2
    assert worst_index([1.0, 3.0 * (1 - 10 * TIE_RTOL), 3.0]) == 2     # not a tie: the max
