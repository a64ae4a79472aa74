"""
/parabot/solve_ik across processes: ik_node in its own process, this process the client.

Expected values come from the request itself (fk of the answer must give back the requested
pose), from the loop-closure relations theta3 = pi/2 - t2 + t5, theta6 = t2 - t5,
theta7 = pi - t2 + t5 (hand derivation, preamble), and from hand geometry for the failures
(reach d2 + L = 0.8 m, cos psi = (d2^2 + L^2 - r^2) / (2 d2 L)).
"""

import math
import os

from builtin_interfaces.msg import Duration
import numpy as np
from parabot_control.client_util import call
from parabot_control.conversions import pose_stamped, pose_to_matrix
from parabot_control.processes import config_dir, NodeProcess
from parabot_interfaces.srv import SolveIK
from parabot_model import load_robot
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

R = SolveIK.Response
ALL = [f'joint{i}' for i in range(1, 8)]
MOTORS = ('joint1', 'joint2', 'joint5', 'joint4')


@pytest.fixture(scope='module')
def robot():
    return load_robot()


@pytest.fixture(scope='module')
def ik(tmp_path_factory):
    """(call(request) -> response, the ik_node process, its log path)."""
    log = tmp_path_factory.mktemp('ik') / 'ik_node.log'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    proc = NodeProcess('ik_node', config_dir() / 'ik_node.yaml', log_path=log)
    node = rclpy.create_node('ik_service_test_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = node.create_client(SolveIK, '/parabot/solve_ik')

    def solve(request, timeout_s=5.0):
        return call(executor, client, request, timeout_s)

    first = solve(request_for(np.eye(4), position_only=True), 30.0)
    assert first is not None, f'ik_node did not answer within 30 s: {log.read_text()}'
    try:
        yield solve, proc, log
    finally:
        proc.stop()
        node.destroy_node()
        context.try_shutdown()


def request_for(T, frame='base_link', seed=None, position_only=False, timeout=(0, 0)):
    req = SolveIK.Request()
    req.pose_stamped = pose_stamped(np.asarray(T), None, frame)
    if seed is not None:
        req.seed = JointState(name=list(MOTORS), position=[float(v) for v in seed])
    req.position_only = position_only
    req.timeout = Duration(sec=timeout[0], nanosec=timeout[1])
    return req


def translation(x, y, z):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def motor_angles(js):
    assert list(js.name) == ALL
    th = dict(zip(js.name, js.position))
    return np.array([th[j] for j in MOTORS]), th


def random_in_limit_configurations(robot, n, rng):
    """
    Draw n random configurations inside the joint limits, off the base axis.

    Uniform in the joint-limit box, kept when the parallelogram angle is in range and the
    wrist is at least 1 mm off the base axis (theta1 = atan2(py, px) loses digits like
    eps / rho there).
    """
    lim = robot.description.limits
    lo = np.array([lim[j].lower for j in MOTORS])
    hi = np.array([lim[j].upper for j in MOTORS])
    pmin, pmax = robot.description.parallelogram_range
    out = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        rho = math.hypot(*robot.fk(q)[:2, 3])
        if pmin < q[1] - q[2] < pmax and rho > 1e-3:
            out.append(q)
    return out


def test_round_trip_fk_solve_fk(ik, robot):
    solve, proc, log = ik
    rng = np.random.default_rng(5)
    for q in random_in_limit_configurations(robot, 60, rng):
        T_request = pose_to_matrix(pose_stamped(robot.fk(q)).pose)
        for seed in (None, q):
            resp = solve(request_for(T_request, seed=seed))
            assert resp is not None, log.read_text()
            assert resp.success, (q, resp.message)
            assert resp.error_code == R.SUCCESS and resp.message == ''
            assert len(resp.solutions) >= 1
            assert list(resp.solution.name) == ALL
            assert list(resp.solution.position) == list(resp.solutions[0].position)
            for js in resp.solutions:
                qs, th = motor_angles(js)
                np.testing.assert_allclose(robot.fk(qs), T_request, atol=1e-9, rtol=0)
                # passive joints from the parallelogram closure
                assert th['joint6'] == pytest.approx(qs[1] - qs[2], abs=1e-12)
                assert th['joint3'] == pytest.approx(math.pi / 2 - qs[1] + qs[2], abs=1e-12)
                assert th['joint7'] == pytest.approx(math.pi - qs[1] + qs[2], abs=1e-12)
            assert resp.position_error < 1e-9 and resp.orientation_error < 1e-9
            if seed is not None:   # the configuration we came from is the nearest branch
                np.testing.assert_allclose(motor_angles(resp.solution)[0], q, atol=1e-9)
            assert 0.0 < resp.singularity_measure < 1.0
    assert proc.running()


def test_position_only_ignores_an_unset_orientation(ik, robot):
    solve, _, _ = ik
    req = request_for(translation(0.5, 0.2, 0.3), position_only=True)
    req.pose_stamped.pose.orientation.w = 0.0     # all-zero quaternion: unset
    req.pose_stamped.header.stamp.sec, req.pose_stamped.header.stamp.nanosec = 42, 7
    resp = solve(req)
    assert resp.success, resp.message
    # the solutions carry the stamp of the requested pose
    assert (resp.solution.header.stamp.sec, resp.solution.header.stamp.nanosec) == (42, 7)
    qs, _ = motor_angles(resp.solution)
    np.testing.assert_allclose(robot.fk(qs)[:3, 3], [0.5, 0.2, 0.3], atol=1e-9)
    assert math.isnan(resp.orientation_error)


@pytest.mark.parametrize('case, field, code', [
    ('nan_position', 'pose_stamped.pose.position.x', R.INVALID_REQUEST),
    ('inf_orientation', 'pose_stamped.pose.orientation.w', R.INVALID_REQUEST),
    ('non_unit_quaternion', 'pose_stamped.pose.orientation', R.INVALID_REQUEST),
    ('zero_quaternion', 'pose_stamped.pose.orientation', R.INVALID_REQUEST),
    ('empty_frame', 'pose_stamped.header.frame_id', R.INVALID_REQUEST),
    ('other_frame', "pose_stamped.header.frame_id: 'world'", R.FRAME_TRANSFORM_FAILURE),
    ('seed_unknown_joint', "seed.name[1]: unknown joint 'joint9'", R.INVALID_REQUEST),
    ('seed_duplicate', "seed.name[2]: duplicate joint 'joint1'", R.INVALID_REQUEST),
    ('seed_length_mismatch', 'seed: name has 4 entries but position has 3',
     R.INVALID_REQUEST),
    ('seed_nan', 'seed.position[0] (joint1): not finite', R.INVALID_REQUEST),
    # issue 16: this seed made the solver loop for ever (the node stopped answering)
    ('seed_huge', 'seed[3] (joint4): 1.19e+182 outside [-1e+06, 1e+06] rad', R.INVALID_REQUEST),
    ('negative_timeout', 'timeout: negative', R.INVALID_REQUEST),
    ('nanosec_overflow', 'timeout.nanosec: 1500000000', R.INVALID_REQUEST),
])
def test_bad_request_is_answered_naming_the_field(ik, robot, case, field, code):
    solve, proc, log = ik
    req = request_for(robot.fk(robot.home))
    o = req.pose_stamped.pose.orientation
    if case == 'nan_position':
        req.pose_stamped.pose.position.x = math.nan
    elif case == 'inf_orientation':
        o.w = math.inf
    elif case == 'non_unit_quaternion':
        o.x, o.y, o.z, o.w = 2 * o.x, 2 * o.y, 2 * o.z, 2 * o.w
    elif case == 'zero_quaternion':
        o.x = o.y = o.z = o.w = 0.0
    elif case == 'empty_frame':
        req.pose_stamped.header.frame_id = ''
    elif case == 'other_frame':
        req.pose_stamped.header.frame_id = 'world'
    elif case == 'seed_unknown_joint':
        req.seed = JointState(name=['joint1', 'joint9'], position=[0.0, 0.0])
    elif case == 'seed_duplicate':
        req.seed = JointState(name=['joint1', 'joint2', 'joint1'], position=[0.0, -1.5, 0.1])
    elif case == 'seed_length_mismatch':
        req.seed = JointState(name=list(MOTORS), position=[0.0, -1.5, -3.1])
    elif case == 'seed_nan':
        req.seed = JointState(name=['joint1'], position=[math.nan])
    elif case == 'seed_huge':
        req = request_for(translation(0.5, 0.0, 0.3), position_only=True)
        req.seed = JointState(name=list(MOTORS), position=[0.0, -1.5708, -3.1416, 1.19e182])
    elif case == 'negative_timeout':
        req.timeout = Duration(sec=-1, nanosec=500_000_000)
    elif case == 'nanosec_overflow':
        req.timeout = Duration(sec=0, nanosec=1_500_000_000)
    resp = solve(req)
    assert resp is not None, log.read_text()
    assert not resp.success
    assert resp.error_code == code
    assert field in resp.message, resp.message
    assert len(resp.solutions) == 0 and len(resp.solution.name) == 0
    assert proc.running()


def test_unreachable_requests_get_the_model_reason(ik, robot):
    solve, proc, _ = ik
    # 2 m away: beyond the reach d2 + L = 0.8 m
    resp = solve(request_for(translation(2.0, 0.0, 0.0), position_only=True))
    assert (resp.success, resp.error_code) == (False, R.OUT_OF_REACH)
    assert 'reach' in resp.message
    # (0.4, 0, -0.4): psi = 90 deg; front branch upper arm horizontal (t2 = 0), back branch
    # pointing down (t2 = +90 deg): both outside joint2's [-160, -20] deg
    resp = solve(request_for(translation(0.4, 0.0, -0.4), position_only=True))
    assert (resp.success, resp.error_code) == (False, R.JOINT_LIMITS), resp.message
    # r = 0.795 m: cos psi = (0.32 - 0.632) / 0.32 -> psi = 167 deg > 160 deg
    resp = solve(request_for(translation(0.1, 0.0, math.sqrt(0.795 ** 2 - 0.01)),
                             position_only=True))
    assert (resp.success, resp.error_code) == (False, R.PARALLELOGRAM_LIMIT), resp.message
    assert 'parallelogram' in resp.message
    # r = d2 + L: arm stretched, the loop is flat (psi = 180 deg)
    resp = solve(request_for(translation(0.4, 0.0, 0.8 * math.cos(math.pi / 6)),
                             position_only=True))
    assert (resp.success, resp.error_code) == (False, R.SINGULAR), resp.message
    # home position with the identity orientation: z_tool up, but at home the roll axis z4
    # points forward (x0); the closest reachable orientation (z_tool = x0) is pi/2 away
    resp = solve(request_for(translation(0.4, 0.0, 0.4)))
    assert (resp.success, resp.error_code) == (False, R.ORIENTATION_UNREACHABLE)
    assert resp.orientation_error == pytest.approx(math.pi / 2, abs=1e-9)
    assert 'orientation' in resp.message
    assert proc.running()


def test_timeout_is_honoured_to_the_nanosecond(ik, robot):
    solve, proc, _ = ik
    T = robot.fk(robot.home)
    # sec = 0 and a few nanoseconds or microseconds: MoveIt would drop the nanoseconds and
    # read "no limit"; here the deadline is 1 ns / 1 us, shorter than any Python solve.
    for nanosec in (1, 1000):
        resp = solve(request_for(T, timeout=(0, nanosec)))
        assert (resp.success, resp.error_code) == (False, R.TIMED_OUT), resp.message
        assert f'requested {nanosec} ns' in resp.message
        assert len(resp.solutions) == 0
    for timeout in ((0, 500_000_000), (5, 0), (0, 0), (1, 1)):
        resp = solve(request_for(T, timeout=timeout))
        assert resp.success and resp.error_code == R.SUCCESS, (timeout, resp.message)
    assert proc.running()


def test_orientation_unreachable_lists_the_closest_branches(ik, robot):
    """
    Check that ORIENTATION_UNREACHABLE still answers the closest configurations (issue 15).

    Home position, identity orientation: z_tool up where the roll axis can only point along
    the forearm (x0 at home), pi/2 away (hand geometry). Every listed solution reaches the
    position (fk of the answer) and its tool z axis is pi/2 from the requested one.
    """
    solve, proc, _ = ik
    resp = solve(request_for(translation(0.4, 0.0, 0.4)))
    assert (resp.success, resp.error_code) == (False, R.ORIENTATION_UNREACHABLE)
    assert len(resp.solutions) >= 1 and list(resp.solution.name) == ALL
    assert list(resp.solutions[0].position) == list(resp.solution.position)
    for js in resp.solutions:
        q, _ = motor_angles(js)
        T = robot.fk(q)
        np.testing.assert_allclose(T[:3, 3], [0.4, 0.0, 0.4], atol=1e-9)
        assert math.acos(np.clip(T[2, 2], -1.0, 1.0)) == pytest.approx(math.pi / 2, abs=1e-9)
    assert proc.running()


def test_library_and_service_agree_on_the_same_pose(ik, robot):
    """
    Check that robot.ik's default and the service give the same answer for the same poses.

    Reachable poses (fk of configurations in the limits), the same tilted 0.3 rad about x4
    (unreachable) and 1e-6 rad (within the 1e-5 tolerance of both): same success, reason and
    best solution.
    """
    solve, _, _ = ik
    code = {'': R.SUCCESS, 'orientation_unreachable': R.ORIENTATION_UNREACHABLE}
    rng = np.random.default_rng(1515)
    for q in random_in_limit_configurations(robot, 6, rng):
        T0 = robot.fk(q)
        for tilt in (0.0, 1e-6, 0.3):
            c, s = math.cos(tilt), math.sin(tilt)
            T = T0.copy()
            T[:3, :3] = T0[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
            lib = robot.ik(T, seed=robot.home)
            resp = solve(request_for(T))
            assert resp.success == lib.success and resp.error_code == code[lib.reason], (
                tilt, resp.message, lib.message)
            assert lib.success == (tilt < 1e-5)
            best, _ = motor_angles(resp.solution)
            np.testing.assert_allclose(best, lib.solutions[0], atol=1e-9)
            assert resp.message == lib.message


def test_out_of_reach_message_states_the_workspace(ik, robot):
    solve, _, _ = ik
    resp = solve(request_for(translation(2.0, 0.0, 0.0), position_only=True))
    assert resp.error_code == R.OUT_OF_REACH
    # README: reach 0.139-0.788 m from the shoulder (the model's limits); 0.8 m stretched
    assert 'distance 2 m' in resp.message and '[0.139, 0.788] m' in resp.message, resp.message
