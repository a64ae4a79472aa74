"""
The material as a design variable (thesis Table 1.1): the optimiser really uses it.

A coarse structural problem (3 x 3 poses, 2 moves of 11 samples, 51 deflection points; the
crank and forearm tubes and the material free, the rest at the report's structural optimum)
is solved twice: as configured, then with the winner's density raised 5 % above the next
one's (the lightest other material of the table). The pick must change.
"""

import dataclasses

from parabot_model.description import default_config_path, load_description
from parabot_model.sizing.config import arm_design, parse_sizing
from parabot_model.sizing.dynamic import demanding_moves
from parabot_model.sizing.optimise import arm_constraints, arm_problem, discrete_search, \
    load_raw_config
from parabot_model.sizing.sections import with_wall

FREE = ('material', 'body5.outer', 'body5.wall', 'body3.outer')
START = {'body2': ('square', 0.04, 0.001), 'body3': ('round', 0.05, 0.001),
         'body5': ('square', 0.04, 0.001), 'body6': ('square', 0.01, 0.0015)}


def _solve(cfg, design, payload, raw, moves):
    problem = arm_problem(design, cfg, with_material=True)
    x0 = problem.nearest(design)
    con = arm_constraints(raw, problem, payload, cfg, moves, pose_grid_n=3,
                          deflection_points=51, include_motors=False)
    free = [n for n in FREE if n in problem.sizes]
    res = discrete_search({n: problem.sizes[n] for n in free},
                          lambda x: problem.mass({**x0, **x}),
                          lambda x: con({**x0, **x}), {n: x0[n] for n in free},
                          max_evaluations=400)
    return problem, res


def test_raising_the_winners_density_changes_the_pick():
    path = default_config_path()
    desc = load_description(path)
    raw = load_raw_config(path)
    cfg = parse_sizing(desc)
    design, payload = arm_design(desc)
    design = design.replace(d3_m=0.15, sections={b: with_wall(*v) for b, v in START.items()})
    moves = demanding_moves(desc, 11)[::12][:2]
    problem, res = _solve(cfg, design, payload, raw, moves)
    assert res.feasible and res.converged
    winner = problem.materials[res.x['material']]
    # the next one: the lightest other material of the table
    runner = min((m for m in cfg.materials if m.name != winner.name),
                 key=lambda m: m.density_kg_m3)
    heavier = dataclasses.replace(winner, density_kg_m3=runner.density_kg_m3 * 1.05)
    mats = tuple(heavier if m.name == winner.name else m for m in cfg.materials)
    cfg2 = dataclasses.replace(cfg, materials=mats)
    design2 = design.replace(material=heavier) if design.material.name == winner.name \
        else design
    problem2, res2 = _solve(cfg2, design2, payload, raw, moves)
    assert res2.feasible
    assert problem2.materials[res2.x['material']].name != winner.name, (
        f'{winner.name} still picked at {heavier.density_kg_m3} kg/m^3')
