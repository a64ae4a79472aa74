"""
The three motion profiles on one move: the README's figure and table (issue 11).

    python -m parabot_model.profiles_figure [--out docs/profiles.png]

One demanding move from home (joint2 swings the arm forward and joint1 turns: at full speed
the kinematic profiles ask joint2 for more than peak x torque_margin), planned with
robot.plan_move as quintic, jerk-limited (both slowed down to fit, the default torque_policy)
and time-optimal; the figure shows joint2's torque against time for the three, with the
jerk-limited plan at full speed (torque_policy ignore) dashed, and the limits. The table (the
text the README quotes, printed) gives each profile's duration, how much it was slowed and
its peak torques. :func:`table` is what the freshness test regenerates.
"""

import argparse
from pathlib import Path
import sys

import numpy as np

from . import load_robot
from . import torque_check as tc
from . import trajectory as tj

MOVE_DELTA = (1.0, -0.75, 0.3, 0.0)     # from home, motor order joint1, joint2, joint5, joint4
PROFILES = ('quintic', 'jerk_limited', 'time_optimal')
RATE_HZ = 1000.0


def plans(robot):
    """Return {name: MoveResult} of the move: the three profiles and jerk-limited unchecked."""
    home = np.asarray(robot.home, dtype=float)
    target = home + np.asarray(MOVE_DELTA)
    out = {p: robot.plan_move(home, target, p) for p in PROFILES}
    out['jerk_limited, unchecked'] = robot.plan_move(home, target, 'jerk_limited',
                                                     torque_policy='ignore')
    return out


def table(robot, results=None) -> str:
    """Return the Markdown table of the move's profiles (durations, slowed, peak torques)."""
    results = plans(robot) if results is None else results
    limit = tc.torque_limits(robot)
    rows = ['| profile | duration (s) | slowed by | peak joint1 / joint2 / joint5 / joint4 '
            '(N·m) |', '|---|---|---|---|']
    for name in ('jerk_limited, unchecked',) + PROFILES:
        res = results[name]
        peaks = ' / '.join(f'{x:.2f}' for x in res.peak_motor_torques_nm)
        rows.append(f'| {name} | {res.plan.duration_s:.3f} | {res.slowed_by:.3f} | {peaks} |')
    rows.append(f'\nLimit: peak_torque_nm x torque_margin = {limit[1]:.2f} N·m per motor.')
    return '\n'.join(rows)


def figure(robot, results, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    limit = tc.torque_limits(robot)
    peak = limit / robot.description.torque_margin
    fig, ax = plt.subplots(figsize=(8, 4.2))
    styles = {'quintic': ('C0', '-'), 'jerk_limited': ('C1', '-'),
              'time_optimal': ('C2', '-'), 'jerk_limited, unchecked': ('C1', '--')}
    for name, (color, ls) in styles.items():
        res = results[name]
        smp = tj.sample(res.plan, RATE_HZ)
        tau = robot.motor_torques(smp.q, smp.qd, smp.qdd)
        label = f'{name} ({res.plan.duration_s:.2f} s' + (
            f', slowed {res.slowed_by:.2f}x)' if res.slowed_by > 1.0 else ')')
        ax.plot(smp.t, tau[:, 1], color=color, ls=ls, lw=1.4, label=label)
    for sign in (1, -1):
        ax.axhline(sign * limit[1], color='k', ls=':', lw=1.0)
        ax.axhline(sign * peak[1], color='r', ls=':', lw=1.0)
    ax.text(0.0, limit[1], ' peak x torque_margin', va='bottom', fontsize=8)
    ax.text(0.0, peak[1], ' drive peak', va='bottom', fontsize=8, color='r')
    ax.set_xlabel('t (s)')
    ax.set_ylabel('joint2 motor torque (N·m)')
    ax.set_title('One move from home, joint2 torque: quintic, jerk-limited, time-optimal')
    ax.legend(fontsize=8, loc='lower right')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(prog='python -m parabot_model.profiles_figure',
                                description=__doc__.strip().split('\n')[0])
    p.add_argument('--out', default='docs/profiles.png', help='PNG path (%(default)s)')
    args = p.parse_args(argv)
    robot = load_robot()
    results = plans(robot)
    figure(robot, results, args.out)
    print(table(robot, results))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
