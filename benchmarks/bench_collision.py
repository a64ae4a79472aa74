"""
Collision checking and collision-free planning (issue 18), against same-run baselines.

    .venv/bin/python benchmarks/bench_collision.py [--quick] [--pairs N]

Part 1, checking: one configuration against a 10-object scene (p50, target <= 50 us) and a
batch (target >= 50 000 configurations/s), ours (collision.py, numba kernels) against coal and
python-fcl driven from Python the usual way (one call per pair, the same capsules placed by
the same kinematics), and against the bare fk of the same configurations (robot.fk, single
and batch): the ratio is the figure that survives a loaded machine.

Part 2, planning: the benchmark cell (a table, a wall, two posts between pick and place),
N random collision-free start/goal pairs (default 200) drawn uniformly in the joint box among
the configurations whose tool point is above the table top and on the robot's side of the
wall (the cell: a configuration under the table or behind the wall is in another connected
component of the free space, which no planner can join), and where the motors can hold the
arm at rest (MotionPlanner.check_state: near the ends of the joint2 range gravity alone needs
more than the torque bound of the timing, and no plan can start or end there). For each
pair: RRT-Connect within a 1 s budget, the time-optimal timing, then an independent re-check
of the timed plan: the smallest distance at its 1 kHz samples against the check margin, and
the motor torques at those samples against the drives' peak torque. Two other planners (PRM,
BKPIECE) plan the same pairs (paths only). Cycle time: the plan's duration against the
time-optimal straight joint move, for the pairs whose straight move collides (where it is
free, the planner takes it as it is).
Not a test: no assertion on time.
"""

import argparse
import os
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import collision as co  # noqa: E402
from parabot_model import load_robot, MOTOR_JOINTS  # noqa: E402
from parabot_model import motion_planning as mp, planning_scene as ps  # noqa: E402
from parabot_model import time_optimal as to  # noqa: E402
from parabot_model.torque_check import check_torques  # noqa: E402
from parabot_model.trajectory import sample  # noqa: E402


def ten_object_scene():
    objs = [('table', 'box', (0.5, 1.2, 0.04), (0.5, 0.0, -0.07)),
            ('wall', 'box', (1.2, 0.04, 0.8), (0.2, -0.6, 0.3)),
            ('post_a', 'cylinder', (0.03, 0.4), (0.38, -0.08, 0.15)),
            ('post_b', 'cylinder', (0.03, 0.4), (0.38, 0.08, 0.15)),
            ('part_1', 'sphere', (0.04,), (0.35, -0.3, 0.02)),
            ('part_2', 'sphere', (0.04,), (0.45, 0.3, 0.02)),
            ('bin', 'box', (0.15, 0.2, 0.1), (0.6, -0.35, 0.0)),
            ('fixture', 'box', (0.1, 0.1, 0.2), (0.55, 0.1, 0.05)),
            ('lamp', 'cylinder', (0.02, 0.3), (-0.3, 0.4, 0.6)),
            ('ceiling', 'box', (1.5, 1.5, 0.02), (0.0, 0.0, 1.1))]
    return ps.PlanningScene(tuple(ps.make_object(*o) for o in objs))


def cell_scene():
    return ps.PlanningScene(tuple(ps.make_object(*o) for o in (
        ('table', 'box', (0.5, 1.2, 0.04), (0.5, 0.0, -0.07)),
        ('wall', 'box', (1.2, 0.04, 0.8), (0.2, -0.6, 0.3)),
        ('post_a', 'cylinder', (0.03, 0.4), (0.38, -0.08, 0.15)),
        ('post_b', 'cylinder', (0.03, 0.4), (0.38, 0.08, 0.15)))))


def random_q(robot, n, seed):
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    q = np.random.default_rng(seed).uniform(lo, hi, size=(3 * n, 4))
    return q[robot.within_limits(q)][:n]


def per_call_us(fn, args):
    out = []
    for a in args:
        t0 = time.perf_counter()
        fn(a)
        out.append((time.perf_counter() - t0) * 1e6)
    return np.percentile(out, 50), np.percentile(out, 99)


def batch_rate(fn, arg, repeats=5):
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(arg)
        rates.append(arg.shape[0] / (time.perf_counter() - t0))
    return statistics.median(rates)


# --- coal and python-fcl, the same geometry ---------------------------------------------------
def _z_to(axis):
    n = np.linalg.norm(axis)
    z = axis / n if n > 0 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


class LibraryChecker:
    """Robot capsules and scene objects as coal or fcl objects; one call per pair."""

    def __init__(self, lib, model, scene):
        self.lib, self.model = lib, model
        self.name = lib.__name__
        L = lib
        P = model.points(np.array(model.robot.home))
        self.robot_geoms = []
        for k, c in enumerate(model.capsules):
            length = float(np.linalg.norm(P[2 * k + 1] - P[2 * k]))
            self.robot_geoms.append(L.Sphere(c.radius_m) if length < 1e-12
                                    else L.Capsule(c.radius_m, length))
        self.scene = []
        for o in scene.objects:
            g = {'box': lambda d: L.Box(*d), 'sphere': lambda d: L.Sphere(d[0]),
                 'cylinder': lambda d: L.Cylinder(d[0], d[1])}[o.kind](o.dimensions)
            self.scene.append((g, self._tf(o.T[:3, 3], o.T[:3, :3])))
        if self.name == 'fcl':
            self.robot_objs = [L.CollisionObject(g, L.Transform()) for g in self.robot_geoms]
            self.scene_objs = [L.CollisionObject(g, tf) for g, tf in self.scene]
            self.req, self.res = L.CollisionRequest(), L.CollisionResult()
        else:
            self.req, self.res = L.CollisionRequest(), L.CollisionResult()

    def _tf(self, p, R):
        if self.name == 'fcl':
            return self.lib.Transform(np.asarray(R, float), np.asarray(p, float))
        T = self.lib.Transform3s()
        T.setRotation(np.asarray(R, float))
        T.setTranslation(np.asarray(p, float))
        return T

    def in_collision(self, q):
        P = self.model.points(q)
        tfs = [self._tf(0.5 * (P[2 * k] + P[2 * k + 1]), _z_to(P[2 * k + 1] - P[2 * k]))
               for k in range(len(self.robot_geoms))]
        if self.name == 'fcl':
            for o, tf in zip(self.robot_objs, tfs):
                o.setTransform(tf)
            for o in self.robot_objs:
                for s in self.scene_objs:
                    self.res = self.lib.CollisionResult()
                    if self.lib.collide(o, s, self.req, self.res):
                        return True
            return False
        for g, tf in zip(self.robot_geoms, tfs):
            for sg, stf in self.scene:
                self.res.clear()
                if self.lib.collide(g, tf, sg, stf, self.req, self.res):
                    return True
        return False


def part_checking(robot, quick):
    model = co.load_collision_model(robot)
    scene = ten_object_scene()
    n_single = 2000 if quick else 10000
    Q = random_q(robot, 50000 if not quick else 10000, 1)
    single = Q[:n_single]
    model.in_collision(single[0], scene)          # compile / load the kernels
    model.distance(single[0], scene)
    print(f'\n(load average {os.getloadavg()[0]:.1f} on 2 cores)')
    print(f'\n## checking: one configuration and batches of {Q.shape[0]} against '
          f'{len(scene.objects)} objects ({len(model.capsules)} robot capsules, '
          f'{model.self_pairs.shape[0]} enabled self pairs); in collision: '
          f'{model.in_collision(Q, scene).mean():.1%} of the configurations\n')
    rows = []
    b50, b99 = per_call_us(robot.fk, single)
    rows.append(('baseline: robot.fk (closed form), one configuration', b50, b99))
    for label, fn in (('**ours: in_collision**', lambda q: model.in_collision(q, scene)),
                      ('ours: distance (smallest + pair)', lambda q: model.distance(q, scene))):
        p50, p99 = per_call_us(fn, single)
        rows.append((label, p50, p99))
    libs = []
    for name in ('coal', 'fcl'):
        try:
            libs.append(__import__(name))
        except ImportError as exc:
            print(f'({name} not importable: {exc})')
    for lib in libs:
        chk = LibraryChecker(lib, model, scene)
        agree = np.mean([chk.in_collision(q) == model.in_collision(q, scene)
                         for q in single[:300]])
        p50, p99 = per_call_us(chk.in_collision, single[:1000])
        rows.append((f'{chk.name}: in_collision (Python loop over pairs; agrees with ours on '
                     f'{agree:.1%}, cylinders exact there)', p50, p99))
    print('| one configuration, us | p50 | p99 | p50 / fk |')
    print('|---|---|---|---|')
    for label, p50, p99 in rows:
        print(f'| {label} | {p50:.1f} | {p99:.1f} | {p50 / b50:.2f} |')
    fk_rate = batch_rate(robot.fk, Q)
    ours = batch_rate(lambda q: model.in_collision(q, scene), Q)
    dist = batch_rate(lambda q: model.distances(q, scene), Q)
    print(f'\n| batch of {Q.shape[0]}, configurations/s (median of 5) | rate | x fk |')
    print('|---|---|---|')
    print(f'| baseline: robot.fk batch | {fk_rate:,.0f} | 1.000 |')
    print(f'| **ours: in_collision batch** | **{ours:,.0f}** | {ours / fk_rate:.3f} |')
    print(f'| ours: distances batch (exact, every pair) | {dist:,.0f} | {dist / fk_rate:.3f} |')
    for lib in libs:
        chk = LibraryChecker(lib, model, scene)
        sub = Q[:1000]
        t0 = time.perf_counter()
        for q in sub:
            chk.in_collision(q)
        rate = sub.shape[0] / (time.perf_counter() - t0)
        print(f'| {chk.name}: in_collision, a loop over configurations | {rate:,.0f} | '
              f'{rate / fk_rate:.3f} |')


def part_planning(robot, n_pairs, quick):
    model = co.load_collision_model(robot)
    scene = cell_scene()
    margin, check_margin = mp.DEFAULT_MARGIN_M, mp.DEFAULT_CHECK_MARGIN_M
    Q = random_q(robot, 40 * n_pairs, 2)
    Q = Q[~model.in_collision(Q, scene, margin)]
    tool = robot.fk(Q)[:, :3, 3]
    Q = Q[(tool[:, 2] > 0.0) & (tool[:, 1] > -0.55)]
    planner = mp.MotionPlanner(robot, model, scene, planner='rrt_connect', seed=1)
    # only configurations the motors can hold at rest (a plan starts and ends there)
    Q = Q[:4 * n_pairs]
    Q = Q[[planner.check_state(q, 'start')[0] == '' for q in Q]]
    starts, goals = Q[0:2 * n_pairs:2], Q[1:2 * n_pairs:2]
    peak = np.asarray(robot.dynamics.peak_torque, float)
    print(f'\n## planning: {starts.shape[0]} random collision-free pairs in the cell (table, '
          f'wall, two posts), budget 1 s, planning margin {margin} m, re-check margin '
          f'{check_margin} m\n')
    stats = {'check_torques_bad': 0, 'solved': 0, 'within': 0, 'straight': 0, 'collide': 0,
             'torque_bad': 0, 'timing_failed': 0}
    plan_t, detour_t, timing_t, ratios, clear, cpu, detour_cpu = [], [], [], [], [], [], []
    t_start = time.perf_counter()
    for k, (a, b) in enumerate(zip(starts, goals)):
        c0 = time.process_time()
        res = planner.plan(a, b, time_budget_s=1.0)
        cpu.append(time.process_time() - c0)
        if res.waypoints is not None or res.success:
            plan_t.append(res.planning_time_s)
        if not res.success:
            if res.waypoints is not None:
                stats['timing_failed'] += 1
                print(f'  pair {k}: {res.message}')
            continue
        stats['solved'] += 1
        stats['within'] += res.planning_time_s <= 1.0
        stats['straight'] += res.straight
        timing_t.append(res.timing_time_s)
        if not res.straight:
            detour_t.append(res.planning_time_s)
            detour_cpu.append(cpu[-1])
            straight = to.parameterize_path(robot, to.straight_path(a, b),
                                            respect_kinematic_limits=True)
            if straight.success:
                ratios.append(res.plan.duration_s / straight.plan.duration_s)
        s = sample(res.plan, 1000.0)
        d = model.distances(s.q, scene).distance_m.min()
        clear.append(d)
        stats['collide'] += d < check_margin
        tau = np.abs(robot.motor_torques(s.q, s.qd, s.qdd))
        stats['torque_bad'] += bool(np.any(tau > peak[None, :] * (1 + 1e-9)))
        verdict = check_torques(robot, res.plan)
        stats['check_torques_bad'] += not verdict.ok
        if not verdict.ok:
            print(f'  pair {k}: check_torques: {verdict.message}')
        if (k + 1) % 50 == 0:
            print(f'  ... {k + 1} pairs, {time.perf_counter() - t_start:.0f} s', flush=True)
    n = starts.shape[0]
    print(f'\n| RRT-Connect, {n} pairs | value |')
    print('|---|---|')
    print(f'| solved (OMPL within its 1 s budget) and timed | **{stats["solved"]} / {n} = '
          f'{stats["solved"] / n:.1%}** |')
    print(f'| ... with the whole planning (checks, solve, simplification) within 1 s wall-clock'
          f' | {stats["within"]} / {n} |')
    print(f'| straight joint move already free (no planning needed) | {stats["straight"]} |')
    print(f'| planning time (OMPL solve + simplification, or the straight check), median | '
          f'**{1e3 * np.median(plan_t):.1f} ms** |')
    if detour_t:
        print(f'| planning time, pairs that need a detour ({len(detour_t)}): median / p90 / '
              f'max | {1e3 * np.median(detour_t):.1f} / {1e3 * np.percentile(detour_t, 90):.1f}'
              f' / {1e3 * np.max(detour_t):.1f} ms |')
    print(f'| time-optimal timing + 1 kHz re-check, median | {1e3 * np.median(timing_t):.0f} '
          f'ms |')
    print(f'| CPU time of the whole plan() (planning + timing + check), median; detours: '
          f'median / p90 | {1e3 * np.median(cpu):.0f} ms; {1e3 * np.median(detour_cpu):.0f} / '
          f'{1e3 * np.percentile(detour_cpu, 90):.0f} ms |')
    print(f'| load average during the run | {os.getloadavg()[0]:.1f} (2 cores) |')
    print(f'| timed plans in collision at 1 kHz samples (distance < {check_margin} m) | '
          f'**{stats["collide"]}** (smallest distance over all plans {min(clear):.4f} m) |')
    print(f'| timed plans over a motor peak torque at 1 kHz samples | **{stats["torque_bad"]}**'
          f' |')
    print(f'| timed plans refused by torque_check.check_torques (peak x the torque_margin '
          f'of the config, between-sample bound) | **{stats["check_torques_bad"]}** |')
    print(f'| timing failed | {stats["timing_failed"]} |')
    if ratios:
        print(f'| cycle time, detour / straight joint move (straight one collides), median / '
              f'max | {np.median(ratios):.2f} / {np.max(ratios):.2f} |')
    # the second planner: paths only
    for name in ('prm', 'bkpiece'):
        other = mp.MotionPlanner(robot, model, scene, planner=name)
        times, solved = [], 0
        for a, b in zip(starts, goals):
            res = other.plan_path(a, b, time_budget_s=1.0)
            solved += res.success
            if not res.straight and res.success:
                times.append(res.planning_time_s)
        print(f'| {name} (paths only): solved / detour median / p90 / max | {solved} / {n}; '
              f'{1e3 * np.median(times):.1f} / {1e3 * np.percentile(times, 90):.1f} / '
              f'{1e3 * np.max(times):.1f} ms |')
        if quick:
            break


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--quick', action='store_true')
    parser.add_argument('--pairs', type=int, default=200)
    parser.add_argument('--part', choices=('all', 'checking', 'planning'), default='all')
    args = parser.parse_args()
    robot = load_robot()
    if args.part in ('all', 'checking'):
        part_checking(robot, args.quick)
    if args.part in ('all', 'planning'):
        part_planning(robot, min(args.pairs, 40) if args.quick else args.pairs, args.quick)
    return 0


if __name__ == '__main__':
    sys.exit(main())
