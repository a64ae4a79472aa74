"""
Range of every numeric input of the library entry points (issue 16.1).

Angles beyond ANGLE_BOUND_RAD (1e6 rad), rates, torques, twists and wrenches beyond
MAGNITUDE_BOUND (1e6, SI) are refused naming the field and the value; the ik answers huge seeds
at once and every solution it returns lies within the limits it claims. The reproductions of
issue 16 are here.
"""

import copy
import math
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
from parabot_model import load_robot
from parabot_model.description import ANGLE_BOUND_RAD, ConfigError, MOTOR_JOINTS, \
    parse_description
from parabot_model.trajectory import KinematicLimits, MotionState, plan_jerk_limited, \
    plan_quintic
import pytest
import yaml

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
ROBOT = load_robot(CONFIG_PATH)
RAW = yaml.safe_load(CONFIG_PATH.read_text())
# the limits as written in the YAML, and the tolerance the limit check allows (1e-12 rad)
LO = np.array([RAW['limits'][j]['position'][0] for j in MOTOR_JOINTS])
HI = np.array([RAW['limits'][j]['position'][1] for j in MOTOR_JOINTS])
TOL = 1e-12
TARGET = [0.5, 0.0, 0.3]
SEED = [0.0, -1.5708, -3.1416]       # joints 1, 2, 5 of the reproduction


def _within_yaml_limits(q):
    return bool(np.all(q >= LO - TOL) and np.all(q <= HI + TOL))


# ----------------------------------------------------------------- ik seeds (issue 16.1)
def test_huge_seed_does_not_hang_the_ik():
    # the reproduction, in a child process so that a regression (an endless 2 pi loop growing
    # by 100 MB/s) is killed by its own PID at the timeout instead of taking the run down
    code = ('from parabot_model import load_robot\n'
            f'r = load_robot({str(CONFIG_PATH)!r})\n'
            f'res = r.ik({TARGET!r}, seed={SEED + [1.19e182]!r}, position_only=True)\n'
            'print(res.success, res.reason, res.message)\n')
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert time.monotonic() - t0 < 60.0
    assert out.strip() == ('False invalid_input seed[3] (joint4): 1.19e+182 outside '
                           '[-1e+06, 1e+06] rad')


@pytest.mark.parametrize('value', [1e14, 3e14, 1e15, -1e15, 1e238, 1000000.5])
@pytest.mark.parametrize('position_only', [True, False])
def test_seed_beyond_the_bound_is_invalid_input(value, position_only):
    target = TARGET if position_only else ROBOT.fk([0.3, -1.2, -3.0, 0.5])
    res = ROBOT.ik(target, seed=SEED + [value], position_only=position_only)
    assert not res.success and res.reason == 'invalid_input'
    assert res.message == f'seed[3] (joint4): {value!r} outside [-1e+06, 1e+06] rad'
    assert res.solutions == ()


@pytest.mark.parametrize('index', range(4))
def test_every_seed_entry_is_range_checked(index):
    seed = [0.0, -1.5, -3.0, 0.0]
    seed[index] = -2e6
    res = ROBOT.ik(TARGET, seed=seed, position_only=True)
    joint = MOTOR_JOINTS[index]
    assert res.message == f'seed[{index}] ({joint}): -2000000.0 outside [-1e+06, 1e+06] rad'


def test_seeds_up_to_the_bound_give_solutions_within_the_limits():
    # seeds anywhere in [-1e6, 1e6]: the seed only chooses among the 2 pi k windows, so every
    # solution lies within the YAML limits and reaches the target (fk of the answer); the
    # position-only roll is the seed's roll moved by a multiple of 2 pi (the roll is free)
    rng = np.random.default_rng(16)
    seeds = rng.uniform(-1.0, 1.0, (200, 4)) * ANGLE_BOUND_RAD
    seeds[:4, 3] = [ANGLE_BOUND_RAD, -ANGLE_BOUND_RAD, 999999.9, -3.5]
    for seed in seeds:
        res = ROBOT.ik(TARGET, seed=seed, position_only=True)
        assert res.success, (seed, res.message)
        for q in res.solutions:
            assert _within_yaml_limits(q), (seed, q)
            np.testing.assert_allclose(ROBOT.fk(q)[:3, 3], TARGET, atol=1e-9)
            k = (q[3] - seed[3]) / (2 * math.pi)
            assert abs(k - round(k)) < 1e-6, (seed, q)       # a whole number of turns
        pose = ROBOT.fk([0.3, -1.2, -3.0, 0.5])
        full = ROBOT.ik(pose, seed=seed)
        assert full.success and all(_within_yaml_limits(q) for q in full.solutions)


def test_batch_seeds_beyond_the_bound_are_invalid_rows():
    T = np.tile(ROBOT.fk([0.3, -1.2, -3.0, 0.5]), (4, 1, 1))
    seeds = np.tile(np.array(ROBOT.home), (4, 1))
    seeds[1, 3] = 1.19e182
    seeds[2, 0] = -1e15
    seeds[3, 3] = 999999.0
    for position_only in (False, True):
        target = T[:, :3, 3] if position_only else T
        res = ROBOT.ik(target, seed=seeds, position_only=position_only)
        assert res.success.tolist() == [True, False, False, True]
        assert res.reason.tolist() == ['', 'invalid_input', 'invalid_input', '']
        assert _within_yaml_limits(res.q[0]) and _within_yaml_limits(res.q[3])
    one = ROBOT.ik(T, seed=[0.0, -1.5, -3.0, 1e15])
    assert not one.success.any() and set(one.reason) == {'invalid_input'}
    # a seed of 999999 rad in position-only mode: the roll is that seed's moved by a whole
    # number of turns into the window
    res = ROBOT.ik(T[:, :3, 3], seed=np.array([0.0, -1.5, -3.0, 999999.0]),
                   position_only=True)
    turns = (res.q[:, 3] - 999999.0) / (2 * math.pi)
    assert res.success.all() and np.allclose(turns, np.round(turns), atol=1e-6)
    assert all(_within_yaml_limits(q) for q in res.q)


# ----------------------------------------------------------------- kinematics and dynamics
def test_dynamics_inputs_beyond_the_bound_refused():
    q, z = np.array(ROBOT.home), np.zeros(4)
    big = z.copy()
    big[1] = 2e6
    for field, args in (('qd', (q, big, z)), ('qdd', (q, z, big))):
        unit = {'qd': r'rad/s', 'qdd': r'rad/s\^2'}[field]
        match = rf'^{field}\[1\] \(joint2\): 2000000\.0 outside \[-1e\+06, 1e\+06\] {unit}$'
        with pytest.raises(ValueError, match=match):
            ROBOT.motor_torques(*args)
        with pytest.raises(ValueError, match=match.replace(r'\[1\]', r'\[0, 1\]')):
            ROBOT.motor_torques(*(np.tile(a, (2, 1)) for a in args))
    with pytest.raises(ValueError, match=r'^q\[1\] \(joint2\): 2000000\.0 outside'):
        ROBOT.motor_torques(big, z, z)
    with pytest.raises(ValueError, match=r'^tau\[1\] \(joint2\): 2000000\.0 outside '
                                         r'\[-1e\+06, 1e\+06\] N\.m$'):
        ROBOT.forward_dynamics(q, z, big)
    with pytest.raises(ValueError, match=r'^qd\[1\] \(joint2\): 2000000\.0 outside'):
        ROBOT.forward_dynamics(q, big, z)
    with pytest.raises(ValueError, match=r'^qd\[0, 1\] \(joint2\): 2000000\.0 outside'):
        ROBOT.forward_dynamics(np.tile(q, (2, 1)), np.tile(big, (2, 1)), np.zeros((2, 4)))
    wrench = np.zeros(6)
    wrench[2] = -1e7
    with pytest.raises(ValueError, match=r'^wrench\[2\]: -10000000\.0 outside \[-1e\+06, '
                                         r'1e\+06\] N or N\.m$'):
        ROBOT.motor_torques(q, z, z, wrench=wrench)
    with pytest.raises(ValueError, match=r'^wrench\[0, 2\]: -10000000\.0 outside'):
        ROBOT.motor_torques(np.tile(q, (2, 1)), np.zeros((2, 4)), np.zeros((2, 4)),
                            wrench=np.tile(wrench, (2, 1)))


def test_dynamics_at_the_bound_stays_finite():
    # the largest state accepted: every product of the dynamics stays finite (qd^2 = 1e12);
    # each value inside though the sum of their squares is above 1e12 (no false refusal)
    q = np.array([0.0, -1.5, -3.0, 0.0])
    v = np.full(4, 1e6)
    tau = ROBOT.motor_torques(q, v, v)
    assert np.isfinite(tau).all()
    assert np.isfinite(ROBOT.forward_dynamics(q, v, np.full(4, 1e6))).all()


# ----------------------------------------------------------------- trajectory planners
def test_planners_refuse_values_beyond_the_bound():
    limits = KinematicLimits.from_description(ROBOT.description)
    home = np.array(ROBOT.home)
    far = home.copy()
    far[3] = 5e6
    res = plan_quintic(home, far, limits)
    assert res.reason == 'invalid_input'
    assert res.message == 'q_goal[3] (joint4): 5000000.0 outside [-1e+06, 1e+06] rad'
    fast = MotionState(home, np.array([0.0, 3e6, 0.0, 0.0]), np.zeros(4))
    res = plan_jerk_limited(fast, home, limits)
    assert res.reason == 'invalid_input'
    assert res.message == 'start.qd[1] (joint2): 3000000.0 outside [-1e+06, 1e+06] rad/s'


# ----------------------------------------------------------------- absurd limits at load
def test_absurd_limit_refused_at_load_and_ik_stays_bounded():
    # +-1e308 made ik_node's warm-up (one ik at home) loop for ever; refused at load now
    data = copy.deepcopy(RAW)
    data['limits']['joint4']['position'] = [-1e308, 1e308]
    with pytest.raises(ConfigError, match=r'^limits\.joint4\.position\[0\]: -1e\+308 outside '
                                          r'the range \[-1e\+06, 1e\+06\] rad$'):
        parse_description(data)
    # the widest window allowed (two turns on every joint) keeps the ik answer small and fast
    for joint in ('joint1', 'joint4'):
        data = copy.deepcopy(RAW)
        lo, hi = data['limits'][joint]['position']
        mid = 0.5 * (lo + hi)
        data['limits'][joint]['position'] = [mid - 2 * math.pi, mid + 2 * math.pi]
        from parabot_model.robot import Robot
        robot = Robot(parse_description(data))
        t0 = time.monotonic()
        res = robot.ik(robot.fk(robot.home))
        assert time.monotonic() - t0 < 1.0
        assert res.success and 1 <= len(res.solutions) <= 81


def _magnitudes(rng, n):
    """
    Return n random values of every magnitude and sign, some of them non-finite.

    n values over every scale a double holds, both signs, with NaN and +-inf among them.
    """
    v = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-300, 308, n)
    v[rng.random(n) < 0.05] = math.nan
    v[rng.random(n) < 0.05] = math.inf
    v[rng.random(n) < 0.05] = -math.inf
    small = rng.random(n) < 0.3                           # and ordinary values
    v[small] = rng.uniform(-4.0, 4.0, int(small.sum()))
    return v


def test_ik_fuzz_with_huge_and_non_finite_values():
    # 3000 scalar requests (position only and full pose, seeds and positions over every
    # magnitude, NaN / inf): each answered at once, a failure with a reason and a message, or a
    # success whose solutions lie within the YAML limits and reach the target (fk)
    from parabot_model.ik import REASONS
    rng = np.random.default_rng(1616)
    t0 = time.monotonic()
    n_ok = 0
    for i in range(3000):
        seed = np.array(ROBOT.home)
        k = rng.integers(4)
        seed[k] = _magnitudes(rng, 1)[0]
        if rng.random() < 0.5:
            target = np.array(TARGET)
            target[rng.integers(3)] = _magnitudes(rng, 1)[0] if rng.random() < 0.3 else 0.3
            position_only = True
        else:
            target = ROBOT.fk([rng.uniform(-2.9, 2.9), rng.uniform(-2.7, -0.4),
                               rng.uniform(-4.3, -2.1), rng.uniform(-4.7, 4.7)])
            if rng.random() < 0.3:
                target[rng.integers(3), rng.integers(4)] = _magnitudes(rng, 1)[0]
            position_only = False
        res = ROBOT.ik(target, seed=seed, position_only=position_only)
        assert res.reason in REASONS
        if res.success:
            n_ok += 1
            for q in res.solutions:
                assert _within_yaml_limits(q), (seed, target, q)
            p = target if position_only else target[:3, 3]
            np.testing.assert_allclose(ROBOT.fk(res.solutions[0])[:3, 3], p, atol=1e-9)
        else:
            assert res.message, (seed, target, res.reason)
    assert n_ok > 300                                     # the fuzz reaches the solver too
    assert time.monotonic() - t0 < 60.0                   # well under 1 s on a quiet machine
    # the batch solver on the same kind of rows: per-row seeds, NaN / inf / huge values
    n = 2000
    Q = np.column_stack([rng.uniform(-2.9, 2.9, n), rng.uniform(-2.7, -0.4, n),
                         rng.uniform(-4.3, -2.1, n), rng.uniform(-4.7, 4.7, n)])
    T = ROBOT.fk(Q)
    seeds = np.tile(np.array(ROBOT.home), (n, 1))
    seeds[np.arange(n), rng.integers(0, 4, n)] = _magnitudes(rng, n)
    res = ROBOT.ik(T, seed=seeds)
    bad_seed = ~(np.abs(seeds) <= ANGLE_BOUND_RAD).all(axis=1)
    assert (res.reason[bad_seed] == 'invalid_input').all()
    assert res.success[~bad_seed].mean() > 0.5
    for q in res.q[res.success]:
        assert _within_yaml_limits(q)


def test_kinematics_and_dynamics_fuzz_refuse_exactly_the_out_of_range_values():
    # one entry of q, qd, qdd or tau from every magnitude: refused (ValueError naming it) iff
    # it is NaN / inf or beyond its bound (1e6 rad for q, 1e6 SI for the others), else the
    # results are finite
    rng = np.random.default_rng(1617)
    q0 = np.array([0.3, -1.2, -3.0, 0.5])
    values = _magnitudes(rng, 1500)
    for i, v in enumerate(values):
        field = ('q', 'qd', 'qdd', 'tau')[i % 4]
        args = {'q': q0.copy(), 'qd': np.zeros(4), 'qdd': np.zeros(4), 'tau': np.zeros(4)}
        k = int(rng.integers(4))
        args[field][k] = v
        refused = not abs(v) <= 1e6
        calls = [lambda a: ROBOT.motor_torques(a['q'], a['qd'], a['qdd']),
                 lambda a: ROBOT.forward_dynamics(a['q'], a['qd'], a['tau'])]
        if field == 'q':
            calls += [lambda a: ROBOT.fk(a['q']), lambda a: ROBOT.jacobian(a['q'])]
        for call in calls:
            if (field, call) in (('qdd', calls[1]), ('tau', calls[0])):
                continue                                  # that call does not take the field
            if refused:
                with pytest.raises(ValueError, match=rf'^{field}\[{k}\] \({MOTOR_JOINTS[k]}\): '):
                    call(args)
            else:
                assert np.isfinite(call(args)).all(), (field, k, v)
