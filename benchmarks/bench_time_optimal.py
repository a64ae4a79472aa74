"""
Time-optimal profile: planning time against toppra, durations against the jerk-limited profile.

    .venv/bin/python benchmarks/bench_time_optimal.py [--moves N] [--seed S]

Random straight joint-space moves between configurations inside the limits (rest to rest,
speed scale 1, default torque margin); moves whose path some motor cannot hold statically
are refused by the planner and counted apart. Same run, per move:

* ours: ``time_optimal.parameterize_path`` (TOPP-RA, torque-rate smoothing, dense check,
  SampledPlan) and its bare core ``topp_ra_profile``;
* toppra 0.6 on the same path (same gridpoints and path derivatives), the same torque limits
  (peak x margin, motor_torques as inverse dynamics, Coulomb friction; toppra has no viscous
  term, so the core comparison leaves it out for both) and the same velocity limits,
  interpolation discretisation, seidel solver: ``compute_parameterization`` (its core) and
  ``compute_trajectory`` (what a caller gets);
* the jerk-limited profile (trajectory.plan_move) as planned today, and slowed to feasible:
  its acceleration and jerk limits scaled by one common factor, the largest for which the
  plan's torques at 1 kHz (motor_torques) fit peak x margin, found by bisection (the
  torque-check helper's slow_down is not on main yet; this bisection lives here only).

Every time-optimal plan is checked by brute force (trajectory.sample at 1 kHz and 5 kHz,
motor_torques) against the limits. Times: the minimum of 3 runs per move (wall clock, the
machine is shared: CPU time of the process, which leaves out waiting for a core), then
medians over moves; ratios per move, in the same run.
Not a test: no assertion on time.
"""

import argparse
import logging
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import load_robot  # noqa: E402
from parabot_model import time_optimal as to  # noqa: E402
from parabot_model import trajectory as tj  # noqa: E402
import toppra  # noqa: E402
import toppra.algorithm  # noqa: E402
import toppra.constraint as tc  # noqa: E402

logging.getLogger('toppra').setLevel(logging.ERROR)
REPEATS = 3
WALL = []                   # wall-clock minima of every best_of call, in call order
BISECTION_STEPS = 14        # the scale to 2^-14 of its bracket


def best_of(fn, repeats=REPEATS):
    """
    Return (result of the last run, seconds): the minimum over `repeats` runs.

    CPU time of this process (time.process_time: on a shared machine it leaves out the time
    spent waiting for a core; wall clock is printed too).
    """
    best, wall = float('inf'), float('inf')
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - t0)
    WALL.append(wall)
    return out, best


def toppra_problem(robot, path, limit, velocity):
    """Return toppra's TOPPRA instance for our path, torque and velocity limits."""
    def inv_dyn(q, qd, qdd):
        return robot.motor_torques(np.asarray(q, float), np.asarray(qd, float),
                                   np.asarray(qdd, float), include_friction=False)

    spline = toppra.SplineInterpolator(path.s, path.q)
    cons = [tc.JointVelocityConstraint(np.stack([-velocity, velocity], axis=1)),
            tc.JointTorqueConstraint(inv_dyn, np.stack([-limit, limit], axis=1),
                                     robot.dynamics.Fs,
                                     discretization_scheme=tc.DiscretizationType.Interpolation)]
    return toppra.algorithm.TOPPRA(cons, spline, gridpoints=path.s, solver_wrapper='seidel')


def peak_ratio(robot, plan, limit, rate_hz=1000.0):
    smp = tj.sample(plan, rate_hz)
    return float(np.max(np.abs(robot.motor_torques(smp.q, smp.qd, smp.qdd)) / limit))


def jerk_limited_slowed(robot, q0, q1, limit):
    """Return (plain duration, slowed duration, common accel and jerk scale), jerk-limited."""
    desc = robot.description
    base = tj.KinematicLimits.from_description(desc)
    start = tj.MotionState.at_rest(q0)

    def plan(k):
        lim = tj.KinematicLimits(base.velocity, base.acceleration * k, base.jerk * k)
        return tj.plan_jerk_limited(start, q1, lim).plan

    plain = plan(1.0)
    if peak_ratio(robot, plain, limit) <= 1.0:
        return plain.duration_s, plain.duration_s, 1.0
    lo, hi = 0.0, 1.0          # fits at lo (checked below), not at hi
    best = None
    for _ in range(BISECTION_STEPS):
        mid = (lo + hi) / 2.0
        p = plan(mid)
        if peak_ratio(robot, p, limit) <= 1.0:
            lo, best = mid, p
        else:
            hi = mid
    if best is None:
        return plain.duration_s, float('nan'), float('nan')
    return plain.duration_s, best.duration_s, lo


def random_moves(robot, n, rng):
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in robot.motor_joints])
    hi = np.array([desc.limits[j].upper for j in robot.motor_joints])
    moves = []
    while len(moves) < n:
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        if robot.within_limits(a) and robot.within_limits(b):
            moves.append((a, b))
    return moves


def pct(values, p):
    return float(np.percentile(np.asarray(values, dtype=float), p))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--moves', type=int, default=100)
    parser.add_argument('--seed', type=int, default=7)
    args = parser.parse_args(argv)
    robot = load_robot()
    limit = to.torque_limits(robot)
    velocity = tj.KinematicLimits.from_description(robot.description).velocity
    rng = np.random.default_rng(args.seed)
    rows, refused = [], {}
    t_start = time.perf_counter()
    for k, (a, b) in enumerate(random_moves(robot, args.moves, rng)):
        path = to.straight_path(a, b)
        res, t_ours = best_of(lambda: to.parameterize_path(robot, path))
        wall_ours = WALL[-1]
        if not res.success:
            refused[res.reason] = refused.get(res.reason, 0) + 1
            continue
        prof, t_core = best_of(lambda: to.topp_ra_profile(robot, path, viscous=False))
        data, t_tp_core = best_of(lambda: toppra_problem(robot, path, limit, velocity)
                                  .compute_parameterization(0.0, 0.0, return_data=True))
        _, t_tp_traj = best_of(lambda: toppra_problem(robot, path, limit, velocity)
                               .compute_trajectory(0.0, 0.0))
        wall_tp = WALL[-1]
        sd = np.asarray(data[1])
        tp_duration = float(np.sum(2.0 * np.diff(path.s) / (sd[:-1] + sd[1:])))
        _, t_jl = best_of(lambda: tj.plan_move(robot.description, tj.MotionState.at_rest(a), b,
                                               tj.PROFILE_JERK_LIMITED))
        jl_plain, jl_slow, jl_scale = jerk_limited_slowed(robot, a, b, limit)
        rows.append({
            't_ours': t_ours, 't_core': t_core, 't_tp_core': t_tp_core, 't_tp_traj': t_tp_traj,
            't_jl': t_jl, 'wall_ours': wall_ours, 'wall_tp': wall_tp,
            'duration': res.plan.duration_s, 'core_duration': prof.duration_s,
            'tp_duration': tp_duration, 'jl_plain': jl_plain, 'jl_slow': jl_slow,
            'jl_scale': jl_scale, 'peak_1k': peak_ratio(robot, res.plan, limit, 1000.0),
            'peak_5k': peak_ratio(robot, res.plan, limit, 5000.0)})
        if (k + 1) % 20 == 0:
            print(f'  {k + 1}/{args.moves} moves, {time.perf_counter() - t_start:.0f} s',
                  flush=True)

    def col(name):
        return [r[name] for r in rows]

    n = len(rows)
    print(f'\n{n} feasible moves of {args.moves} (refused: {refused or "none"}), seed '
          f'{args.seed}, {time.perf_counter() - t_start:.0f} s')
    print('planning time, ms CPU (min of 3 per move; p50 / p90 over moves):')
    for name, label in (('t_ours', 'ours: parameterize_path (full plan, checked)'),
                        ('t_core', 'ours: topp_ra_profile (bare TOPP-RA, no viscous)'),
                        ('t_tp_core', 'toppra: compute_parameterization (same problem)'),
                        ('t_tp_traj', 'toppra: compute_trajectory'),
                        ('t_jl', 'jerk-limited trajectory.plan_move (no torque check)')):
        v = np.array(col(name)) * 1e3
        print(f'  {label:54s} {np.median(v):7.2f} / {pct(v, 90):7.2f}')
    core_ratio = np.array(col('t_tp_core')) / np.array(col('t_core'))
    full_ratio = np.array(col('t_tp_traj')) / np.array(col('t_ours'))
    wall = np.array(col('wall_tp')) / np.array(col('wall_ours'))
    print(f'  wall clock: ours p50 {np.median(col("wall_ours")) * 1e3:.2f} ms, toppra '
          f'compute_trajectory / ours p50 {np.median(wall):.2f}x')
    print(f'  toppra core / our core (per move): p50 {np.median(core_ratio):.2f}x, '
          f'p10 {pct(core_ratio, 10):.2f}x')
    print(f'  toppra compute_trajectory / our parameterize_path: p50 '
          f'{np.median(full_ratio):.2f}x, p10 {pct(full_ratio, 10):.2f}x')
    agree = np.abs(np.array(col('core_duration')) / np.array(col('tp_duration')) - 1.0)
    print(f'  same problem, same answer: |our core duration / toppra - 1| max {agree.max():.2e}')
    dur = np.array(col('duration'))
    slow = np.array(col('jl_slow'))
    plain = np.array(col('jl_plain'))
    fits = np.isfinite(slow)
    r_slow = dur[fits] / slow[fits]
    r_plain = dur / plain
    print('durations:')
    print(f'  time-optimal / jerk-limited slowed to feasible: p10 {pct(r_slow, 10):.3f}, p50 '
          f'{np.median(r_slow):.3f}, p90 {pct(r_slow, 90):.3f} ({fits.sum()} moves; '
          f'{n - fits.sum()} the jerk-limited cannot fit by scaling)')
    print(f'  time-optimal / jerk-limited as planned today: p10 {pct(r_plain, 10):.3f}, p50 '
          f'{np.median(r_plain):.3f}, p90 {pct(r_plain, 90):.3f}')
    scales = np.array(col('jl_scale'))[fits]
    print(f'  jerk-limited slowed: {int(np.sum(scales < 1.0))} of {fits.sum()} needed a scale '
          f'< 1 (median scale {np.median(scales):.3f}, min {scales.min():.3f})')
    print(f'  smoothing + reserve cost: full / bare-core duration p50 '
          f'{np.median(dur / np.array(col("core_duration"))):.4f}')
    p1, p5 = np.array(col('peak_1k')), np.array(col('peak_5k'))
    print(f'brute-force check of every time-optimal plan: peak / (peak x margin) max '
          f'{p1.max():.5f} at 1 kHz, {p5.max():.5f} at 5 kHz; violations '
          f'{int(np.sum(p1 > 1.0))} at 1 kHz, {int(np.sum(p5 > 1.0))} at 5 kHz')


if __name__ == '__main__':
    main()
