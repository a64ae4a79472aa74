"""
Planning time of a torque-checked move (issue 11) against same-run baselines.

    .venv/bin/python benchmarks/bench_planning.py [--moves N] [--repeats R]

Target (issue 11): jerk-limited and quintic planning through robot.plan_move, torque check
included, p50 <= 2 ms. Baselines measured in the same run on the same moves: ruckig's bare
calculation (Ruckig.calculate on a prepared input: the planner's own cost), trajectory.plan_move
of this tree (kinematic plan and path check, no torques) and trajectory.plan_move of main
(``git show main:...``, loaded beside ours; skipped when git or main is not there). Moves:
random pairs of poses inside the joint limits and the parallelogram range that the motors can
hold (a pose they cannot hold is refused in ~0.2 ms, which would flatter the median); the
slowed moves (torque_policy slow_down re-timed them) are also reported alone. Each row is the
median over R passes of the per-move median. Not a test: no assertion on time.
"""

import argparse
import importlib.util
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import load_robot, motion  # noqa: E402
from parabot_model import torque_check as tc  # noqa: E402
from parabot_model import trajectory as tj  # noqa: E402
import ruckig  # noqa: E402

TRAJECTORY_PATH = 'ros_ws/src/parabot_model/parabot_model/trajectory.py'


def main_trajectory():
    """Return main's trajectory module loaded as parabot_model._main_trajectory, or None."""
    try:
        src = subprocess.run(['git', '-C', str(ROOT), 'show', f'main:{TRAJECTORY_PATH}'],
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    spec = importlib.util.spec_from_loader('parabot_model._main_trajectory', loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = 'parabot_model'
    exec(compile(src, 'main:trajectory.py', 'exec'), module.__dict__)
    return module


def holdable_pairs(robot, n, seed=21):
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in robot.motor_joints])
    hi = np.array([desc.limits[j].upper for j in robot.motor_joints])
    allowed = tc.torque_limits(robot)
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < n:
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        if not (robot.within_limits(a) and robot.within_limits(b)):
            continue
        if robot.plan_move(a, b, 'jerk_limited').reason == motion.REASON_STATIC or \
                robot.plan_move(a, b, 'quintic').reason == motion.REASON_STATIC:
            continue
        if np.all(tc.static_torques(robot, np.array([a, b])) < allowed):
            pairs.append((a, b))
    return pairs


def ruckig_bare(robot, pairs):
    """One prepared (otg, input, trajectory) per move: calculate() alone is timed."""
    limits = tj.KinematicLimits.from_description(robot.description)
    jobs = []
    for a, b in pairs:
        otg, inp, traj = ruckig.Ruckig(4), ruckig.InputParameter(4), ruckig.Trajectory(4)
        inp.current_position, inp.target_position = a.tolist(), b.tolist()
        inp.current_velocity = inp.current_acceleration = [0.0] * 4
        inp.target_velocity = inp.target_acceleration = [0.0] * 4
        inp.max_velocity = limits.velocity.tolist()
        inp.max_acceleration = limits.acceleration.tolist()
        inp.max_jerk = limits.jerk.tolist()
        inp.synchronization = ruckig.Synchronization.Time
        jobs.append((otg, inp, traj))
    return jobs


def per_move_ms(fn, items, repeats):
    """Return (wall p50, wall p90, CPU p50) ms per move: medians over the passes."""
    p50, p90, cpu = [], [], []
    for _ in range(repeats):
        ts, cs = [], []
        for item in items:
            t0, c0 = time.perf_counter(), time.thread_time()
            fn(item)
            cs.append(time.thread_time() - c0)
            ts.append(time.perf_counter() - t0)
        p50.append(statistics.median(ts))
        p90.append(statistics.quantiles(ts, n=10)[-1] if len(ts) > 1 else ts[0])
        cpu.append(statistics.median(cs))
    return (statistics.median(p50) * 1e3, statistics.median(p90) * 1e3,
            statistics.median(cpu) * 1e3)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--moves', type=int, default=40)
    p.add_argument('--repeats', type=int, default=5)
    args = p.parse_args(argv)
    robot = load_robot()
    desc = robot.description
    robot.motor_torques(np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))   # build
    print(f'{args.moves} random moves between holdable poses, {args.repeats} passes ...',
          flush=True)
    pairs = holdable_pairs(robot, args.moves)
    rows = []
    jobs = ruckig_bare(robot, pairs)
    rows.append(('ruckig calculate (bare, baseline)',
                 per_move_ms(lambda j: j[0].calculate(j[1], j[2]), jobs, args.repeats)))
    old = main_trajectory()
    for profile in ('jerk_limited', 'quintic'):
        if old is not None:
            rows.append((f'main: trajectory.plan_move {profile} (no torques)', per_move_ms(
                lambda ab: old.plan_move(desc, old.MotionState.at_rest(ab[0]), ab[1], profile),
                pairs, args.repeats)))
        rows.append((f'trajectory.plan_move {profile} (no torques)', per_move_ms(
            lambda ab: tj.plan_move(desc, tj.MotionState.at_rest(ab[0]), ab[1], profile),
            pairs, args.repeats)))
        rows.append((f'robot.plan_move {profile} (torque-checked, slow_down)', per_move_ms(
            lambda ab: robot.plan_move(ab[0], ab[1], profile), pairs, args.repeats)))
        slowed = [ab for ab in pairs if robot.plan_move(ab[0], ab[1], profile).slowed_by > 1.0]
        if slowed:
            rows.append((f'  the {len(slowed)} slowed moves alone', per_move_ms(
                lambda ab: robot.plan_move(ab[0], ab[1], profile), slowed, args.repeats)))
    if 'time_optimal' in motion.PROFILES and hasattr(motion, 'time_optimal'):
        rows.append(('robot.plan_move time_optimal (torque-checked)', per_move_ms(
            lambda ab: robot.plan_move(ab[0], ab[1], 'time_optimal'), pairs, args.repeats)))
    base = rows[0][1][0]
    head = '(wall clock; CPU: the thread CPU time)'
    print(f'\n{head:58s} {"p50 ms":>9s} {"p90 ms":>9s} {"CPU p50":>9s} {"x ruckig":>9s}')
    for name, (p50, p90, cpu) in rows:
        print(f'{name:58s} {p50:9.3f} {p90:9.3f} {cpu:9.3f} {p50 / base:9.0f}')
    print(f'load average {" ".join(f"{x:.1f}" for x in os.getloadavg())} on '
          f'{os.cpu_count()} cores')
    return 0


if __name__ == '__main__':
    sys.exit(main())
