"""
Cartesian paths (issue 12): LIN pairs at 1 kHz, refusals, planning time, blend speeds.

Random LIN moves checked at 1 kHz, refusals against a brute-force scan, planning time of a
0.5 m LIN against the joint-space plan of the same ends, speeds at blended corners.

    .venv/bin/python benchmarks/bench_cartesian.py [--pairs 10000] [--quick] [--seed 12]

1. LIN pairs (cartesian.random_lin_segments: inside the joint windows and the parallelogram
   range by 0.05 rad, 0.05 m from the base axis, static torques <= 80 % of the timing's):
   each planned (CartesianPlanner.plan, limits of config/trajectory_node.yaml) and sampled at
   1 kHz: tool deviation from the segment (fk, point-to-segment distance), orientation error
   at both ends (geodesic angle to the start and goal rotations), joint limits, velocity,
   acceleration, jerk (differences of qdd), motor torques against time_optimal.torque_limits,
   tool speed and acceleration. A failure is any plan refused or any sample beyond a limit
   (velocity and torque: 1e-6 relative; acceleration 1e-3; jerk and tool acceleration: 5 %,
   finite differences of 1 ms samples).
2. Refusals: random segments that leave the workspace, a limit or cross rho = 0; fraction
   against the first failing point of a dense scan (4000 points, the scalar all-branch IK,
   the start's shoulder branch, joint1 jumps = the axis crossed).
3. Planning time of a 0.5 m LIN (p50 / p90 over 50 segments x 5), against the joint-space
   time-optimal plan of the same end configurations (time_optimal.straight_path +
   parameterize_path with the kinematic limits) and the jerk-limited plan_move, same run.
4. A right-angle corner, 0.2 m legs, blend radii 5..50 mm: the tool's slowest speed inside
   the blend sphere against the programmed speed (max_cartesian_speed_m_s x speed_scale).
Not a test: no assertion on time.
"""

import argparse
import math
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import cartesian as ca  # noqa: E402
from parabot_model import load_robot  # noqa: E402
from parabot_model import time_optimal as to  # noqa: E402
from parabot_model import trajectory as tj  # noqa: E402
from parabot_model.geometry import polyline_distance, rotation_angle  # noqa: E402
import yaml  # noqa: E402


def node_limits():
    params = yaml.safe_load((ROOT / 'config' / 'trajectory_node.yaml').read_text())
    p = params['trajectory_node']['ros__parameters']
    return ca.CartesianLimits(p['max_cartesian_speed_m_s'], p['max_cartesian_accel_m_s2'])


def check_pair(robot, planner, limits, q0, T, worst, tau_lim, klim):
    """Plan one LIN and check it at 1 kHz; returns the names of the failed criteria."""
    res = planner.plan(tj.MotionState.at_rest(q0), [ca.Waypoint(T[:3, 3], T[:3, :3])],
                       limits)
    if not res.success:
        return [f'refused: {res.message}']
    plan = res.plan
    t = np.append(np.arange(0.0, plan.duration_s, 1e-3), plan.duration_s)
    q, qd, qdd = plan.sample_arrays(t)
    fails = []
    p = robot.fk(q)[:, :3, 3]
    a = robot.fk(q0)[:3, 3]
    dev = float(polyline_distance(p, [a, T[:3, 3]]).max())
    R0, R1 = robot.fk(q[0])[:3, :3], robot.fk(q[-1])[:3, :3]
    roll = max(float(rotation_angle(R0.T @ robot.fk(q0)[:3, :3])),
               float(rotation_angle(R1.T @ T[:3, :3])))
    dt = np.diff(t)[:, None]
    ratios = {
        'deviation_m': dev,
        'end_orientation_rad': roll,
        'velocity': float(np.max(np.abs(qd) / klim.velocity)),
        'acceleration': float(np.max(np.abs(qdd) / klim.acceleration)),
        'jerk': float(np.max(np.abs(np.diff(qdd, axis=0)) / dt / klim.jerk)),
        'torque': float(np.max(np.abs(robot.motor_torques(q, qd, qdd)) / tau_lim)),
        'tool_speed': float(np.max(np.linalg.norm(np.einsum(
            'nij,nj->ni', robot.jacobian(q)[:, :3], qd), axis=1)) / limits.max_speed_m_s),
        'tool_accel': float(np.max(np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=1))
                            / 1e-6 / limits.max_accel_m_s2),
    }
    bounds = {'deviation_m': ca.DEVIATION_TOL_M, 'end_orientation_rad': 1e-6,
              'velocity': 1 + 1e-6, 'acceleration': 1 + 1e-3, 'jerk': 1.05,
              'torque': 1 + 1e-6, 'tool_speed': 1 + 1e-3, 'tool_accel': 1.05}
    for k, v in ratios.items():
        worst[k] = max(worst.get(k, 0.0), v)
        if v > bounds[k]:
            fails.append(k)
    if not np.all(robot.within_limits(q)):
        fails.append('position limits')
    worst.setdefault('duration_s', []).append(plan.duration_s)
    return fails


def brute_force_fraction(robot, q0, b, n=4000):
    a = robot.fk(q0)[:3, 3]
    g = robot.geometry
    shoulder = 'front' if g.d2 * math.cos(q0[1]) - g.L * math.cos(q0[2]) > 0 else 'back'
    prev = q0[0]
    for i, u in enumerate(np.linspace(0.0, 1.0, n + 1)):
        res = robot.ik(a + u * (b - a), position_only=True)
        br = [x for x in res.branches if x.shoulder == shoulder and x.elbow == 'open']
        if res.reason == 'out_of_reach' or not br or br[0].status:
            return u
        q = np.array(br[0].q[:3] + (q0[3],))
        if not robot.within_limits(q) or abs(math.remainder(q[0] - prev, 2 * math.pi)) > 1.0:
            return u
        prev = q[0]
    return 1.0


def percentiles(xs):
    xs = sorted(xs)
    return statistics.median(xs), xs[int(0.9 * (len(xs) - 1))]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--pairs', type=int, default=10000)
    ap.add_argument('--quick', action='store_true', help='1000 pairs, fewer of the rest')
    ap.add_argument('--seed', type=int, default=12)
    ap.add_argument('--parts', default='1234', help='which parts to run (default: %(default)s)')
    args = ap.parse_args(argv)
    n_pairs = 1000 if args.quick else args.pairs
    robot = load_robot()
    planner = ca.CartesianPlanner(robot)
    limits = node_limits()
    rng = np.random.default_rng(args.seed)
    klim = tj.KinematicLimits.from_description(robot.description)
    tau_lim = to.torque_limits(robot)
    print(f'limits: tool {limits.max_speed_m_s} m/s, {limits.max_accel_m_s2} m/s^2')

    if '1' in args.parts:
        lin_pairs(robot, planner, limits, rng, n_pairs, klim, tau_lim)
    if '2' in args.parts:
        refusals(robot, planner, rng, 20 if args.quick else 100)
    if '3' in args.parts:
        planning_time(robot, planner, limits, rng, 20 if args.quick else 50)
    if '4' in args.parts:
        corners(robot, planner, limits)


def lin_pairs(robot, planner, limits, rng, n_pairs, klim, tau_lim):
    """Part 1: random LIN pairs checked at 1 kHz."""
    t0 = time.perf_counter()
    starts, goals = ca.random_lin_segments(planner, rng, n_pairs)
    worst, failures = {}, []
    for i, (q0, T) in enumerate(zip(starts, goals)):
        f = check_pair(robot, planner, limits, q0, T, worst, tau_lim, klim)
        if f:
            failures.append((i, f))
        if (i + 1) % 500 == 0:
            print(f'  {i + 1}/{n_pairs} LIN pairs, {len(failures)} failures, '
                  f'{time.perf_counter() - t0:.0f} s', flush=True)
    durations = worst.pop('duration_s')
    print(f'1. {n_pairs} random LIN pairs: {len(failures)} failures; worst: '
          + ', '.join(f'{k} {v:.4g}' for k, v in worst.items())
          + f'; moves {min(durations):.2f}..{max(durations):.2f} s')
    for i, f in failures[:10]:
        print(f'   pair {i}: {f}')


def refusals(robot, planner, rng, n_ref):
    """Part 2: fraction of refused segments against a dense brute-force scan."""
    lo = np.array([robot.description.limits[j].lower for j in robot.motor_joints])
    hi = np.array([robot.description.limits[j].upper for j in robot.motor_joints])
    diffs, reasons = [], {}
    while len(diffs) < n_ref:
        q0 = rng.uniform(lo, hi)
        if not robot.within_limits(q0):
            continue
        b = robot.fk(q0)[:3, 3] + rng.uniform(-0.6, 0.6, 3)
        if rng.random() < 0.3:            # aim through the base axis
            a = robot.fk(q0)[:3, 3]
            k = rng.uniform(0.2, 1.5)
            b = np.array([-k * a[0], -k * a[1], b[2]])
        res = planner.joint_path(q0, [ca.Waypoint(b)], position_only=True)
        if res.success or res.reason == ca.REASON_INVALID_INPUT:
            continue
        diffs.append(abs(res.fraction - brute_force_fraction(robot, q0, b)))
        reasons[res.reason] = reasons.get(res.reason, 0) + 1
    print(f'2. {n_ref} refused segments {reasons}: |fraction - scan| max {max(diffs):.2e}, '
          f'median {statistics.median(diffs):.2e} (bound 0.01); over 0.01: '
          f'{sum(d > 0.01 for d in diffs)}')


def planning_time(robot, planner, limits, rng, n_seg):
    """Part 3: planning time of 0.5 m LINs against the joint-space plan of the same ends."""
    segs = []
    while len(segs) < n_seg:
        s, g = ca.random_lin_segments(planner, rng, 1)
        length = np.linalg.norm(g[0, :3, 3] - robot.fk(s[0])[:3, 3])
        if length >= 0.5:
            # cut to 0.5 m along the line (same direction, same goal orientation)
            a = robot.fk(s[0])[:3, 3]
            res = robot.ik(a + 0.5 * (g[0, :3, 3] - a) / length, seed=s[0], position_only=True)
            if res.success:
                q1 = res.q.copy()
                q1[3] = s[0][3] + rng.uniform(-1.0, 1.0)     # and a roll to turn
                segs.append((s[0], robot.fk(q1), q1))
    refused = []
    times = {'cartesian LIN 0.5 m': [], 'joint-space time-optimal': [],
             'joint-space jerk-limited (plan_move)': []}
    for _ in range(5):
        for q0, T, q1 in segs:
            st = tj.MotionState.at_rest(q0)
            c = time.perf_counter()
            res = planner.plan(st, [ca.Waypoint(T[:3, 3], T[:3, :3])], limits)
            times['cartesian LIN 0.5 m'].append(time.perf_counter() - c)
            if not res.success:
                refused.append(res.message)
            c = time.perf_counter()
            to.parameterize_path(robot, to.straight_path(q0, q1), respect_kinematic_limits=True)
            times['joint-space time-optimal'].append(time.perf_counter() - c)
            c = time.perf_counter()
            tj.plan_move(robot.description, st, q1, tj.PROFILE_JERK_LIMITED)
            times['joint-space jerk-limited (plan_move)'].append(time.perf_counter() - c)
    if refused:
        print(f'   {len(refused)} LIN plans refused (bench error): {refused[0]}')
    ref = percentiles(times['joint-space time-optimal'])[0]
    print('3. planning time, ms (p50 / p90; ratio of p50 to the joint-space time-optimal):')
    for k, v in times.items():
        p50, p90 = percentiles(v)
        print(f'   {k}: {p50 * 1e3:.2f} / {p90 * 1e3:.2f}  ({p50 / ref:.2f}x)')
    c = time.perf_counter()
    for q0, T, q1 in segs:
        planner.joint_path(q0, [ca.Waypoint(T[:3, 3], T[:3, :3])])
    print(f'   of which the joint path (geometry + IK + refinement): '
          f'{(time.perf_counter() - c) / len(segs) * 1e3:.2f} ms mean')


def corners(robot, planner, limits):
    """Part 4: the slowest speed at blended right-angle corners."""
    q_home = np.array(robot.home)
    print('4. right-angle corner, 0.2 m legs, slowest speed in the blend sphere / programmed:')
    for scale in (0.4, 1.0):
        row = []
        for radius in (0.005, 0.01, 0.02, 0.05):
            P = np.array([0.5, -0.1, 0.35])
            a, b = P + [-0.2, 0, 0], P + [0, 0.2, 0]
            q_start = robot.ik(a, seed=q_home, position_only=True).q
            res = planner.plan(tj.MotionState.at_rest(q_start),
                               [ca.Waypoint(P, blend_radius_m=radius), ca.Waypoint(b)],
                               limits, speed_scale=scale, position_only=True)
            t = np.arange(0.0, res.plan.duration_s, 1e-3)
            q, qd, _ = res.plan.sample_arrays(t)
            v = np.linalg.norm(np.einsum('nij,nj->ni', robot.jacobian(q)[:, :3], qd), axis=1)
            near = np.linalg.norm(robot.fk(q)[:, :3, 3] - P, axis=1) < radius
            programmed = limits.max_speed_m_s * scale
            row.append(f'r {radius * 1e3:g} mm {v[near].min() / programmed:.0%}'
                       f' (top {v.max() / programmed:.0%})')
        print(f'   speed_scale {scale}: ' + ', '.join(row))


if __name__ == '__main__':
    main()
