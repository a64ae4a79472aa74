"""
The sizing optimiser against scipy on the same problem: optimum found, evaluations, time.

    .venv/bin/python benchmarks/bench_optimise.py [--quick] [--budget N] [--seed S]

The problem is the arm's structural optimisation (sizing/optimise.py, include_motors=False):
minimise the moving tube mass over 11 catalogue variables (outer size and wall of four tubes,
d2, d3, d4; 4.5e9 combinations) under the static and dynamic strength and the tool
deflection constraints, objective mass + 100 * sum(max(0, c - 1)) for both. The expensive
part is one constraint evaluation (a candidate robot and its analysis), so both optimisers
get the same budget of distinct evaluated candidates (repeats are served from a cache and not
counted) and start from the thesis design snapped to the catalogue:

* ``discrete_search`` (ours): coordinate sweeps + pair moves, skipping any candidate whose
  mass alone cannot beat the best objective;
* ``scipy.optimize.differential_evolution`` with ``integrality`` on every variable (index
  space), the thesis start in the initial population (``x0``), no polishing; stopped at
  the end of the generation that spends the budget. ``milp`` does not fit: the constraints
  are simulations, not linear in the variables.

``--quick`` evaluates each candidate on a coarser problem (3 x 3 pose grid, 4 demanding moves
of 11 samples, 51 deflection points) with a budget of 120 per optimiser (a few minutes);
without it: the report's settings (pose grid 5, every demanding move at the config's
samples_per_move, 101 deflection points) and the config's max_evaluations (long).
"""

import argparse
import math
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model.description import default_config_path, load_description  # noqa: E402
from parabot_model.sizing.config import arm_design, parse_sizing  # noqa: E402
from parabot_model.sizing.dynamic import demanding_moves  # noqa: E402
from parabot_model.sizing.optimise import arm_constraints, arm_problem, describe_x, \
    discrete_search, load_raw_config  # noqa: E402
from scipy.optimize import differential_evolution  # noqa: E402

PENALTY = 100.0             # the same exact penalty as discrete_search's default


class CountedObjective:
    """
    Penalised-mass objective with a cache and a budget of constraint evaluations.

    mass + PENALTY * violation on index vectors, with a cache and a budget of distinct
    constraint evaluations (a candidate that is not allowed costs nothing: mass inf).
    """

    def __init__(self, problem, constraints, budget):
        self.problem, self.constraints, self.budget = problem, constraints, budget
        self.names = list(problem.sizes)
        self.cache = {}
        self.best = (math.inf, None, None)          # (f, x, constraints)

    def point(self, v):
        return {n: int(round(float(vi))) for n, vi in zip(self.names, v)}

    def __call__(self, v):
        x = self.point(v)
        m = self.problem.mass(x)
        if not math.isfinite(m):
            return 1e6
        key = tuple(x[n] for n in self.names)
        if key not in self.cache:
            if len(self.cache) >= self.budget:
                return 1e6                          # budget spent: no more evaluations
            c = self.constraints(x)
            f = m + PENALTY * sum(max(0.0, u - 1.0) for u in c.values())
            self.cache[key] = f
            if f < self.best[0]:
                self.best = (f, x, c)
        return self.cache[key]


def run_scipy(problem, constraints, x0, budget, seed, popsize):
    obj = CountedObjective(problem, constraints, budget)
    names = obj.names
    bounds = [(0, problem.sizes[n] - 1) for n in names]
    t0 = time.perf_counter()
    res = differential_evolution(
        obj, bounds, integrality=[True] * len(names), x0=[x0[n] for n in names],
        popsize=popsize, polish=False, rng=seed, maxiter=10 ** 6, tol=0.0,
        callback=lambda intermediate_result: len(obj.cache) >= budget)
    wall = time.perf_counter() - t0
    f, x, c = obj.best
    return {'name': f'scipy differential_evolution (popsize {popsize}, seed {seed})',
            'x': x, 'objective': f, 'mass': problem.mass(x), 'constraints': c,
            'evaluations': len(obj.cache), 'wall_s': wall,
            'stop': f'{res.message} after {res.nit} generations'}


def run_ours(problem, constraints, x0, budget):
    t0 = time.perf_counter()
    r = discrete_search(problem.sizes, problem.mass, constraints, x0, penalty=PENALTY,
                        max_evaluations=budget)
    wall = time.perf_counter() - t0
    return {'name': 'discrete_search (ours)', 'x': r.x, 'objective': r.objective,
            'mass': r.mass, 'constraints': r.constraints, 'evaluations': r.evaluations,
            'wall_s': wall, 'stop': r.stop_reason}


def report(problem, row):
    c = row['constraints'] or {}
    worst = max(c, key=c.get) if c else '-'
    feasible = bool(c) and all(v <= 1.0 for v in c.values())
    design = ', '.join(f'{k} {v}' for k, v in describe_x(problem, row['x']).items())
    print(f'| {row["name"]} | {row["mass"]:.4f} | {"yes" if feasible else "no"} | '
          f'{row["objective"]:.4f} | {row["evaluations"]} | {row["wall_s"]:.0f} | '
          f'{row["wall_s"] / max(row["evaluations"], 1):.2f} | {row["stop"]} |')
    print(f'|   design: {design}; worst {worst} = {c.get(worst, math.nan):.3f} |')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='coarse problem, budget 120')
    parser.add_argument('--budget', type=int, default=None, help='distinct evaluations each')
    parser.add_argument('--seed', type=int, default=1, help="scipy's random seed")
    parser.add_argument('--popsize', type=int, default=None,
                        help="scipy's popsize (population = popsize x 11); default 5 quick, "
                             '15 (scipy default) otherwise')
    args = parser.parse_args(argv)
    path = default_config_path()
    desc = load_description(path)
    raw = load_raw_config(path)
    cfg = parse_sizing(desc)
    design, payload = arm_design(desc)
    if args.quick:
        moves = demanding_moves(desc, 11)[::12][:4]
        grid, defl, budget, popsize = 3, 51, 120, 5
    else:
        moves = demanding_moves(desc, cfg.samples_per_move)
        grid, defl, budget, popsize = 5, 101, cfg.max_evaluations, 15
    budget = args.budget or budget
    popsize = args.popsize or popsize
    problem = arm_problem(design, cfg)
    constraints = arm_constraints(raw, problem, payload, cfg, moves, pose_grid_n=grid,
                                  deflection_points=defl, include_motors=False)
    x0 = problem.nearest(design)
    print(f'# structural problem: {len(problem.sizes)} variables, '
          f'{math.prod(problem.sizes.values()):.3g} combinations; pose grid {grid}, '
          f'{len(moves)} moves, {defl} deflection points; budget {budget} distinct '
          f'evaluations each; numpy {np.__version__}')
    print('| optimiser | best mass (kg) | feasible | objective | evaluations | wall (s) | '
          's / evaluation | stop |')
    print('|---|---|---|---|---|---|---|---|')
    report(problem, run_ours(problem, constraints, x0, budget))
    report(problem, run_scipy(problem, constraints, x0, budget, args.seed, popsize))
    return 0


if __name__ == '__main__':
    sys.exit(main())
