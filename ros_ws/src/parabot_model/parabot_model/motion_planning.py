"""
Collision-free joint-space motion: OMPL planning in the motor joint space, then timing.

The state space is the motor joint box (MOTOR_JOINTS order, the position limits); a state is
valid when it is within limits.within_limits (the parallelogram range psi = joint2 - joint5),
not in collision (collision.CollisionModel.in_collision: enabled self pairs and the planning
scene, padded by ``margin_m``), and the motors can hold the arm there: gravity plus Coulomb
friction within HOLD_FRACTION of the torque bound of the timing (near the ends of the joint2
range the upper arm's weight needs more than the drives give; a path through there cannot
be timed). Motions between states are checked by a
MotionValidator of our own: the conservative advancement of CollisionModel.check_joint_path
(the joint box and the psi range are convex, so a straight motion between two valid states
stays within limits). Planners: RRT-Connect (default) and others of OMPL by name (PLANNERS;
benchmarks/bench_collision.py compares two). A straight motion that is already free is taken
as it is, without planning.

Then OMPL's path simplifier (shortcuts, B-spline smoothing, each step checked by the motion
validator), and the time-optimal parameterisation under the motor torque limits
(``time_optimal.parameterize_path(robot, time_optimal.path_through(waypoints))`` with the
joint velocity, acceleration and jerk limits). The timed path (a spline through the
waypoints) is checked again, continuously through its 1 kHz samples, with the smaller
``check_margin_m``; if the spline cut a corner into an obstacle, or the timing failed (the
spline left the psi range, or passed where the torques do not suffice), the polyline is
subdivided (the spline then hugs it closer) and timed again, at most MAX_DENSIFY times.

Answers are data (:class:`MotionPlanResult`), never exceptions for a bad goal: reasons
START_IN_COLLISION / GOAL_IN_COLLISION (with the pair), PLANNING_FAILED (the time budget ran
out, or the timing failed: with the reason), or the limit reasons of limits.check_limits.
"""

from dataclasses import dataclass
import math
import time
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .collision import CollisionModel, feature_vector, FEATURES
from .description import MOTOR_JOINTS
from .limits import check_limits, REASON_INVALID_INPUT

REASON_OK = ''
REASON_START_IN_COLLISION = 'start_in_collision'
REASON_GOAL_IN_COLLISION = 'goal_in_collision'
REASON_PLANNING_FAILED = 'planning_failed'
PLANNERS = ('rrt_connect', 'rrt', 'bkpiece', 'lbkpiece', 'kpiece', 'prm', 'aorrtc')
DEFAULT_PLANNER = 'rrt_connect'
DEFAULT_TIME_BUDGET_S = 1.0
DEFAULT_MARGIN_M = 0.01        # padding of every distance while planning
DEFAULT_CHECK_MARGIN_M = 0.005  # padding of the final check of the timed plan
MAX_DENSIFY = 3                # subdivisions of the polyline when the timed spline collides
DENSIFY_STEP_RAD = 0.1         # first subdivision: points at most this far apart (then / 2)
MAX_WAYPOINTS = 400
HOLD_FRACTION = 0.97           # static torque of a valid state: <= this x the timing's bound
REASON_STATIC_TORQUE = 'static_torque'
_SEEDED = False


@dataclass(frozen=True)
class MotionPlanResult:
    """A planned, timed, checked motion, or why not."""

    success: bool
    reason: str
    message: str
    waypoints: Optional[np.ndarray] = None   # (W, 4) the collision-free polyline
    plan: Optional[object] = None            # trajectory.SampledPlan (time-optimal)
    pair: Tuple[str, str] = ('', '')         # the colliding pair of a *_IN_COLLISION
    planner: str = ''
    planning_time_s: float = 0.0             # OMPL solve + simplification
    timing_time_s: float = 0.0               # time-optimal parameterisation + final check
    clearance_m: float = math.nan            # smallest distance on the timed plan
    straight: bool = False                   # the straight joint move was free


def _fail(reason, message, **kw):
    return MotionPlanResult(False, reason, message, **kw)


def _allocate(og, name, si):
    makers = {'rrt_connect': og.RRTConnect, 'rrt': og.RRT, 'bkpiece': og.BKPIECE1,
              'lbkpiece': og.LBKPIECE1, 'kpiece': og.KPIECE1, 'prm': og.PRM,
              'aorrtc': og.AORRTC}
    if name not in makers:
        raise ValueError(f'planner: unknown {name!r} (expected one of {", ".join(PLANNERS)})')
    return makers[name](si)


class MotionPlanner:
    """OMPL set up once for a robot and its collision model; the scene can change."""

    def __init__(self, robot, model: CollisionModel, scene=None,
                 planner: str = DEFAULT_PLANNER, margin_m: float = DEFAULT_MARGIN_M,
                 check_margin_m: float = DEFAULT_CHECK_MARGIN_M, seed: Optional[int] = None,
                 torque_margin: Optional[float] = None):
        from ompl import base as ob, geometric as og, util as ou
        self._ob, self._og = ob, og
        global _SEEDED
        if seed is not None and not _SEEDED:
            # OMPL takes one seed per process, before its first random number
            ou.RNG.setSeed(int(seed))
            _SEEDED = True
        ou.setLogLevel(ou.LOG_WARN)
        self.robot = robot
        self.desc = robot.description
        self.model = model
        self.scene = scene
        self.margin_m = float(margin_m)
        self.check_margin_m = float(check_margin_m)
        self.planner_name = planner
        space = ob.RealVectorStateSpace(4)
        bounds = ob.RealVectorBounds(4)
        for i, j in enumerate(MOTOR_JOINTS):
            bounds.setLow(i, self.desc.limits[j].lower)
            bounds.setHigh(i, self.desc.limits[j].upper)
        space.setBounds(bounds)
        self.space = space
        self.ss = og.SimpleSetup(space)
        self.si = self.ss.getSpaceInformation()
        self.ss.setStateValidityChecker(self._valid)
        planner_self = self

        class _Motion(ob.MotionValidator):
            """Conservative advancement between two states (collision.check_joint_path)."""

            def checkMotion(self, s1, s2, *rest):
                return planner_self._motion_free(s1, s2)

        self._motion_validator = _Motion(self.si)
        self.si.setMotionValidator(self._motion_validator)
        self.ss.setPlanner(_allocate(og, planner, self.si))
        self.ss.setup()
        self.checks = 0
        self.motion_checks = 0
        self.holding = HoldingTorque(robot)
        self.torque_margin = torque_margin
        from .time_optimal import torque_limits
        self._hold_nm = (HOLD_FRACTION * torque_limits(robot, torque_margin)
                         - np.asarray(robot.dynamics.Fs, dtype=float)).tolist()

    def set_scene(self, scene) -> None:
        """Plan against another scene (planning_scene.PlanningScene or None)."""
        self.scene = scene

    # --- what OMPL calls -----------------------------------------------------------------
    def _q(self, s):
        return np.array([s[0], s[1], s[2], s[3]])

    def _valid(self, s):
        self.checks += 1
        q = self._q(s)
        pmin, pmax = self.desc.parallelogram_range
        psi = q[1] - q[2]
        if not pmin <= psi <= pmax:
            return False
        if self.model.in_collision(q, self.scene, self.margin_m):
            return False
        return self._holds(q)

    def _holds(self, q):
        return self.holding.holds(q, self._hold_nm)

    def _motion_free(self, s1, s2):
        self.motion_checks += 1
        q1, q2 = self._q(s1), self._q(s2)
        if not self._valid(s2):
            return False
        if not self.model.check_joint_path(np.stack([q1, q2]), self.scene, self.margin_m).ok:
            return False
        # holding torque inside the motion: at three points (the whole polyline is checked
        # densely before timing)
        dq = q2 - q1
        return all(self._holds(q1 + u * dq) for u in (0.25, 0.5, 0.75))

    def holds_along(self, W, step_rad: float = 0.05) -> bool:
        """Return whether the motors hold the arm at points of the polyline W every step_rad."""
        return bool(np.all(np.abs(self.holding(densify(W, step_rad))) <= self._hold_nm))

    # --- queries -----------------------------------------------------------------------------
    def check_state(self, q, which: str):
        """
        Return ('', '', ('', '')) when q may start or end a motion, else (reason, message, pair).

        Limits first (limits.check_limits), then collisions (the pair named).
        """
        reason, message = check_limits(self.desc, q)
        if reason:
            return reason, f'{which}: {message}', ('', '')
        if not self._holds(q):
            g = self.holding(q)
            j = int(np.argmax(np.abs(g) - self._hold_nm))
            return REASON_STATIC_TORQUE, (f'{which}: {MOTOR_JOINTS[j]} needs {g[j]:.3g} N.m '
                                          f'(+ Coulomb friction) to hold the arm there, more '
                                          f'than {HOLD_FRACTION:g} x its bound'), ('', '')
        d, pair = self.model.distance(q, self.scene)
        if d < self.margin_m:
            code = REASON_START_IN_COLLISION if which == 'start' else REASON_GOAL_IN_COLLISION
            kind = 'self-collision' if pair[1] in self.model.names else 'collision'
            return code, (f'{which} in {kind}: {pair[0]} - {pair[1]} at {d:.4g} m (margin '
                          f'{self.margin_m:g} m)'), pair
        return '', '', ('', '')

    def plan_path(self, q_start: ArrayLike, q_goal: ArrayLike,
                  time_budget_s: float = DEFAULT_TIME_BUDGET_S) -> MotionPlanResult:
        """
        Return a collision-free polyline from q_start to q_goal (waypoints), not yet timed.

        The straight motion when it is free; else OMPL within time_budget_s (solve and
        simplification together).
        """
        t0 = time.perf_counter()
        qs = np.asarray(q_start, dtype=float)
        qg = np.asarray(q_goal, dtype=float)
        if qs.shape != (4,) or qg.shape != (4,):
            return _fail(REASON_INVALID_INPUT, f'q_start, q_goal: expected shape (4,) in motor '
                                               f'order {MOTOR_JOINTS}, got {qs.shape}, '
                                               f'{qg.shape}')
        budget = float(time_budget_s)
        if not math.isfinite(budget) or budget <= 0.0:
            return _fail(REASON_INVALID_INPUT, f'time_budget_s: {budget!r} must be finite and '
                                               f'> 0')
        for q, which in ((qs, 'start'), (qg, 'goal')):
            reason, message, pair = self.check_state(q, which)
            if reason:
                return _fail(reason, message, pair=pair, planner=self.planner_name)
        if self.model.check_joint_path(np.stack([qs, qg]), self.scene, self.margin_m).ok \
                and self.holds_along(np.stack([qs, qg])):
            return MotionPlanResult(True, REASON_OK, 'straight joint move is free',
                                    np.stack([qs, qg]), planner=self.planner_name,
                                    planning_time_s=time.perf_counter() - t0, straight=True)
        ss = self.ss
        ss.clear()
        start, goal = self.space.allocState(), self.space.allocState()
        for i in range(4):
            start[i] = float(qs[i])
            goal[i] = float(qg[i])
        ss.setStartAndGoalStates(start, goal)
        status = ss.solve(budget)
        if not ss.haveExactSolutionPath():
            return _fail(REASON_PLANNING_FAILED,
                         f'no collision-free path found within the planning time budget '
                         f'{budget:g} s ({self.planner_name}, status {status})',
                         planner=self.planner_name,
                         planning_time_s=time.perf_counter() - t0)
        left = budget - (time.perf_counter() - t0)
        if left > 0.0:
            ss.simplifySolution(left)
        path = ss.getSolutionPath()
        W = np.array([self._q(path.getState(i)) for i in range(path.getStateCount())])
        W[0], W[-1] = qs, qg
        check = self.model.check_joint_path(W, self.scene, self.margin_m)
        if not check.ok:     # the simplifier checks each change; this is a safety net
            return _fail(REASON_PLANNING_FAILED, f'the simplified path collides: '
                                                 f'{check.message}', planner=self.planner_name,
                         planning_time_s=time.perf_counter() - t0)
        if not self.holds_along(W):
            return _fail(REASON_PLANNING_FAILED, 'the path passes where the motors cannot '
                                                 'hold the arm (static torque)',
                         planner=self.planner_name, planning_time_s=time.perf_counter() - t0)
        return MotionPlanResult(True, REASON_OK, f'{self.planner_name}: {W.shape[0]} waypoints',
                                W, planner=self.planner_name,
                                planning_time_s=time.perf_counter() - t0)

    def plan(self, q_start: ArrayLike, q_goal: ArrayLike,
             time_budget_s: float = DEFAULT_TIME_BUDGET_S, speed_scale: float = 1.0,
             torque_margin: Optional[float] = None) -> MotionPlanResult:
        """
        Plan a collision-free path, time it (time-optimal, torque limits) and check it.

        The MotionPlanResult carries the waypoints, the plan (trajectory.SampledPlan) and the
        smallest clearance on the timed plan (continuous check, check_margin_m).
        """
        res = self.plan_path(q_start, q_goal, time_budget_s)
        if not res.success:
            return res
        t0 = time.perf_counter()
        W = res.waypoints
        last = ''
        torque_margin = self.torque_margin if torque_margin is None else torque_margin
        for attempt in range(MAX_DENSIFY + 1):
            timed = _time_path(self.robot, W, speed_scale, torque_margin)
            check = self.model.check_plan(timed.plan, self.scene, self.check_margin_m) \
                if timed.success else None
            if timed.success and check.ok:
                return MotionPlanResult(
                    True, REASON_OK, f'{res.message}; {timed.plan.duration_s:.3f} s',
                    W, timed.plan, planner=res.planner, planning_time_s=res.planning_time_s,
                    timing_time_s=time.perf_counter() - t0, clearance_m=check.distance_m,
                    straight=res.straight)
            # the spline through the waypoints cut into an obstacle, or left the limits
            # (psi range, torques) between them: hug the polyline closer
            last = f'time parameterisation: {timed.message}' if not timed.success else \
                f'the timed path leaves the free space: {check.message}'
            D = densify(W, DENSIFY_STEP_RAD / 2 ** attempt)
            if D.shape[0] > MAX_WAYPOINTS:
                break
            W = D
        return _fail(REASON_PLANNING_FAILED, last, waypoints=W, planner=res.planner,
                     planning_time_s=res.planning_time_s)


class HoldingTorque:
    """
    Return the motor torques that hold the arm at rest, fast: the gradient of the potential.

    The potential energy is a sum of masses times heights of points fixed on the bodies, so
    it is linear in the features of collision.FEATURES (heights do not depend on joint1):
    V(q) = v . f(q). v is fitted to dynamics.potential_energy on random configurations and
    the gradient checked against robot.motor_torques(q, 0, 0) without friction (ValueError
    beyond 1e-9 N.m); the holding torque is then dV/dq in closed form.
    """

    def __init__(self, robot):
        rng = np.random.default_rng(2024)
        q = rng.uniform(-math.pi, math.pi, size=(64, 4))
        v, *_ = np.linalg.lstsq(feature_vector(q), robot.potential_energy(q), rcond=None)
        self.v = v
        self._v = v.tolist()
        check = rng.uniform(-math.pi, math.pi, size=(32, 4))
        want = robot.motor_torques(check, np.zeros_like(check), np.zeros_like(check),
                                   include_friction=False)
        err = float(np.abs(self(check) - want).max())
        if not err <= 1e-9:
            raise ValueError(f'HoldingTorque: the potential gradient differs from the '
                             f'dynamics by {err:.3g} N.m (features {FEATURES})')

    def holds(self, q, limit_nm) -> bool:
        """Return whether |holding torque| <= limit_nm (4,) at one configuration q (4,)."""
        v = self._v
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        c5, s5 = math.cos(q[2]), math.sin(q[2])
        c4, s4 = math.cos(q[3]), math.sin(q[3])
        t2 = -v[1] * s2 + v[2] * c2
        a, b = c5 * c4, c5 * s4
        c, d = s5 * c4, s5 * s4
        t5 = -v[3] * s5 + v[4] * c5 - v[7] * c - v[8] * d + v[9] * a + v[10] * b
        t4 = -v[5] * s4 + v[6] * c4 - v[7] * b + v[8] * a - v[9] * d + v[10] * c
        return abs(t2) <= limit_nm[1] and abs(t5) <= limit_nm[2] and abs(t4) <= limit_nm[3]

    def __call__(self, q):
        """Return the holding torques (..., 4) in MOTOR_JOINTS order for q (..., 4)."""
        q = np.asarray(q, dtype=float)
        v = self.v.tolist()
        c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
        c5, s5 = np.cos(q[..., 2]), np.sin(q[..., 2])
        c4, s4 = np.cos(q[..., 3]), np.sin(q[..., 3])
        # f = (1, c2, s2, c5, s5, c4, s4, c5c4, c5s4, s5c4, s5s4)
        t2 = -v[1] * s2 + v[2] * c2
        t5 = -v[3] * s5 + v[4] * c5 - v[7] * s5 * c4 - v[8] * s5 * s4 + v[9] * c5 * c4 \
            + v[10] * c5 * s4
        t4 = -v[5] * s4 + v[6] * c4 - v[7] * c5 * s4 + v[8] * c5 * c4 - v[9] * s5 * s4 \
            + v[10] * s5 * c4
        return np.stack([np.zeros_like(t2), t2, t5, t4], axis=-1)


def densify(W: np.ndarray, step_rad: float) -> np.ndarray:
    """Return the polyline W (K, 4) with points inserted no farther apart than step_rad."""
    out = [W[:1]]
    for a, b in zip(W[:-1], W[1:]):
        n = max(1, int(math.ceil(np.max(np.abs(b - a)) / step_rad)))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


def _time_path(robot, W, speed_scale, torque_margin):
    """Time-optimal plan along the polyline W: path_through (C2 spline), parameterize_path."""
    from . import time_optimal
    path = time_optimal.straight_path(W[0], W[-1]) if W.shape[0] == 2 else \
        time_optimal.path_through(W)
    return time_optimal.parameterize_path(robot, path, speed_scale=speed_scale,
                                          torque_margin=torque_margin,
                                          respect_kinematic_limits=True)
