"""
Kinematics speed: fk and all-branch ik, single call and batch, against same-run baselines.

    .venv/bin/python benchmarks/bench_kinematics.py [--quick]

Targets (issue 3): ik (all branches, full pose) <= 20 us median per call; fk <= 10 us;
batch fk and batch ik over 100 000 poses >= 1 000 000 poses/s. Baselines measured in the same
run: a bare Python function call, np.array of 4 floats (the cost of returning one array), the
generic MDH chain product (Geometry.fk_generic, single and batch) and np.sin over the (N, 4)
batch. Single calls cycle over 1000 different reachable poses (random configurations within
the limits), so every branch of the solver is exercised. IkResult builds its solution arrays
(and branch records) on first access, so a second ik row also reads `.solutions`: the cost a
caller that uses the solutions pays. Not a test: no assertion on time.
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


def per_call_us(fn, args, repeats):
    """
    Time `fn` on every arg in `repeats` blocks (us per call).

    Median wall-clock and median CPU time of this process (us per call) over `repeats`
    blocks, each calling fn on every arg. On a shared machine the CPU time excludes the
    time the process waits for a core.
    """
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for a in args:
            fn(a)
        cpu.append((time.process_time() - c0) / len(args) * 1e6)
        wall.append((time.perf_counter() - t0) / len(args) * 1e6)
    return statistics.median(wall), statistics.median(cpu)


def batch_rate(fn, arg, repeats):
    """Median poses/s of fn(arg) over `repeats` runs, wall-clock and CPU time."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(arg)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    return len(arg) / statistics.median(wall), len(arg) / statistics.median(cpu)


def random_configs(robot, n, rng):
    lo = np.array([robot.description.limits[j].lower for j in robot.motor_joints])
    hi = np.array([robot.description.limits[j].upper for j in robot.motor_joints])
    out = np.empty((0, 4))
    while len(out) < n:
        q = rng.uniform(lo, hi, size=(2 * n, 4))
        out = np.vstack([out, q[robot.within_limits(q)]])
    return out[:n]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    quick = '--quick' in argv
    repeats = 5 if quick else 15
    n_batch = 100_000
    robot = load_robot()
    geo = robot.geometry
    rng = np.random.default_rng(2026)
    Q = random_configs(robot, 1000, rng)
    T = [geo.fk(q) for q in Q]
    Qs = list(Q)
    robot.ik(T[0])                                  # build the solver
    print(f'single calls: {len(Qs)} different configurations x {repeats} blocks; '
          f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')

    def noop(a):
        return a

    rows = []
    base_call, base_call_cpu = per_call_us(noop, Qs, repeats)
    base_arr, base_arr_cpu = per_call_us(lambda a: np.array((1.0, 2.0, 3.0, 4.0)), Qs, repeats)
    fk_gen, fk_gen_cpu = per_call_us(geo.fk_generic, Qs, repeats)
    fk_med, fk_cpu = per_call_us(robot.fk, Qs, repeats)
    ik_med, ik_cpu = per_call_us(robot.ik, T, repeats)
    iks_med, iks_cpu = per_call_us(lambda t: robot.ik(t).solutions, T, repeats)
    P = [t[:3, 3].copy() for t in T]
    ikp_med, ikp_cpu = per_call_us(lambda p: robot.ik(p, position_only=True), P, repeats)
    ok = sum(robot.ik(t).success for t in T)
    rows.append(('baseline: bare Python call', base_call, base_call_cpu))
    rows.append(('baseline: np.array of 4 floats', base_arr, base_arr_cpu))
    rows.append(('baseline: generic MDH chain product', fk_gen, fk_gen_cpu))
    rows.append(('fk (closed form)', fk_med, fk_cpu))
    rows.append(('ik all branches, full pose', ik_med, ik_cpu))
    rows.append(('ik full pose + read .solutions', iks_med, iks_cpu))
    rows.append(('ik all branches, position only', ikp_med, ikp_cpu))
    print(f'{"single call":40s} {"wall us":>9s} {"cpu us":>8s} {"cpu x chain product":>20s}')
    for name, med, cpu in rows:
        print(f'{name:40s} {med:9.2f} {cpu:8.2f} {cpu / fk_gen_cpu:20.3f}')
    print(f'ik solved {ok}/{len(T)} poses (all reachable by construction)')
    print(f'targets (median wall / cpu): fk <= 10 us: '
          f'{"met" if fk_med <= 10 else "MISSED"} / {"met" if fk_cpu <= 10 else "MISSED"} '
          f'({fk_med:.2f} / {fk_cpu:.2f}); ik <= 20 us: '
          f'{"met" if ik_med <= 20 else "MISSED"} / {"met" if ik_cpu <= 20 else "MISSED"} '
          f'({ik_med:.2f} / {ik_cpu:.2f})')

    QB = random_configs(robot, n_batch, rng)
    TB = geo.fk(QB)
    b_repeats = 3 if quick else 7
    sin_rate, sin_best = batch_rate(np.sin, QB, b_repeats)
    gen_rate, gen_best = batch_rate(geo.fk_generic, QB, 3 if quick else 5)
    fkb_rate, fkb_best = batch_rate(robot.fk, QB, b_repeats)
    ikb_rate, ikb_best = batch_rate(robot.ik, TB, b_repeats)
    ikpb_rate, ikpb_best = batch_rate(lambda t: robot.ik(t[:, :3, 3], position_only=True),
                                      TB, b_repeats)
    res = robot.ik(TB, seed=QB)
    err = np.nanmax(np.abs(res.q - QB))
    print(f'\nbatch of {n_batch} poses ({b_repeats} runs, median)')
    print(f'{"batch":40s} {"wall /s":>12s} {"cpu /s":>12s} {"cpu x np.sin":>13s}')
    for name, rate, best in (('baseline: np.sin over (N, 4)', sin_rate, sin_best),
                             ('baseline: generic MDH chain product', gen_rate, gen_best),
                             ('fk batch (closed form)', fkb_rate, fkb_best),
                             ('ik batch, full pose', ikb_rate, ikb_best),
                             ('ik batch, position only', ikpb_rate, ikpb_best)):
        print(f'{name:40s} {rate:12.0f} {best:12.0f} {best / sin_best:13.3f}')
    print(f'ik batch: success {res.success.mean():.4f}, max |q - q_true| {err:.2e} rad '
          f'(seeded with the true q)')
    print(f'targets (median wall / cpu): fk batch >= 1e6/s: '
          f'{"met" if fkb_rate >= 1e6 else "MISSED"} / {"met" if fkb_best >= 1e6 else "MISSED"} '
          f'({fkb_rate:.3g} / {fkb_best:.3g}); ik batch >= 1e6/s: '
          f'{"met" if ikb_rate >= 1e6 else "MISSED"} / {"met" if ikb_best >= 1e6 else "MISSED"} '
          f'({ikb_rate:.3g} / {ikb_best:.3g})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
