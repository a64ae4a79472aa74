"""
Simulation speed: whole plans through parabot_model.simulation, against same-run baselines.

    .venv/bin/python benchmarks/bench_simulation.py [--quick]

Figure: simulated seconds per wall second (and per CPU second of this process: on a shared
machine the wall clock also counts the time other jobs take the cores), median over random
moves between configurations inside the limits (quintic and jerk-limited plans at speed
scale 1, the closed loop of the product: reference at 250 Hz, feedforward from each reference,
PD at the drives' peak, 1 ms steps, 0.5 s settling). Baselines in the same run: the bare
dynamics calls a step needs (four robot.forward_dynamics per Runge-Kutta step), and the
semi-implicit Euler loop robot_sim_node ran before (numpy, one dynamics call per step).
"""

import os
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import load_robot  # noqa: E402
from parabot_model import trajectory as tj  # noqa: E402
from parabot_model.command_limits import peak_torques  # noqa: E402
from parabot_model.simulation import simulate_plan, SimulationParams  # noqa: E402


def random_targets(robot, n, rng):
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in robot.motor_joints])
    hi = np.array([desc.limits[j].upper for j in robot.motor_joints])
    pmin, pmax = desc.parallelogram_range
    out = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        if pmin <= q[1] - q[2] <= pmax:
            out.append(q)
    return out


def timed(fn):
    """(wall s, CPU s, result) of fn()."""
    c0, t0 = time.process_time(), time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, time.process_time() - c0, result


def euler_baseline(robot, seconds, dt=1e-3):
    """
    Run the loop robot_sim_node used before (the baseline).

    The loop robot_sim_node._integrate_to ran before: numpy vectors, one dynamics call per
    step (semi-implicit Euler), saturation by np.clip; a held reference.
    """
    kp = np.array(SimulationParams().kp_nm_rad)
    kd = np.array(SimulationParams().kd_nm_s_rad)
    peak = peak_torques(robot)
    q = np.array(robot.home, dtype=float)
    qd = np.zeros(4)
    q_ref, qd_ref, qdd_ref = q + 0.1, np.zeros(4), np.zeros(4)
    for _ in range(int(round(seconds / dt))):
        h = 0.0
        qdr = qd_ref + qdd_ref * h
        qr = q_ref + (qd_ref + 0.5 * h * qdd_ref) * h
        tau = kp * (qr - q) + kd * (qdr - qd)
        np.clip(tau, -peak, peak, out=tau)
        qdd = robot.forward_dynamics(q, qd, tau)
        qd = qd + qdd * dt
        q = q + qd * dt
    return q


def bare_dynamics(robot, seconds, dt=1e-3):
    q = np.array(robot.home, dtype=float)
    qd, tau = np.zeros(4), np.zeros(4)
    for _ in range(4 * int(round(seconds / dt))):
        robot.forward_dynamics(q, qd, tau)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    quick = '--quick' in argv
    robot = load_robot()
    rng = np.random.default_rng(7)
    n_moves = 6 if quick else 30
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; '
          f'{n_moves} random moves per profile', flush=True)
    rows = []
    for name, fn, seconds in (('baseline: 4 x forward_dynamics per step (RK4 floor)',
                               bare_dynamics, 1.0),
                              ('baseline: previous robot_sim_node loop (semi-implicit Euler)',
                               euler_baseline, 1.0)):
        walls, cpus = [], []
        for _ in range(3 if quick else 7):
            wall, cpu, _ = timed(lambda: fn(robot, seconds))
            walls.append(seconds / wall)
            cpus.append(seconds / cpu)
        rows.append((name, statistics.median(walls), statistics.median(cpus), ''))
    starts = random_targets(robot, n_moves, rng)
    goals = random_targets(robot, n_moves, rng)
    for profile in (tj.PROFILE_QUINTIC, tj.PROFILE_JERK_LIMITED):
        walls, cpus, durations, errors, saturated = [], [], [], [], 0
        for q0, q1 in zip(starts, goals):
            res = tj.plan_move(robot.description, tj.MotionState.at_rest(q0), q1, profile)
            if not res.success:
                continue
            wall, cpu, sim = timed(lambda: simulate_plan(robot, res.plan))
            simulated = sim.t[-1]
            walls.append(simulated / wall)
            cpus.append(simulated / cpu)
            durations.append(res.plan.duration_s)
            errors.append(float(np.max(sim.max_tracking_error_rad)))
            saturated += int(sim.saturated(peak_torques(robot)).any())
        rows.append((f'**simulate_plan**, {profile} moves', statistics.median(walls),
                     statistics.median(cpus),
                     f'{len(walls)} moves, median {statistics.median(durations):.2f} s + 0.5 s '
                     f'settling; max tracking error median {statistics.median(errors) * 1e3:.2f}'
                     f' mrad; {saturated} reached a drive peak'))
    print('\n| what | simulated s per wall s | per CPU s | notes |')
    print('|---|---|---|---|')
    for name, wall, cpu, note in rows:
        print(f'| {name} | {wall:.1f} | {cpu:.1f} | {note} |')


if __name__ == '__main__':
    main()
