"""
SolveIK and ComputeFK under abuse: a real ik_node process, >= 5000 fuzzed requests.

Every request has a timeout (a request unanswered within REQUEST_TIMEOUT_S is a hang: the
node is stopped by its PID and restarted, the hang recorded); every answer is judged by an
independent model:

* a success is checked against the committed URDF (parsed by yourdfpy, the chain product
  written here: origin, then a rotation about the joint axis, joint by joint), the
  loop-closure relations derived by hand (theta3 = pi/2 - t2 + t5, theta6 = t2 - t5,
  theta7 = pi - t2 + t5) and the limits of the config (motor windows, parallelogram range):
  never the closed form under test;
* a failure must be success=false with a message naming the field at fault (for inputs whose
  fault is known: the field itself, e.g. ``pose_stamped.pose.orientation``), and a pose made
  from an in-limit configuration may only fail for a bad seed (naming the seed);
* between fuzzed requests, a good request must be answered, correctly, within 1 s.

The issue-16 reproductions (seed joint4 = 1.19e182 position_only; 1e14 / 1e15 seeds that came
back outside the limits; 1e238 giving JOINT_LIMITS for a reachable pose) are tests of their
own, as is a storm of concurrent clients (every request answered, none dropped silently).
"""

import math
import os
from pathlib import Path
import time

from builtin_interfaces.msg import Duration
import numpy as np
from parabot_control.client_util import call, spin_until
from parabot_control.conversions import pose_stamped
from parabot_control.ik_node import request_queue_qos
from parabot_control.processes import config_dir, NodeProcess
from parabot_interfaces.srv import ComputeFK, SolveIK
from parabot_model import load_robot
from parabot_model.description import MOTOR_JOINTS
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
import yourdfpy

REPO = Path(__file__).resolve().parents[1]
URDF_PATH = REPO / 'ros_ws' / 'src' / 'parabot_model' / 'urdf' / 'parabot.urdf'
R = SolveIK.Response
ALL = [f'joint{i}' for i in range(1, 8)]
N_SOLVE, N_FK = 4000, 1000        # fuzzed requests (plus the probes between them)
BATCH = 20                        # requests in flight at once
PROBE_EVERY = 100                 # a good request after every 100 fuzzed ones
PROBE_LIMIT_S = 1.0               # ... answered within 1 s (issue 16's acceptance)
REQUEST_TIMEOUT_S = 5.0           # an answer later than this is a hang (the solve is < 1 ms)
MAX_RESTARTS = 5                  # restarts (after hangs or crashes) before a run gives up
ORIENTATION_TOLERANCE_RAD = 1e-5  # config/ik_node.yaml's orientation_tolerance_rad
POSITION_TOL_M = 1e-7             # position residual of a success against the URDF chain
MAX_ANGLE_RAD = 1e6               # issue 16's bound: a larger angle is refused, field named
HUGE = [1e7, 3.3e9, 1e14, 1e15, 5.6e16, 1e17, 1.19e182, 1e238, 1.7976931348623157e308]
BAD_NAMES = ['joint0', 'joint8', 'JOINT1', '', 'joint1 ', 'base_link', 'j\u00f6int2', 'x' * 300]
BAD_FRAMES = ['world', 'tool0', 'BASE_LINK', 'base_link ', '/base_link', 'base_link2',
              'b\u00e4se', 'map' * 100]


# ------------------------------------------------------------------ independent model
class UrdfChain:
    """
    Forward kinematics of tool0 from the URDF's joint origins and axes.

    tool0 in base_link from the URDF's joint origins and axes (yourdfpy parses the file;
    the product is written here, so no scene-graph rounding enters).
    """

    def __init__(self, path):
        urdf = yourdfpy.URDF.load(str(path), load_meshes=False)
        by_child = {j.child: j for j in urdf.joint_map.values()}
        chain, link = [], 'tool0'
        while link != urdf.base_link:
            joint = by_child[link]
            chain.append(joint)
            link = joint.parent
        self.chain = list(reversed(chain))       # base_link ... tool0

    def tool(self, theta):
        """theta: {joint name: angle} for the revolute joints of the chain."""
        T = np.eye(4)
        for joint in self.chain:
            T = T @ joint.origin
            if joint.type == 'revolute':
                T = T @ _rotation(np.asarray(joint.axis, dtype=float), theta[joint.name])
        return T


def _rotation(axis, angle):
    """Rodrigues: the 4x4 rotation by `angle` about the unit `axis`."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K
    return T


def quaternion_matrix(x, y, z, w):
    """Rotation of a unit quaternion (textbook formula, independent of conversions.py)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def angle_between(Ra, Rb):
    """
    Return the rotation angle of Ra^T Rb, precise near 0.

    Rotation angle of Ra^T Rb: atan2(sin, cos), precise near 0 (acos loses half the
    digits there: 2e-8 rad for an exact match).
    """
    E = Ra.T @ Rb
    s = 0.5 * math.sqrt((E[2, 1] - E[1, 2]) ** 2 + (E[0, 2] - E[2, 0]) ** 2
                        + (E[1, 0] - E[0, 1]) ** 2)
    return math.atan2(s, 0.5 * (np.trace(E) - 1.0))


class Judge:
    """Checks an answer with the URDF chain, the hand closure relations and the limits."""

    def __init__(self, robot):
        self.urdf = UrdfChain(URDF_PATH)
        lim = robot.description.limits
        self.lo = {j: lim[j].lower for j in MOTOR_JOINTS}
        self.hi = {j: lim[j].upper for j in MOTOR_JOINTS}
        self.psi_lo, self.psi_hi = robot.description.parallelogram_range

    def closure_error(self, th) -> str:
        t2, t5 = th['joint2'], th['joint5']
        expected = {'joint3': math.pi / 2 - t2 + t5, 'joint6': t2 - t5,
                    'joint7': math.pi - t2 + t5}
        for joint, value in expected.items():
            if abs(th[joint] - value) > 1e-9 * max(1.0, abs(t2), abs(t5)):
                return f'{joint} = {th[joint]!r}, the loop closure gives {value!r}'
        return ''

    def limit_error(self, th, tol=1e-9) -> str:
        for j in MOTOR_JOINTS:
            if not self.lo[j] - tol <= th[j] <= self.hi[j] + tol:
                return f'{j} = {th[j]!r} outside its limits [{self.lo[j]}, {self.hi[j]}]'
        psi = th['joint2'] - th['joint5']
        if not self.psi_lo - tol <= psi <= self.psi_hi + tol:
            return f'parallelogram angle {psi!r} outside [{self.psi_lo}, {self.psi_hi}]'
        return ''

    def solve_ik(self, req, js, closest=None, first=False) -> str:
        """
        Check a SolveIK solution.

        '' if the JointState `js` is a correct SolveIK solution of `req`, else what is wrong.
        closest: for a configuration listed with ORIENTATION_UNREACHABLE, the residual (rad)
        the service reported: the position must be reached and the orientation beyond the
        tolerance, at least that far (exactly that far for the `first` one).
        """
        if list(js.name) != ALL or len(js.position) != 7:
            return f'solution names {list(js.name)} / {len(js.position)} positions'
        th = dict(zip(js.name, js.position))
        if not all(math.isfinite(v) for v in th.values()):
            return f'non-finite solution {th}'
        wrong = self.closure_error(th) or self.limit_error(th)
        if wrong:
            return wrong
        T = self.urdf.tool(th)
        p = req.pose_stamped.pose.position
        dp = float(np.linalg.norm(T[:3, 3] - [p.x, p.y, p.z]))
        if dp > POSITION_TOL_M:
            return f'tool position {T[:3, 3]} is {dp:.3g} m from the request'
        if not req.position_only:
            o = req.pose_stamped.pose.orientation
            n = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
            err = angle_between(T[:3, :3], quaternion_matrix(o.x / n, o.y / n, o.z / n,
                                                             o.w / n))
            if closest is not None:
                if err <= ORIENTATION_TOLERANCE_RAD or err < closest - 1e-6 \
                        or (first and abs(err - closest) > 1e-6):
                    return (f'closest configuration: tool orientation {err:.9g} rad from the '
                            f'request, the service said {closest:.9g} rad')
            elif err > ORIENTATION_TOLERANCE_RAD + 1e-9:
                return f'tool orientation {err:.3g} rad from the request'
        return ''

    def compute_fk(self, q, resp) -> str:
        """'' if a ComputeFK success is right for the motor angles q (dict)."""
        t2, t5 = q['joint2'], q['joint5']
        th = dict(q, joint3=math.pi / 2 - t2 + t5, joint6=t2 - t5)
        T = self.urdf.tool(th)
        p, o = resp.pose_stamped.pose.position, resp.pose_stamped.pose.orientation
        if resp.pose_stamped.header.frame_id != 'base_link':
            return f'frame {resp.pose_stamped.header.frame_id!r}'
        dp = float(np.linalg.norm(T[:3, 3] - [p.x, p.y, p.z]))
        scale = max(1.0, *(abs(v) for v in q.values()))   # rounding of sin/cos arguments
        tol = 1e-12 + 1e-14 * scale
        if not dp <= tol:
            return f'pose position {[p.x, p.y, p.z]} is {dp:.3g} m from the URDF {T[:3, 3]}'
        n = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
        if not abs(n - 1.0) < 1e-9:
            return f'pose quaternion norm {n!r}'
        err = angle_between(T[:3, :3], quaternion_matrix(o.x, o.y, o.z, o.w))
        if not err <= tol:
            return f'pose orientation {err:.3g} rad from the URDF'
        js = resp.joint_state
        if list(js.name) != ALL:
            return f'joint_state names {list(js.name)}'
        got = dict(zip(js.name, js.position))
        for j in MOTOR_JOINTS:
            if got[j] != q[j]:
                return f'joint_state {j} = {got[j]!r}, requested {q[j]!r}'
        return self.closure_error(got)


# ------------------------------------------------------------------ the node under test
class IkServer:
    """ik_node in its own process and a client node; `restart()` after a hang or a crash."""

    def __init__(self, log_dir):
        self.log_dir = log_dir
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('ik_fuzz_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        # BATCH requests in flight: the client's response queue must hold them all (rclpy's
        # default depth 10 drops responses, and their requests look hung)
        qos = request_queue_qos(1000)
        self.ik = self.node.create_client(SolveIK, '/parabot/solve_ik', qos_profile=qos)
        self.fk = self.node.create_client(ComputeFK, '/parabot/compute_fk', qos_profile=qos)
        self.starts = 0
        self.proc = None
        self.start()

    @property
    def log(self) -> Path:
        return self.log_dir / f'ik_node_{self.starts}.log'

    def start(self):
        self.starts += 1
        self.proc = NodeProcess('ik_node', config_dir() / 'ik_node.yaml', log_path=self.log)
        first = self.solve(good_request(), 30.0)
        assert first is not None and first.success, (
            f'ik_node did not answer a good request within 30 s: {self.log.read_text()}')
        fk = ComputeFK.Request(robot_state=JointState(name=list(MOTOR_JOINTS),
                                                      position=[0.0, -1.5, -3.1, 0.0]))
        assert self.compute(fk, 30.0) is not None, self.log.read_text()

    def restart(self):
        self.proc.stop(timeout_s=2.0)     # a hung solve may ignore SIGINT: escalate soon
        self.start()

    def solve(self, req, timeout_s=REQUEST_TIMEOUT_S):
        return call(self.executor, self.ik, req, timeout_s)

    def compute(self, req, timeout_s=REQUEST_TIMEOUT_S):
        return call(self.executor, self.fk, req, timeout_s)

    def close(self):
        self.proc.stop()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture(scope='module')
def robot():
    return load_robot()


@pytest.fixture(scope='module')
def judge(robot):
    return Judge(robot)


@pytest.fixture(scope='module')
def server(tmp_path_factory):
    s = IkServer(tmp_path_factory.mktemp('ik_fuzz'))
    try:
        yield s
    finally:
        s.close()


# ------------------------------------------------------------------ requests
def good_request():
    """Home position (0.4, 0, 0.4) m, position only: reachable by hand geometry."""
    req = SolveIK.Request(position_only=True)
    req.pose_stamped.header.frame_id = 'base_link'
    req.pose_stamped.pose.position.x, req.pose_stamped.pose.position.z = 0.4, 0.4
    return req


def in_limit_configuration(robot, rng):
    """
    Draw a random configuration inside the limits, off the base axis.

    Uniform in the limit box, parallelogram angle 1 mrad inside its range, wrist >= 1 mm
    off the base axis (where theta1 is defined).
    """
    lim = robot.description.limits
    lo = np.array([lim[j].lower for j in MOTOR_JOINTS])
    hi = np.array([lim[j].upper for j in MOTOR_JOINTS])
    pmin, pmax = robot.description.parallelogram_range
    while True:
        q = rng.uniform(lo, hi)
        if pmin + 1e-3 < q[1] - q[2] < pmax - 1e-3 and \
                math.hypot(*robot.fk(q)[:2, 3]) > 1e-3:
            return q


def solve_request(T, seed=None, position_only=False, frame='base_link', seed_names=None):
    req = SolveIK.Request(position_only=position_only)
    req.pose_stamped = pose_stamped(np.asarray(T), None, frame)
    if seed is not None:
        req.seed = JointState(name=list(seed_names or MOTOR_JOINTS),
                              position=[float(v) for v in seed])
    return req


def random_unit_quaternion(rng):
    v = rng.normal(size=4)
    return v / np.linalg.norm(v)


class Case:
    """
    A fuzzed request with what a correct answer must satisfy.

    kind: 'reachable' (a pose of an in-limit configuration: success, or a failure naming the
    seed if `seed_may_fail`), 'any' (success checked, or a failure with a message), 'refuse'
    (failure naming `field`).
    """

    def __init__(self, label, req, kind, field='', code=None, seed_may_fail=False):
        self.label, self.req, self.kind, self.field = label, req, kind, field
        self.code, self.seed_may_fail = code, seed_may_fail


def solve_cases(robot, rng, n):
    home_T = robot.fk(robot.home)
    cases = []
    for k in range(n):
        kind = k % 12
        q = in_limit_configuration(robot, rng)
        T = robot.fk(q)
        po = bool(rng.integers(2))
        if kind in (0, 1):                       # reachable, seed in the box or none
            seed = in_limit_configuration(robot, rng) if kind else None
            cases.append(Case('reachable', solve_request(T, seed, po), 'reachable'))
        elif kind == 2:                          # random pose: mostly unreachable
            Tr = np.eye(4)
            Tr[:3, 3] = rng.uniform(-1.0, 1.0, 3)
            x, y, z, w = random_unit_quaternion(rng)
            Tr[:3, :3] = quaternion_matrix(x, y, z, w)
            cases.append(Case('random pose', solve_request(Tr, None, po), 'any'))
        elif kind == 3:                          # huge finite position components
            req = solve_request(home_T, None, po)
            p = req.pose_stamped.pose.position
            axis = ['x', 'y', 'z'][int(rng.integers(3))]
            setattr(p, axis, float(rng.choice(HUGE)) * float(rng.choice([-1, 1])))
            cases.append(Case(f'huge position.{axis}', req, 'any'))
        elif kind == 4:                          # NaN / inf position
            req = solve_request(T, None, po)
            axis = ['x', 'y', 'z'][int(rng.integers(3))]
            setattr(req.pose_stamped.pose.position, axis,
                    float(rng.choice([math.nan, math.inf, -math.inf])))
            cases.append(Case(f'non-finite position.{axis}', req, 'refuse',
                              f'pose_stamped.pose.position.{axis}', R.INVALID_REQUEST))
        elif kind == 5:                          # bad quaternions
            req = solve_request(T)
            o = req.pose_stamped.pose.orientation
            how = int(rng.integers(4))
            if how == 0:
                o.x = o.y = o.z = o.w = 0.0
                field, label = 'pose_stamped.pose.orientation', 'zero quaternion'
            elif how == 1:
                s = float(rng.choice([1.0 + 1e-5, 1.5, 1e3, 1e150, 1e300, 1e-3, 0.5]))
                o.x, o.y, o.z, o.w = s * o.x, s * o.y, s * o.z, s * o.w
                field, label = 'pose_stamped.pose.orientation', f'quaternion x{s:g}'
            else:
                c = ['x', 'y', 'z', 'w'][int(rng.integers(4))]
                setattr(o, c, float(rng.choice([math.nan, math.inf, -math.inf])))
                field = label = f'pose_stamped.pose.orientation.{c}'
            cases.append(Case(label, req, 'refuse', field, R.INVALID_REQUEST))
        elif kind == 6:                          # frames
            frame = str(rng.choice(BAD_FRAMES + ['']))
            req = solve_request(T, None, po, frame=frame)
            code = R.FRAME_TRANSFORM_FAILURE if frame else R.INVALID_REQUEST
            cases.append(Case(f'frame {frame[:20]!r}', req, 'refuse',
                              'pose_stamped.header.frame_id', code))
        elif kind == 7:                          # non-finite seed
            seed = list(in_limit_configuration(robot, rng))
            i = int(rng.integers(4))
            seed[i] = float(rng.choice([math.nan, math.inf, -math.inf]))
            cases.append(Case(f'non-finite seed {MOTOR_JOINTS[i]}', solve_request(T, seed, po),
                              'refuse', f'seed.position[{i}]', R.INVALID_REQUEST))
        elif kind == 8:                          # huge finite seed, reachable pose
            seed = list(in_limit_configuration(robot, rng))
            i = int(rng.integers(4))
            seed[i] = float(rng.choice(HUGE)) * float(rng.choice([-1, 1]))
            cases.append(Case(f'huge seed {MOTOR_JOINTS[i]} = {seed[i]:g}',
                              solve_request(T, seed, po), 'reachable', seed_may_fail=True))
        elif kind == 9:                          # unknown / duplicate joint names in the seed
            names = list(MOTOR_JOINTS)
            i = int(rng.integers(4))
            if rng.integers(3):
                names[i] = str(rng.choice(BAD_NAMES))
                field = f'seed.name[{i}]'
            else:
                names[i] = names[(i + 1) % 4]
                field = f'seed.name[{max(i, (i + 1) % 4)}]'
            cases.append(Case(f'seed names {names}', solve_request(T, q, po, seed_names=names),
                              'refuse', field, R.INVALID_REQUEST))
        elif kind == 10:                         # seed names and positions of unequal length
            req = solve_request(T, q, po)
            req.seed.position = list(req.seed.position)[:int(rng.integers(4))]
            cases.append(Case('seed length mismatch', req, 'refuse', 'seed',
                              R.INVALID_REQUEST))
        else:                                    # bad timeouts
            req = solve_request(T, None, po)
            if rng.integers(2):
                req.timeout = Duration(sec=-int(rng.integers(1, 2 ** 31)), nanosec=0)
                field = 'timeout'
            else:
                req.timeout = Duration(sec=0, nanosec=int(rng.integers(10 ** 9, 2 ** 32)))
                field = 'timeout.nanosec'
            cases.append(Case(f'bad {field}', req, 'refuse', field, R.INVALID_REQUEST))
    return cases


def fk_cases(robot, rng, n):
    """(label, request, q dict or None, field expected in a refusal or '')."""
    cases = []
    for k in range(n):
        kind = k % 5
        q = dict(zip(MOTOR_JOINTS, in_limit_configuration(robot, rng).tolist()))
        field = ''
        if kind == 1:                    # outside the limits, moderately (|q| < 10 rad)
            q = dict(zip(MOTOR_JOINTS, rng.uniform(-10.0, 10.0, 4).tolist()))
        elif kind == 2:                  # huge finite
            j = str(rng.choice(MOTOR_JOINTS))
            q[j] = float(rng.choice(HUGE)) * float(rng.choice([-1, 1]))
        elif kind == 3:                  # non-finite
            i = int(rng.integers(4))
            q[MOTOR_JOINTS[i]] = float(rng.choice([math.nan, math.inf, -math.inf]))
            field = f'robot_state.position[{i}]'
        pairs = list(q.items())
        if kind == 4:                    # unknown name or a missing motor joint
            i = int(rng.integers(4))
            if rng.integers(2):
                pairs[i] = (str(rng.choice(BAD_NAMES)), pairs[i][1])
                field = f'robot_state.name[{i}]'
            else:
                del pairs[i]
                field = 'robot_state.name: missing motor joint'
        elif max(abs(v) for v in q.values()) > MAX_ANGLE_RAD:
            field = 'robot_state'        # issue 16: |q| > 1e6 rad is refused, field named
        req = ComputeFK.Request()
        req.robot_state = JointState(name=[n for n, _ in pairs], position=[v for _, v in pairs])
        cases.append((f'fk {dict(pairs)}', req, None if field else q, field))
    return cases


def judge_solve(judge, case, resp) -> str:
    """'' if the answer is right for the case, else what is wrong."""
    if resp.success:
        if case.kind == 'refuse':
            return f'success for a request that must be refused ({case.field})'
        if resp.error_code != R.SUCCESS or not resp.solutions:
            return f'success with error_code {resp.error_code}, {len(resp.solutions)} solutions'
        for js in resp.solutions:
            wrong = judge.solve_ik(case.req, js)
            if wrong:
                return f'wrong solution: {wrong}'
        return ''
    if resp.error_code == R.ORIENTATION_UNREACHABLE and not case.req.position_only:
        # the closest configurations are listed (issue 15), closest orientation first
        if not resp.message or not resp.solutions:
            return f'ORIENTATION_UNREACHABLE without closest configurations: {resp.message!r}'
        for k, js in enumerate(resp.solutions):
            wrong = judge.solve_ik(case.req, js, closest=resp.orientation_error, first=k == 0)
            if wrong:
                return f'wrong closest configuration {k}: {wrong}'
        return ''
    if resp.error_code == R.SUCCESS or not resp.message or resp.solutions:
        return f'failure with error_code {resp.error_code}, message {resp.message!r}'
    if case.kind == 'refuse':
        if case.field not in resp.message:
            return f'refusal does not name {case.field}: {resp.message!r}'
        if resp.error_code != case.code:
            return f'error_code {resp.error_code}, expected {case.code}: {resp.message!r}'
    elif case.kind == 'reachable':
        if not (case.seed_may_fail and 'seed' in resp.message
                and resp.error_code == R.INVALID_REQUEST):
            return (f'a pose of an in-limit configuration answered {resp.error_code}: '
                    f'{resp.message!r}')
    return ''


def probe(server, judge):
    """Send the good request: answered correctly within PROBE_LIMIT_S; returns its latency."""
    req = good_request()
    t0 = time.monotonic()
    resp = server.solve(req, PROBE_LIMIT_S)
    dt = time.monotonic() - t0
    assert resp is not None, f'the good request got no answer within {PROBE_LIMIT_S} s'
    assert resp.success and not judge.solve_ik(req, resp.solution), resp.message
    return dt


def run(server, judge, requests):
    """
    Send the requests BATCH at a time; return the failures and the worst probe latency.

    Send the requests, (label, client, request, check(resp) -> str), BATCH at a time, each
    with its deadline; returns the failures (hangs, crashes, wrong answers) and the worst
    latency of the good request sent between batches. After a hang or a crash the node is
    restarted and the rest of its batch sent again.
    """
    failures, worst_probe, queue, done, singly, restarts = [], 0.0, list(requests), 0, 0, 0
    while queue:
        size = 1 if singly else BATCH     # after a hang: one at a time, to name the culprit
        singly = max(0, singly - 1)
        batch, queue = queue[:size], queue[size:]
        futures = [client_of(server, c).call_async(req) for _, c, req, _ in batch]
        deadline = time.monotonic() + REQUEST_TIMEOUT_S
        for future in futures:
            spin_until(server.executor, future, max(0.0, deadline - time.monotonic()))
        unanswered = []
        for (label, c, req, check), future in zip(batch, futures):
            if not future.done():
                client_of(server, c).remove_pending_request(future)
                unanswered.append((label, c, req, check))
                continue
            wrong = check(future.result())
            if wrong:
                failures.append(f'wrong answer: {label}: {wrong}')
        if unanswered or not server.proc.running():
            what = 'hang' if server.proc.running() else 'crash'
            if len(batch) == 1:
                failures.append(f'{what}: {batch[0][0]}')
            else:          # which one: they are sent again, one at a time, after the restart
                unanswered = unanswered or batch
                queue, singly = unanswered + queue, len(unanswered)
            server.restart()          # the next request, or test, meets a live node
            restarts += 1
            if restarts >= MAX_RESTARTS:
                failures.append(f'fuzz run stopped after {MAX_RESTARTS} restarts, '
                                f'{len(queue)} requests not sent')
                break
            continue
        done += len(batch)
        if done % PROBE_EVERY < BATCH:
            worst_probe = max(worst_probe, probe(server, judge))
    return failures, worst_probe


def client_of(server, which):
    return server.ik if which == 'ik' else server.fk


def test_fuzz_solve_ik_and_compute_fk(server, judge, robot):
    rng = np.random.default_rng(16)
    requests = []
    for case in solve_cases(robot, rng, N_SOLVE):
        requests.append((case.label, 'ik', case.req,
                         lambda resp, c=case: judge_solve(judge, c, resp)))
    n_solve = len(requests)

    def check_fk(resp, q, field):
        if field:
            if resp.success or field not in resp.message:
                return f'not refused naming {field}: {resp.success} {resp.message!r}'
            return ''
        if not resp.success:   # finite, within the bound: fk is defined
            return f'refused: {resp.message!r}'
        return judge.compute_fk(q, resp)

    for label, req, q, field in fk_cases(robot, rng, N_FK):
        requests.append((label, 'fk', req, lambda resp, q=q, f=field: check_fk(resp, q, f)))
    order = rng.permutation(len(requests))     # SolveIK and ComputeFK interleaved
    requests = [requests[i] for i in order]
    t0 = time.monotonic()
    failures, worst_probe = run(server, judge, requests)
    elapsed = time.monotonic() - t0
    kinds = {k: sum(f.startswith(k) for f in failures) for k in ('hang', 'crash', 'wrong')}
    print(f'\nik fuzz: {n_solve} SolveIK + {len(requests) - n_solve} ComputeFK requests in '
          f'{elapsed:.1f} s, worst probe {worst_probe * 1e3:.1f} ms, {server.starts - 1} '
          f'restarts; hangs {kinds["hang"]}, crashes {kinds["crash"]}, wrong answers '
          f'{kinds["wrong"]}')
    assert len(requests) >= 5000 and n_solve >= 4000
    n_fk = sum(f.startswith('wrong answer: fk ') for f in failures)
    failures.sort(key=lambda f: f.startswith('wrong answer: fk '))    # SolveIK ones first
    assert not failures, (f'{len(failures)} failures ({n_fk} of them ComputeFK):\n'
                          + '\n'.join(failures[:40]))
    assert server.proc.running()


# The issue-16 reproductions: the answer must come, and be right (a success within the
# limits, checked by the URDF chain, or a refusal naming the seed).
@pytest.mark.parametrize('label, position, seed', [
    ('seed joint4 1.19e182', (0.5, 0.0, 0.3), (0.0, -1.5708, -3.1416, 1.19e182)),
    ('seed joint4 1e14', (0.5, 0.0, 0.3), (0.0, -1.5708, -3.1416, 1e14)),
    ('seed joint4 1e15', (0.5, 0.0, 0.3), (0.0, -1.5708, -3.1416, -1e15)),
    ('seed joint4 1e238', (0.5, 0.0, 0.3), (0.0, -1.5708, -3.1416, 1e238)),
])
def test_issue16_huge_seed_reproductions(server, judge, label, position, seed):
    T = np.eye(4)
    T[:3, 3] = position
    plain = solve_request(T, position_only=True)     # reachable: without the seed, solved
    resp = server.solve(plain)
    assert resp is not None and resp.success and not judge.solve_ik(plain, resp.solution)
    case = Case(label, solve_request(T, seed, position_only=True), 'reachable',
                seed_may_fail=True)
    failures, _ = run(server, judge, [(label, 'ik', case.req,
                                       lambda resp: judge_solve(judge, case, resp))])
    assert not failures, failures
    probe(server, judge)


def test_storm_of_concurrent_requests_all_answered(server, judge):
    """
    200 clients send one request each at once: every one is answered, correctly.

    ik_node's request queue (request_queue_depth, 1000) drops none (with rclpy's default
    depth 10, 10 clients x 20 requests got 53 answers of 200 here). Each client's response
    queue is deep too: in Fast DDS every client of a service reads every response on the
    service's reply topic and keeps its own, so a default depth-10 client loses its answer
    under a burst of others' (24 of 200 answered here): a client that may meet a storm
    uses a deeper queue, as here.
    """
    n = 200
    qos = request_queue_qos(1000)
    clients = [server.node.create_client(SolveIK, '/parabot/solve_ik', qos_profile=qos)
               for _ in range(n)]
    try:
        deadline = time.monotonic() + 30.0
        while not all(c.service_is_ready() for c in clients):
            assert time.monotonic() < deadline, 'the clients did not discover the service'
            server.executor.spin_once(timeout_sec=0.05)
        t0 = time.monotonic()
        futures = [c.call_async(good_request()) for c in clients]
        for f in futures:
            spin_until(server.executor, f, max(0.0, t0 + 30.0 - time.monotonic()))
        elapsed = time.monotonic() - t0
        answered = [f.result() for f in futures if f.done()]
        print(f'\nik storm: {len(answered)}/{n} answered in {elapsed * 1e3:.0f} ms')
        assert len(answered) == n, f'{n - len(answered)} of {n} requests got no answer'
        assert all(r.success and not judge.solve_ik(good_request(), r.solution)
                   for r in answered)
    finally:
        for c in clients:
            server.node.destroy_client(c)
    probe(server, judge)
