"""The discrete optimiser on tiny problems with known optima."""

import math

from parabot_model.sizing.optimise import discrete_search
import pytest


def test_integer_product_constraint_known_optimum():
    """
    Check that the search finds the known optimum of an integer product constraint.

    min a + b s.t. a b >= 12, a, b in 1..10: optimum 7 at (3, 4) or (4, 3). Pure
    coordinate search from (10, 10) stalls at 8 (2, 6); the pair moves reach 7.
    """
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
    """
    Check an infeasible start, forbidden points and the evaluation budget.

    min x + y s.t. x >= 5 (c = 5 / x), forbidden x + y > 15 (mass inf).
    """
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


def product_problem():
    sizes = {'a': 10, 'b': 10}

    def mass(x):
        return (x['a'] + 1) + (x['b'] + 1)

    def cons(x):
        return {'product': 12.0 / ((x['a'] + 1) * (x['b'] + 1))}

    return sizes, mass, cons, {'a': 9, 'b': 9}


def test_stop_reason_converged_versus_budget_at_the_exact_boundary():
    """
    Check the stop reason, converged or budget, at the exact budget boundary.

    The same deterministic search: with a budget of exactly the evaluations a free run
    needs it converges; with one less it stops on the budget, says so, and does not claim
    that the sweeps stalled (the last sweep was cut short, not exhausted).
    """
    sizes, mass, cons, x0 = product_problem()
    free_msgs = []
    free = discrete_search(sizes, mass, cons, x0, max_evaluations=10 ** 6,
                           progress=free_msgs.append, progress_every=None)
    assert free.converged and free.stop_reason == 'converged' and free.mass == 7
    assert 'converged after' in free_msgs[-1]
    n = free.evaluations
    exact = discrete_search(sizes, mass, cons, x0, max_evaluations=n)
    assert exact.converged and exact.evaluations == n and exact.mass == 7
    msgs = []
    short = discrete_search(sizes, mass, cons, x0, max_evaluations=n - 1,
                            progress=msgs.append, progress_every=None)
    assert short.stop_reason == 'budget' and not short.converged
    assert short.evaluations == n - 1
    assert f'evaluation budget {n - 1} spent before convergence' in msgs[-1]
    # the free run's pair-move phase started after its last coordinate stall; the cut run
    # reports at most the stalls that really happened before the budget ran out
    assert sum('stalled' in m for m in msgs) <= sum('stalled' in m for m in free_msgs)
    tiny_msgs = []
    tiny = discrete_search(sizes, mass, cons, x0, max_evaluations=3, progress=tiny_msgs.append)
    assert tiny.stop_reason == 'budget' and tiny.evaluations == 3
    assert not any('stalled' in m for m in tiny_msgs)


def test_progress_every_n_evaluations():
    sizes, mass, cons, x0 = product_problem()
    msgs = []
    r = discrete_search(sizes, mass, cons, x0, max_evaluations=10 ** 6, progress=msgs.append,
                        progress_every=5)
    ticks = [m for m in msgs if ' of 1000000: best f = ' in m]
    assert len(ticks) == r.evaluations // 5
    assert ticks[0].startswith('  eval    5 of')
    with pytest.raises(ValueError, match=r'^progress_every: must be >= 1 or None, got 0$'):
        discrete_search(sizes, mass, cons, x0, progress_every=0)


def test_cheap_lower_bound_changes_nothing_but_the_work():
    """
    Check the ``cheap`` subset of constraints: same optimum, history and evaluations.

    min a + b + c s.t. a b >= 30 (cheap) and b c >= 20 (expensive), a, b, c in 1..12. With the
    cheap subset, the expensive constraint is computed only where the cheap penalty cannot
    already reject the candidate; everything the search returns is the same.
    """
    sizes = {'a': 12, 'b': 12, 'c': 12}
    calls = {'full': 0}

    def mass(x):
        return sum(v + 1 for v in x.values())

    def cheap(x):
        return {'ab': 30.0 / ((x['a'] + 1) * (x['b'] + 1))}

    def full(x):
        calls['full'] += 1
        return {**cheap(x), 'bc': 20.0 / ((x['b'] + 1) * (x['c'] + 1))}

    def with_cheap(x):
        return full(x)

    with_cheap.cheap = cheap
    x0 = {'a': 11, 'b': 11, 'c': 11}
    plain = discrete_search(sizes, mass, full, x0)
    n_plain, calls['full'] = calls['full'], 0
    fast = discrete_search(sizes, mass, with_cheap, x0)
    assert (fast.x, fast.mass, fast.evaluations, fast.history, fast.stop_reason) == \
        (plain.x, plain.mass, plain.evaluations, plain.history, plain.stop_reason)
    assert fast.constraints == plain.constraints and 'bc' in fast.constraints
    assert calls['full'] < n_plain
