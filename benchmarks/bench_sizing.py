"""
The sizing evaluation against a baseline commit, in the same run: time per evaluation, optimum.

    .venv/bin/python benchmarks/bench_sizing.py [--baseline COMMIT] [--candidates N]
                                                [--budget B]

Both sides run in their own subprocess, one after the other, on the same machine: the
baseline is this repository's ``parabot_model`` at COMMIT (default 7e5f2b5, before the
vectorisation of issue 17), extracted with ``git archive`` into a temporary folder; the
current side is this checkout; each side reads its own config/parabot.yaml (the same robot;
later configs add keys an older parser refuses). Each side

1. evaluates N catalogue candidates (the thesis design snapped to the catalogue and N - 1
   random ones, seed 0) with the optimiser's settings (``optimise.arm_constraints``: pose
   grid 5, every demanding move at the config's samples_per_move, 101 deflection points, motors
   included): median wall and CPU time per evaluation, and the constraint values (compared
   between the sides: largest relative difference);
2. runs the structural ``discrete_search`` (with the static lower bound ``cheap`` where the
   side has it) on the coarse problem of bench_optimise.py --quick
   (3 x 3 pose grid, 4 moves of 11 samples, 51 deflection points) with a budget of B
   evaluations on the old variables (tubes and lengths): the optimum found, its mass and the
   number of evaluations must be the same on both sides.
"""

import argparse
import json
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
PKG = 'ros_ws/src/parabot_model'


def worker(src, candidates, budget):
    sys.path.insert(0, str(Path(src) / PKG))
    import numpy as np
    from parabot_model.description import default_config_path, load_description
    from parabot_model.sizing.config import arm_design, parse_sizing
    from parabot_model.sizing.dynamic import demanding_moves
    from parabot_model.sizing.optimise import arm_constraints, arm_problem, discrete_search, \
        load_raw_config
    path = Path(src) / 'config' / 'parabot.yaml'      # each side with its own config
    if not path.exists():
        path = default_config_path()
    desc = load_description(path)
    raw = load_raw_config(path)
    cfg = parse_sizing(desc)
    design, payload = arm_design(desc)
    problem = arm_problem(design, cfg)
    names = [n for n in problem.sizes if n in ('d2', 'd3', 'd4') or n.startswith('body')]
    sizes = {n: problem.sizes[n] for n in names}
    x0 = problem.nearest(design)
    rng = np.random.default_rng(0)
    xs = [{n: x0[n] for n in problem.sizes}]
    while len(xs) < candidates:
        x = dict(xs[0])
        x.update({n: int(rng.integers(0, sizes[n])) for n in names})
        if problem.allowed(x):
            xs.append(x)
    moves = demanding_moves(desc, cfg.samples_per_move)
    con = arm_constraints(raw, problem, payload, cfg, moves)
    con(xs[0])                                   # warm-up (imports, caches)
    wall, cpu, values = [], [], []
    for x in xs:
        w, c = time.perf_counter(), time.process_time()
        values.append(con(x))
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    quick = demanding_moves(desc, 11)[::12][:4]
    qcon = arm_constraints(raw, problem, payload, cfg, quick, pose_grid_n=3,
                           deflection_points=51, include_motors=False)

    def sub(x):
        return qcon({**x0, **x})

    if hasattr(qcon, 'cheap'):              # the static lower bound (issue 17), if there
        sub.cheap = lambda x: qcon.cheap({**x0, **x})
    w = time.perf_counter()
    res = discrete_search(sizes, lambda x: problem.mass({**x0, **x}), sub,
                          {n: x0[n] for n in names}, max_evaluations=budget)
    search_s = time.perf_counter() - w
    print(json.dumps({'wall_ms': 1e3 * statistics.median(wall),
                      'cpu_ms': 1e3 * statistics.median(cpu), 'values': values,
                      'x': res.x, 'mass': res.mass, 'evaluations': res.evaluations,
                      'stop': res.stop_reason, 'search_s': search_s}))


def run_side(src, candidates, budget):
    out = subprocess.run([sys.executable, __file__, '--worker', str(src), '--candidates',
                          str(candidates), '--budget', str(budget)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--baseline', default='7e5f2b5', help='baseline commit')
    parser.add_argument('--candidates', type=int, default=6, help='designs timed per side')
    parser.add_argument('--budget', type=int, default=150, help='coarse search budget')
    parser.add_argument('--worker', default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker, args.candidates, args.budget)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(['git', '-C', str(ROOT), 'archive', args.baseline, PKG,
                                  'config'],
                                 check=True, capture_output=True).stdout
        subprocess.run(['tar', '-x', '-C', tmp], input=archive, check=True)
        print(f'# sizing evaluation: baseline {args.baseline} vs this checkout, '
              f'{args.candidates} candidates, coarse search budget {args.budget}', flush=True)
        base = run_side(tmp, args.candidates, args.budget)
    cur = run_side(ROOT, args.candidates, args.budget)
    worst = 0.0
    for a, b in zip(base['values'], cur['values']):
        for k in a:
            worst = max(worst, abs(a[k] - b[k]) / max(abs(a[k]), 1e-300))
    print('| side | wall ms / evaluation (median) | CPU ms / evaluation (median) | '
          'coarse optimum mass kg | evaluations | search wall s |')
    print('|---|---|---|---|---|---|')
    for name, r in (('baseline ' + args.baseline, base), ('this checkout', cur)):
        print(f'| {name} | {r["wall_ms"]:.0f} | {r["cpu_ms"]:.0f} | {r["mass"]:.4f} | '
              f'{r["evaluations"]} ({r["stop"]}) | {r["search_s"]:.1f} |')
    print(f'speed-up (baseline / this checkout): wall {base["wall_ms"] / cur["wall_ms"]:.2f}x, '
          f'CPU {base["cpu_ms"] / cur["cpu_ms"]:.2f}x; largest relative difference of the '
          f'constraint values {worst:.2g}; coarse optimum the same design: '
          f'{base["x"] == cur["x"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
