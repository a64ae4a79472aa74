"""The discrete optimiser on tiny problems with known optima."""

import math

from parabot_model.sizing.optimise import discrete_search
import pytest


def test_integer_product_constraint_known_optimum():
    """min a + b s.t. a b >= 12, a, b in 1..10: optimum 7 at (3, 4) or (4, 3). Pure
    coordinate search from (10, 10) stalls at 8 (2, 6); the pair moves reach 7."""
    sizes = {'a': 10, 'b': 10}

    def mass(x):
        return (x['a'] + 1) + (x['b'] + 1)

    def cons(x):
        return {'product': 12.0 / ((x['a'] + 1) * (x['b'] + 1))}

    msgs = []
    r = discrete_search(sizes, mass, cons, {'a': 9, 'b': 9}, progress=msgs.append)
    assert r.feasible and r.mass == 7
    assert {r.x['a'] + 1, r.x['b'] + 1} == {3, 4}
    assert msgs          # progress was reported
    assert r.history[-1][1] == pytest.approx(7.0)


def test_infeasible_start_and_forbidden_points_and_budget():
    """min x + y s.t. x >= 5 (c = 5 / x), forbidden x + y > 15 (mass inf)."""
    sizes = {'x': 10, 'y': 10}
    calls = []

    def mass(p):
        return math.inf if p['x'] + p['y'] > 15 else p['x'] + p['y']

    def cons(p):
        calls.append(dict(p))
        return {'x': 5.0 / max(p['x'], 1e-9)}

    r = discrete_search(sizes, mass, cons, {'x': 1, 'y': 9})
    assert r.feasible and r.x == {'x': 5, 'y': 0}
    assert all(p['x'] + p['y'] <= 15 for p in calls)     # forbidden points never evaluated
    r2 = discrete_search(sizes, mass, cons, {'x': 1, 'y': 9}, max_evaluations=3)
    assert r2.evaluations <= 3
    with pytest.raises(ValueError, match='x0'):
        discrete_search(sizes, mass, cons, {'x': 9, 'y': 9})
