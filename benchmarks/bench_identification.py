"""
Identification speed: the regressor W(q, qd, qdd), base parameters, weighted LS and the SDP.

    .venv/bin/python benchmarks/bench_identification.py

Baselines of the same run: robot.motor_torques (generated closed form) and the numeric
reference Newton-Euler on the same batch; W costs a Newton-Euler forward pass plus one
backward pass per body and parameter, so the ratio to the reference is the figure to watch.
Medians of 5 (wall clock; CPU time beside it, the machine is shared).
"""

from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import load_robot  # noqa: E402
from parabot_model.identification import consistent_arm, identify_arm, Prepared  # noqa: E402
from parabot_model.regressor import base_parameters, random_states, Regressor, \
    standard_vector  # noqa: E402


def timed(fn, repeats=5):
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main():
    robot = load_robot()
    reg = Regressor(robot)
    n = 2000
    q, qd, qdd = random_states(robot, n, seed=1)
    dyn = robot.dynamics
    rows = []
    for name, fn in (('motor_torques (generated), batch', lambda: robot.motor_torques(q, qd, qdd)),
                     ('reference Newton-Euler, batch', lambda: dyn.motor_torques_reference(
                         q, qd, qdd)),
                     ('regressor W (N, 4, 72), batch', lambda: reg.matrix(q, qd, qdd))):
        w, c = timed(fn)
        rows.append((name, w, c))
    ref = rows[1][1]
    print(f'batch of {n} states (median of 5):')
    for name, w, c in rows:
        print(f'  {name:36s} {w * 1e3:8.2f} ms ({w / n * 1e6:6.2f} us/state, CPU '
              f'{c * 1e3:7.2f} ms) = {w / ref:5.2f} x the reference NE')
    w, c = timed(lambda: base_parameters(robot), repeats=3)
    print(f'base parameters (W on 200 random states, greedy QR): {w * 1e3:.1f} ms (CPU '
          f'{c * 1e3:.1f} ms)')
    # identification of 20 s at 250 Hz of exact data (the model is the plant)
    t = np.arange(5000) * 0.004
    qe = np.asarray(robot.home) + 0.3 * np.sin(np.outer(t, [0.7, 1.1, 0.9, 1.3]))
    qde = 0.3 * np.cos(np.outer(t, [0.7, 1.1, 0.9, 1.3])) * [0.7, 1.1, 0.9, 1.3]
    qdde = -0.3 * np.sin(np.outer(t, [0.7, 1.1, 0.9, 1.3])) * np.square([0.7, 1.1, 0.9, 1.3])
    tau = robot.motor_torques(qe, qde, qdde)
    p = Prepared(t, qe, qde, qdde, tau, 250.0, 8.0)
    base = base_parameters(robot)
    box = {}
    w, c = timed(lambda: box.update(ident=identify_arm(robot, base, [p], cond_max=1e12)),
                 repeats=3)
    print(f'identify_arm, 20 s at 250 Hz (regressor, parallel filter, delay search, WLS): '
          f'{w:.2f} s (CPU {c:.2f} s)')
    w, c = timed(lambda: consistent_arm(robot, box['ident']), repeats=3)
    print(f'physically consistent set (cvxpy SDP): {w:.2f} s (CPU {c:.2f} s)')
    beta = base.values(standard_vector(robot.dynamics.model))
    rel = np.abs(box['ident'].beta - beta) / np.maximum(np.abs(beta), 1e-9)
    print(f'  (exact data: largest relative error of the base parameters whose true value is '
          f'not 0: {rel[np.abs(beta) > 1e-9].max():.2e})')


if __name__ == '__main__':
    main()
