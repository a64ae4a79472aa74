"""
Design optimisation (the thesis's first perspective).

Minimise the moving tube mass over standard tube sizes and the lengths d2, d3, d4, under the
constraints of analysis.py.

`discrete_search` is a small optimiser of our own for variables that take values from ordered
lists, kept because it measured better than scipy's on this problem: on the structural problem
of benchmarks/bench_optimise.py (coarse evaluation grid, same start, same penalty) it converged
in 586 distinct evaluations at 0.5153 kg, while ``scipy.optimize.differential_evolution`` with
``integrality`` reached 0.5397 kg after 3000 (figures in benchmarks/RESULTS.md; ``milp`` does
not apply, the constraints are simulations). Objective with an exact penalty:
``f(x) = mass(x) + penalty * sum(max(0, c_i(x) - 1))``. Because the mass is cheap and the
penalty is >= 0, any candidate whose mass alone is >= the best f so far is skipped without
evaluating its constraints (the expensive part). Moves:
1. coordinate sweeps: each variable in turn over all its values, the others fixed;
2. when those stall, pair moves: two variables stepped together by (+-1, +-2) positions, which
   gets out of the stair-case traps of pure coordinate search (e.g. trading wall for diameter).
It stops when neither improves (``stop_reason`` 'converged': a local optimum for these moves,
not a proof that no better design exists) or when the evaluation budget is spent
(``stop_reason`` 'budget': the search was cut short, a better point may be one move away).
Progress is printed on every improvement and every ``progress_every`` evaluations.
"""

from dataclasses import dataclass, field
import itertools
import math
import sys
from typing import Callable, Dict, List, Tuple

from .analysis import evaluate, static_part
from .config import candidate_config
from .loads import ArmDesign, BODIES
from .sections import with_wall
from ..description import load_yaml, parse_description
from ..robot import Robot


@dataclass
class SearchResult:
    x: Dict[str, int]                 # index into each variable's value list
    mass: float
    objective: float
    constraints: Dict[str, float]
    evaluations: int
    history: List[Tuple[int, float, float]] = field(default_factory=list)  # (evals, f, mass)
    stop_reason: str = 'converged'    # or 'budget' (spent before a full sweep + pair moves)

    @property
    def feasible(self):
        return all(v <= 1.0 for v in self.constraints.values())

    @property
    def converged(self):
        return self.stop_reason == 'converged'

    def stop_text(self, budget=None):
        if self.converged:
            return (f'converged after {self.evaluations} evaluations: no coordinate or pair '
                    f'move improves, a local optimum')
        return (f'stopped: evaluation budget {budget or self.evaluations} spent before '
                f'convergence, not shown to be a local optimum')


def discrete_search(sizes: Dict[str, int], mass: Callable[[Dict[str, int]], float],
                    constraints: Callable[[Dict[str, int]], Dict[str, float]],
                    x0: Dict[str, int], penalty=100.0, max_evaluations=200,
                    progress: Callable[[str], None] = None, pair_steps=(1, 2),
                    progress_every=25) -> SearchResult:
    """
    Minimise mass(x) s.t.

    constraints(x)[k] <= 1, x[name] in range(sizes[name]). mass(x) may return inf for a candidate
    that is not allowed (never evaluated). If `constraints` has an attribute ``cheap`` (a
    function giving a subset of the constraints, fast), a candidate whose mass plus the
    penalty of that subset already reaches the best objective is rejected without the full
    evaluation: the subset's penalty is a lower bound, so the search path, the evaluations
    counted and the optimum are those of the full evaluation.
    """
    if progress_every is not None and progress_every < 1:
        raise ValueError(f'progress_every: must be >= 1 or None, got {progress_every!r}')
    names = list(sizes)
    cache = {}
    state = {'evals': 0, 'refused': 0}

    def key(x):
        return tuple(x[n] for n in names)

    def objective(x):
        k = key(x)
        if k not in cache:
            if state['evals'] >= max_evaluations:
                state['refused'] += 1          # a candidate left unevaluated: not converged
                return math.inf, None
            state['evals'] += 1
            if progress_every and state['evals'] % progress_every == 0 and best_c is not None:
                say(f'  eval {state["evals"]:4d} of {max_evaluations}: best f = {best_f:.4f} '
                    f'mass = {mass(best):.4f}')
            cheap = getattr(constraints, 'cheap', None)
            if cheap is not None:
                # a subset of the constraints: its penalty is a lower bound of the full one
                c0 = cheap(x)
                f0 = mass(x) + penalty * sum(max(0.0, v - 1.0) for v in c0.values())
                if f0 >= best_f - 1e-12:       # cannot improve: the full evaluation is moot
                    cache[k] = (f0, c0)
                    return cache[k]
            c = constraints(x)
            viol = sum(max(0.0, v - 1.0) for v in c.values())
            cache[k] = (mass(x) + penalty * viol, c)
        return cache[k]

    def say(msg):
        if progress is not None:
            progress(msg)

    best = dict(x0)
    if not math.isfinite(mass(best)):
        raise ValueError(f'x0: the start point is not allowed (mass {mass(best)!r})')
    best_f, best_c = math.inf, None
    best_f, best_c = objective(best)
    history = [(state['evals'], best_f, mass(best))]

    def try_candidates(cands):
        nonlocal best, best_f, best_c
        improved = False
        for x in cands:
            m = mass(x)
            if not math.isfinite(m) or m >= best_f:
                continue
            f, c = objective(x)
            if f < best_f - 1e-12:
                best, best_f, best_c, improved = x, f, c, True
                history.append((state['evals'], f, m))
                worst = max(c, key=c.get)
                say(f'  eval {state["evals"]:4d}: f = {f:.4f} mass = {m:.4f} '
                    f'worst {worst} = {c[worst]:.3f}')
        return improved

    while True:
        improved = False
        for n in names:                       # coordinate sweeps
            cands = []
            for v in range(sizes[n]):
                if v != best[n]:
                    x = dict(best)
                    x[n] = v
                    cands.append(x)
            cands.sort(key=mass)
            improved |= try_candidates(cands)
        if state['refused']:
            break
        if improved:
            continue
        say(f'  coordinate sweeps stalled after {state["evals"]} evaluations; pair moves')
        cands = []
        for a, b in itertools.combinations(names, 2):
            for sa, sb in itertools.product(pair_steps, pair_steps):
                for da, db in ((sa, -sb), (-sa, sb), (sa, sb), (-sa, -sb)):
                    x = dict(best)
                    x[a] += da
                    x[b] += db
                    if 0 <= x[a] < sizes[a] and 0 <= x[b] < sizes[b]:
                        cands.append(x)
        cands.sort(key=mass)
        if not try_candidates(cands) or state['refused']:
            break
    result = SearchResult(x=best, mass=mass(best), objective=best_f, constraints=best_c,
                          evaluations=state['evals'], history=history,
                          stop_reason='budget' if state['refused'] else 'converged')
    say('  ' + result.stop_text(max_evaluations))
    return result


# ------------------------------------------------------------------------- the arm problem
def length_values(lo, hi, step):
    n = int(round((hi - lo) / step))
    return [round(lo + i * step, 10) for i in range(n + 1)]


@dataclass
class ArmProblem:
    """
    The arm's optimisation variables: per tube its outer size and wall, and d2, d3, d4.

    The arm's optimisation variables: per tube its outer size and its wall (two ordered
    lists, so each step changes stiffness and mass monotonically), and d2, d3, d4.
    """

    base: ArmDesign
    outer_values: Dict[str, List[float]]
    wall_values: Dict[str, List[float]]
    kinds: Dict[str, str]
    length_values: Dict[str, List[float]]
    min_reach_m: float
    materials: Tuple = ()          # candidate Materials (sizing.materials); () = design's only

    @property
    def sizes(self):
        s = {}
        for b in BODIES:
            s[f'{b}.outer'] = len(self.outer_values[b])
            s[f'{b}.wall'] = len(self.wall_values[b])
        s.update({n: len(v) for n, v in self.length_values.items()})
        if len(self.materials) > 1:
            s['material'] = len(self.materials)
        return s

    def material(self, x):
        return self.materials[x['material']] if 'material' in x else self.base.material

    def tube(self, x, b):
        return self.outer_values[b][x[f'{b}.outer']], self.wall_values[b][x[f'{b}.wall']]

    def allowed(self, x):
        for b in BODIES:
            outer, wall = self.tube(x, b)
            if not 2.0 * wall < outer:
                return False
        lv = self.length_values
        return lv['d2'][x['d2']] + lv['d4'][x['d4']] >= self.min_reach_m - 1e-12

    def design(self, x) -> ArmDesign:
        secs = {b: with_wall(self.kinds[b], *self.tube(x, b)) for b in BODIES}
        return self.base.replace(sections=secs, d2_m=self.length_values['d2'][x['d2']],
                                 d3_m=self.length_values['d3'][x['d3']],
                                 d4_m=self.length_values['d4'][x['d4']],
                                 material=self.material(x))

    def mass(self, x):
        if not self.allowed(x):
            return math.inf
        return self.design(x).moving_tube_mass_kg

    def nearest(self, design: ArmDesign) -> Dict[str, int]:
        """Return the catalogue point nearest to a design (to start from the thesis's)."""
        def closest(values, v):
            return min(range(len(values)), key=lambda i: abs(values[i] - v))
        x = {}
        for b in BODIES:
            sec = design.sections[b]
            x[f'{b}.outer'] = closest(self.outer_values[b], sec.outer_m)
            x[f'{b}.wall'] = closest(self.wall_values[b], sec.wall_m)
        for n, v in (('d2', design.d2_m), ('d3', design.d3_m), ('d4', design.d4_m)):
            x[n] = closest(self.length_values[n], v)
        if len(self.materials) > 1:
            x['material'] = next((i for i, m in enumerate(self.materials)
                                  if m.name == design.material.name), 0)
        return x


def arm_problem(design: ArmDesign, cfg, with_material=False) -> ArmProblem:
    """Return the problem; with_material adds the material (sizing.materials) as a variable."""
    return ArmProblem(
        materials=tuple(cfg.materials) if with_material else (),
        base=design, outer_values={b: sorted(cfg.tubes[b].outer_m) for b in BODIES},
        wall_values={b: sorted(cfg.tubes[b].wall_m) for b in BODIES},
        kinds={b: cfg.tubes[b].kind for b in BODIES},
        length_values={n: length_values(*cfg.length_grid[n]) for n in ('d2', 'd3', 'd4')},
        min_reach_m=cfg.min_reach_m)


def arm_constraints(raw_config: dict, problem: ArmProblem, payload_kg, cfg, moves,
                    pose_grid_n=5, deflection_points=101, include_motors=True):
    """
    Return the constraint function x -> {name: utilisation} of the arm problem.

    A utilisation <= 1 is feasible. The candidate's robot and dynamics are built from the raw
    config and evaluated by analysis.evaluate. include_motors=False leaves the peak motor
    torques out.
    """
    desc = parse_description(raw_config)
    statics = {}

    def static(x):
        k = tuple(sorted(x.items()))
        if k not in statics:
            statics.clear()                      # one at a time: cheap() then constraints()
            statics[k] = static_part(desc, problem.design(x), payload_kg, cfg, pose_grid_n,
                                     deflection_points)
        return statics[k]

    def constraints(x):
        d = problem.design(x)
        robot = Robot(parse_description(candidate_config(raw_config, d)))
        ev = evaluate(robot, d, payload_kg, cfg, moves, pose_grid_n=pose_grid_n,
                      deflection_points=deflection_points, static=static(x))
        if include_motors:
            return ev.constraints
        return {k: v for k, v in ev.constraints.items() if not k.startswith('peak torque')}

    def cheap(x):
        """Return the static constraints alone (a subset of constraints(x), no robot built)."""
        return dict(static(x).constraints)

    constraints.cheap = cheap
    return constraints


def optimise_arm(raw_config: dict, design: ArmDesign, payload_kg, cfg, moves,
                 max_evaluations=None, progress=None, pose_grid_n=5, deflection_points=101,
                 include_motors=True, with_material=False):
    """
    Run the search from the thesis design (snapped to the catalogue).

    Candidates are evaluated on a coarser pose grid than the final report (re-evaluated there).
    include_motors=False leaves the peak motor torques out (the structural optimum).
    """
    problem = arm_problem(design, cfg, with_material)
    progress = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    constraints = arm_constraints(raw_config, problem, payload_kg, cfg, moves, pose_grid_n,
                                  deflection_points, include_motors)
    x0 = problem.nearest(design)
    progress(f'optimisation: {len(problem.sizes)} variables, '
             f'{math.prod(problem.sizes.values()):.3g} combinations, budget '
             f'{max_evaluations or cfg.max_evaluations} evaluations')
    result = discrete_search(problem.sizes, problem.mass, constraints, x0,
                             max_evaluations=max_evaluations or cfg.max_evaluations,
                             progress=progress)
    return problem, result


def load_raw_config(path):
    with open(path) as f:
        return load_yaml(f.read())     # the description's loader: duplicate keys refused


def describe_x(problem: ArmProblem, x) -> Dict[str, str]:
    d = problem.design(x)
    out = {b: d.sections[b].label() for b in BODIES}
    out.update({'d2': f'{d.d2_m:.3f} m', 'd3': f'{d.d3_m:.3f} m', 'd4': f'{d.d4_m:.3f} m'})
    if 'material' in x:
        out['material'] = d.material.name
    return out
