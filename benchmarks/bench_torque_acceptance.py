"""
Torque acceptance of planned moves (issue 11): 0 plans over peak x margin, three profiles.

    .venv/bin/python benchmarks/bench_torque_acceptance.py [--moves 1000] [--seed 1]

Random moves between configurations inside the joint limits and the parallelogram range
(uniform in the joint box, both ends kept only when inside), at speed_scale 1, planned with
robot.plan_move and the default torque_policy (slow_down) for quintic, jerk_limited and
time_optimal. Each plan is then sampled at 1 kHz (trajectory.sample) plus its knots, and
robot.motor_torques (rigid bodies, payload, rotor inertia, friction) is compared with each
drive's peak_torque_nm x torque_margin: the count of plans over must be 0. Also reported: the
moves refused and why (most: a pose the motors cannot hold, the static torque alone beyond the
limit), how many plans were slowed and by how much, the same moves with torque_policy ignore
(today's behaviour: how many ask too much), and the time-optimal duration against the
jerk-limited slowed-to-feasible duration of the same move. Not a test: no assertion.
"""

import argparse
from collections import Counter
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import load_robot  # noqa: E402
from parabot_model import torque_check as tc  # noqa: E402
from parabot_model import trajectory as tj  # noqa: E402

PROFILES = ('quintic', 'jerk_limited', 'time_optimal')


def random_moves(robot, n, seed):
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in robot.motor_joints])
    hi = np.array([desc.limits[j].upper for j in robot.motor_joints])
    rng = np.random.default_rng(seed)
    moves = []
    while len(moves) < n:
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        if robot.within_limits(a) and robot.within_limits(b):
            moves.append((a, b))
    return moves


def dense_utilisation(robot, plan, allowed):
    """Return max |tau| / allowed per motor at 1 kHz and at the plan's knots."""
    smp = tj.sample(plan, 1000.0)
    t = np.unique(np.concatenate((smp.t, tc.plan_knots(plan))))
    tau = robot.motor_torques(*plan.sample_arrays(t))
    return np.max(np.abs(tau), axis=0) / allowed


def pct(x, q):
    return float(np.percentile(x, q)) if len(x) else float('nan')


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--moves', type=int, default=1000)
    p.add_argument('--seed', type=int, default=1)
    args = p.parse_args(argv)
    robot = load_robot()
    allowed = tc.torque_limits(robot)
    moves = random_moves(robot, args.moves, args.seed)
    print(f'{len(moves)} random moves inside the limits, speed_scale 1, limit = peak x '
          f'torque_margin = {", ".join(f"{a:.2f}" for a in allowed)} N.m', flush=True)
    durations = {}
    for profile in PROFILES:
        t0 = time.monotonic()
        reasons, slowed, over, util, dur = Counter(), [], 0, [], np.full(len(moves), np.nan)
        ignored_over = 0
        for i, (a, b) in enumerate(moves):
            res = robot.plan_move(a, b, profile)
            if profile != 'time_optimal':
                today = robot.plan_move(a, b, profile, torque_policy='ignore')
                if today.success and np.any(dense_utilisation(robot, today.plan, allowed) > 1):
                    ignored_over += 1
            if not res.success:
                reasons[res.reason] += 1
                continue
            u = dense_utilisation(robot, res.plan, allowed)
            util.append(float(np.max(u)))
            over += int(np.any(u > 1.0 + 1e-9))
            dur[i] = res.plan.duration_s
            if res.slowed_by > 1.0:
                slowed.append(res.slowed_by)
            if (i + 1) % 250 == 0:
                print(f'  {profile}: {i + 1}/{len(moves)} moves, '
                      f'{time.monotonic() - t0:.0f} s', flush=True)
        durations[profile] = dur
        planned = len(moves) - sum(reasons.values())
        print(f'\n{profile}: {planned} planned, {over} over peak x margin (max sampled '
              f'torque / limit {max(util) if util else float("nan"):.4f}); refused: '
              + (', '.join(f'{k} {v}' for k, v in reasons.most_common()) or 'none'))
        print(f'  slowed: {len(slowed)} of {planned}, slowed_by median {pct(slowed, 50):.3f}, '
              f'p90 {pct(slowed, 90):.3f}, max {max(slowed) if slowed else float("nan"):.3f}')
        if profile != 'time_optimal':
            print(f'  the same moves with torque_policy ignore (today): {ignored_over} plans '
                  f'over peak x margin')
        print(f'  ({time.monotonic() - t0:.0f} s)', flush=True)
    ratio = durations['time_optimal'] / durations['jerk_limited']
    ratio = ratio[np.isfinite(ratio)]
    print(f'\ntime_optimal / jerk_limited (slowed to feasible) duration over the {ratio.size} '
          f'moves both planned: median {pct(ratio, 50):.3f}, p10 {pct(ratio, 10):.3f}, p90 '
          f'{pct(ratio, 90):.3f}, max {pct(ratio, 100):.3f}')
    for profile in PROFILES:
        d = durations[profile][np.isfinite(durations[profile])]
        print(f'  {profile:12s} duration median {pct(d, 50):.3f} s, p90 {pct(d, 90):.3f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
