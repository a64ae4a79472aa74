"""
Dynamics speed: robot.motor_torques single call and batch, against baselines of the same run.

    .venv/bin/python benchmarks/bench_dynamics.py [--quick]

Targets (issue 4): single call <= 10 us median; batch >= 2 000 000 states/s over 100 000
states. Baselines measured in the same run: a bare Python function call, np.array of 4 floats,
the numeric reference Newton–Euler (single and batch), and the generated function alone.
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


def per_call_us(fn, calls, repeats):
    """
    Time `fn` in `repeats` blocks of `calls` calls (us per call).

    Wall-clock median and p99, and CPU-time (this process) median, over `repeats` blocks
    of `calls` calls (us per call). On a shared machine the CPU time shows the intrinsic cost
    when other jobs steal the cores; the targets are judged on the wall-clock median.
    """
    samples, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - t0) / calls * 1e6)
        cpu.append((time.process_time() - c0) / calls * 1e6)
    samples.sort()
    p99 = samples[min(len(samples) - 1, int(0.99 * len(samples)))]
    return statistics.median(samples), p99, statistics.median(cpu)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    quick = '--quick' in argv
    robot = load_robot()
    dyn = robot.dynamics
    print(f'generated code in use: {dyn.uses_generated_code} {dyn.fast_path_reason}')
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.normal(size=4) for _ in range(3))
    calls, repeats = (500, 21) if quick else (2000, 101)

    def bare(a, b, c):
        return a

    a4 = [1.0, 2.0, 3.0, 4.0]
    floats = [float(x) for x in np.concatenate([q, qd, qdd])]
    gen = dyn._fast['tau_scalar'] if dyn.uses_generated_code else None
    rows = []
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    print('single call (us per call: wall median / wall p99 / CPU median):', flush=True)
    cases = [
        ('bare Python call f(a, b, c)', lambda: bare(q, qd, qdd), calls),
        ('np.array of 4 floats', lambda: np.array(a4), calls),
        ('generated scalar function alone', (lambda: gen(*floats)) if gen else None, calls),
        ('robot.motor_torques (generated)', lambda: robot.motor_torques(q, qd, qdd), calls),
        ('robot.motor_torques + wrench', lambda: robot.motor_torques(q, qd, qdd,
                                                                     wrench=np.ones(6)), calls),
        ('robot.mass_matrix', lambda: robot.mass_matrix(q), calls),
        ('robot.forward_dynamics', lambda: robot.forward_dynamics(q, qd, qdd), calls // 4),
    ]
    slow = [('reference numeric Newton-Euler', lambda: dyn.motor_torques_reference(q, qd, qdd),
             20)]
    results = {}
    for name, fn, n in cases + slow:
        if fn is None:
            continue
        med, p99, cpu = per_call_us(fn, max(n, 10), repeats if n >= 100 else 11)
        results[name] = med
        rows.append((name, med, p99, cpu))
        print(f'  {name:<36} {med:9.2f} {p99:9.2f} {cpu:9.2f}', flush=True)
    base = results['bare Python call f(a, b, c)']
    single = results['robot.motor_torques (generated)']
    ref = results['reference numeric Newton-Euler']
    print(f'  motor_torques / bare call: {single / base:.1f}x; reference NE / motor_torques: '
          f'{ref / single:.1f}x; target <= 10 us: {"PASS" if single <= 10.0 else "FAIL"}')

    n = 100_000
    Q = rng.uniform(-3.0, 3.0, size=(n, 4))
    QD, QDD = rng.normal(size=(n, 4)), rng.normal(size=(n, 4))
    reps = 3 if quick else 7
    print(f'batch of {n} states (median of {reps}):', flush=True)

    def rate(fn, m):
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return m / statistics.median(ts)

    batch = rate(lambda: robot.motor_torques(Q, QD, QDD), n)
    batch_w = rate(lambda: robot.motor_torques(Q, QD, QDD, wrench=np.ones(6)), n)
    m_ref = 10_000
    batch_ref = rate(lambda: dyn.motor_torques_reference(Q[:m_ref], QD[:m_ref], QDD[:m_ref]),
                     m_ref)
    fd = rate(lambda: robot.forward_dynamics(Q, QD, QDD), n)
    copy = rate(lambda: np.array(Q, copy=True), n)
    print(f'  robot.motor_torques             {batch:14,.0f} states/s')
    print(f'  robot.motor_torques + wrench    {batch_w:14,.0f} states/s')
    print(f'  robot.forward_dynamics          {fd:14,.0f} states/s')
    print(f'  reference numeric NE (10 000)   {batch_ref:14,.0f} states/s')
    print(f'  baseline: copy of the (N,4) q   {copy:14,.0f} states/s')
    print(f'  generated / reference: {batch / batch_ref:.1f}x; target >= 2 000 000 states/s: '
          f'{"PASS" if batch >= 2e6 else "FAIL"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
