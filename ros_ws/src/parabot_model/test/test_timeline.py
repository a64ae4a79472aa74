"""
The reference timeline without DDS: install, preemption storms, brake, the retry rule.

A fake clock (ns) stands for the node's clock; planning time is simulated by advancing it
inside make_plan. Continuity bounds come from the limits (between samples dt apart a position
moves at most v_max dt, a velocity a_max dt, a jerk-limited acceleration j_max dt), progress
and durations from hand calculation, not from the timeline's own output.
"""

import math
import threading
import time

import numpy as np
from parabot_model import load_robot
from parabot_model import timeline as tl
from parabot_model import trajectory as tj
import pytest

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
MOTORS = ROBOT.motor_joints
LO = np.array([DESC.limits[j].lower for j in MOTORS])
HI = np.array([DESC.limits[j].upper for j in MOTORS])
V = np.array([DESC.limits[j].velocity for j in MOTORS])
A = np.array([DESC.limits[j].acceleration for j in MOTORS])
J = np.array([DESC.limits[j].jerk for j in MOTORS])
PSI_MIN, PSI_MAX = DESC.parallelogram_range
MS = 1_000_000
LEAD_NS = 20 * MS
GUARD_NS = 8 * MS
REL = 1e-9      # relative slack on the limits (rounding)


class Clock:
    def __init__(self, t_ns=0):
        self.t_ns = t_ns

    def __call__(self):
        return self.t_ns


def make_timeline(clock):
    return tl.Timeline(DESC, HOME, clock, start_lead_s=LEAD_NS / 1e9, guard_s=GUARD_NS / 1e9)


def planner(goal, profile='jerk_limited', speed_scale=1.0):
    def make_plan(state):
        return tj.plan_move(DESC, state, goal, profile, speed_scale)
    return make_plan


def valid_target(rng):
    while True:
        q = HOME + rng.uniform(-1.0, 1.0, 4) * [1.2, 0.45, 0.45, 2.5]
        psi = q[1] - q[2]
        if np.all(q > LO) and np.all(q < HI) and PSI_MIN < psi < PSI_MAX:
            return q


def states(timeline, t_ns):
    out = [timeline.state_at(int(t)) for t in t_ns]
    return (np.array([s.q for s in out]), np.array([s.qd for s in out]),
            np.array([s.qdd for s in out]))


def assert_within_limits_and_continuous(q, qd, qdd, dt, jerk_limited):
    assert np.all(q >= LO - 1e-9) and np.all(q <= HI + 1e-9)
    psi = q[:, 1] - q[:, 2]
    assert np.all(psi >= PSI_MIN - 1e-9) and np.all(psi <= PSI_MAX + 1e-9)
    assert np.all(np.abs(qd) <= V * (1 + REL)), np.max(np.abs(qd) / V)
    assert np.all(np.abs(qdd) <= A * (1 + REL)), np.max(np.abs(qdd) / A)
    assert np.all(np.abs(np.diff(q, axis=0)) <= V * dt * (1 + REL) + 1e-12)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= A * dt * (1 + REL) + 1e-12)
    if jerk_limited:
        worst = np.max(np.abs(np.diff(qdd, axis=0)) / (J * dt))
        assert worst <= 1 + 1e-6, worst


def test_install_from_rest_progress_and_time_left_by_hand():
    clock = Clock(5 * 10**9)
    timeline = make_timeline(clock)
    goal = HOME + [0.0, 1.0, 0.0, 0.0]
    done = timeline.install(planner(goal, 'quintic'), owner='a')
    assert done.success
    # joint2 (a = 5 rad/s^2) moves 1 rad: T = sqrt(10 / (sqrt(3) * 5)) = 1.07457 s, the plan
    # starts start_lead_s after the clock
    T = math.sqrt(10.0 / (math.sqrt(3.0) * 5.0))
    assert done.start_ns == clock.t_ns + LEAD_NS
    assert done.end_ns == done.start_ns + round(T * 1e9)
    assert timeline.is_active('a') and not timeline.is_active('b')
    np.testing.assert_array_equal(timeline.state_at(done.start_ns - 1).q, HOME)
    mid = timeline.state_at(done.start_ns + round(T * 1e9 / 2))
    np.testing.assert_allclose(mid.q, HOME + [0.0, 0.5, 0.0, 0.0], atol=1e-9)   # r(1/2) = 1/2
    assert mid.qd[1] == pytest.approx(15.0 / 8.0 / T, rel=1e-6)                 # eq. 4.46
    progress, left = tl.progress(done.start_ns, done.end_ns,
                                 done.start_ns + round(0.25 * T * 1e9))
    assert progress == pytest.approx(0.25, abs=1e-9) and left == pytest.approx(0.75 * T, 1e-9)
    assert tl.progress(done.start_ns, done.end_ns, done.start_ns - MS) == (
        0.0, pytest.approx(T + 1e-3, abs=1e-9))
    assert tl.progress(done.start_ns, done.end_ns, done.end_ns + MS) == (1.0, 0.0)
    end = timeline.state_at(done.end_ns + 1)
    np.testing.assert_array_equal(end.q, goal)
    assert end.is_at_rest()


@pytest.mark.parametrize('profiles', [('jerk_limited',), ('jerk_limited', 'quintic')])
def test_preemption_storm_continuous_and_within_limits(profiles):
    """
    Check that a storm of preemptions keeps the reference continuous and within the limits.

    300 preemptions at random moments (planning 0-30 ms of clock time, beyond the lead
    sometimes: the retry rule), random targets and speed scales, sampled at 1 kHz by a stream
    that keeps running while planning (as the node's reference thread does).
    """
    rng = np.random.default_rng(7)
    clock = Clock()
    timeline = make_timeline(clock)
    t_samples, q, qd, qdd = [], [], [], []
    installed = failed = 0

    def tick():
        clock.t_ns += MS
        st = timeline.state_at(clock.t_ns)
        t_samples.append(clock.t_ns)
        q.append(st.q), qd.append(st.qd), qdd.append(st.qdd)

    for k in range(300):
        for _ in range(int(rng.integers(5, 120))):     # 5-120 ms between goals
            tick()
        goal, scale = valid_target(rng), rng.uniform(0.3, 1.0)
        profile = profiles[k % len(profiles)]
        planning_ms = int(rng.integers(0, 31))

        def make_plan(state):
            for _ in range(planning_ms):      # the stream runs on while this one plans
                tick()
            return tj.plan_move(DESC, state, goal, profile, scale)
        done = timeline.install(make_plan, owner=k, order=k)
        if done.success:
            installed += 1
            assert done.start_ns >= clock.t_ns + GUARD_NS
        else:
            failed += 1
            assert done.result.reason in (tj.REASON_PARALLELOGRAM, tj.REASON_JOINT_LIMITS,
                                          tj.REASON_PLANNER), done.result.message
        assert len(timeline.segments) <= 3       # running + pending + new: never grows
    assert np.all(np.diff(t_samples) == MS)
    assert_within_limits_and_continuous(np.array(q), np.array(qd), np.array(qdd), 1e-3,
                                        jerk_limited=profiles == ('jerk_limited',))
    assert installed >= 200, (installed, failed)
    assert np.max(np.abs(np.array(qd))) > 0.5    # it really moved


def test_retry_rule_replans_from_the_later_start():
    clock = Clock()
    timeline = make_timeline(clock)
    first = timeline.install(planner(HOME + [1.5, 0.5, -0.5, 3.0]), owner='a')
    clock.t_ns = first.start_ns + 300 * MS          # moving fast now
    calls = []

    def slow_once(state):
        calls.append((clock.t_ns, state))
        if len(calls) == 1:
            clock.t_ns += 50 * MS                     # overran the 20 ms lead
        return tj.plan_move(DESC, state, HOME, 'jerk_limited')
    old = timeline.segments
    done = timeline.install(slow_once, owner='b')
    assert done.success and len(calls) == 2
    # the second attempt: lead 20 ms + 2 x 50 ms, from the state the old plan has then
    assert done.start_ns == calls[1][0] + LEAD_NS + 2 * 50 * MS
    expect = tl.Timeline._state_in(old, done.start_ns)
    got = done.result.plan.evaluate(0.0)
    np.testing.assert_allclose(got.q, expect.q, atol=1e-12)
    np.testing.assert_allclose(got.qd, expect.qd, atol=1e-12)
    np.testing.assert_allclose(got.qdd, expect.qdd, atol=1e-12)


def test_retry_rule_gives_up_and_leaves_the_timeline_untouched():
    clock = Clock()
    timeline = make_timeline(clock)
    # a slow 600 s move: still moving however long planning takes here
    first = timeline.install(lambda st: tj.plan_move(DESC, st, HOME + [1.5, 0.5, -0.5, 3.0],
                                                     'jerk_limited', duration_s=600.0), 'a')
    clock.t_ns = first.start_ns + 100 * MS
    old = timeline.segments
    attempts = []

    def always_late(state):
        # planning takes 0.1 s x 3^n: each attempt overruns its lead (0.02, 0.22, 2.02,
        # 7.42, 23.6, 72.2 s: lead + 2 x the last planning time)
        attempts.append(1)
        clock.t_ns += 10 ** 8 * 3 ** len(attempts)
        return tj.plan_move(DESC, state, HOME, 'jerk_limited')
    done = timeline.install(always_late, owner='b')
    assert not done.success and done.result.reason == tj.REASON_PLANNER
    assert 'overrunning' in done.result.message and len(attempts) == tl.MAX_ATTEMPTS
    assert timeline.segments is old and timeline.is_active('a')


def test_overrun_at_rest_just_starts_later():
    clock = Clock()
    timeline = make_timeline(clock)
    calls = []

    def slow(state):
        calls.append(state)
        clock.t_ns += 100 * MS
        return tj.plan_move(DESC, state, HOME + [0.3, 0, 0, 0], 'quintic')
    done = timeline.install(slow, owner='a')
    assert done.success and len(calls) == 1          # at rest: the start state is the same
    assert done.start_ns == clock.t_ns + GUARD_NS


def test_failed_plan_leaves_the_running_one_untouched():
    clock = Clock()
    timeline = make_timeline(clock)
    first = timeline.install(planner(HOME + [1.0, 0.3, -0.3, 2.0]), owner='a', order=1)
    clock.t_ns = first.start_ns + 200 * MS
    old = timeline.segments
    before = timeline.state_at(clock.t_ns + 100 * MS)
    bad = timeline.install(planner(HOME + [0.0, 2.0, 0.0, 0.0]), owner='b', order=2)
    assert not bad.success and bad.result.reason == tj.REASON_JOINT_LIMITS
    assert timeline.segments is old and timeline.is_active('a')
    after = timeline.state_at(clock.t_ns + 100 * MS)
    np.testing.assert_array_equal(after.q, before.q)
    # an older goal than the running one is not installed either
    late = timeline.install(planner(HOME), owner='c', order=0)
    assert late.result.reason == tl.REASON_SUPERSEDED and timeline.segments is old


def test_cancel_during_a_move_brakes_to_rest_within_the_limits():
    clock = Clock()
    timeline = make_timeline(clock)
    target = HOME + [1.5, 0.0, 0.0, 3.0]
    first = timeline.install(planner(target), owner='a')
    clock.t_ns = first.start_ns + 400 * MS
    moving = timeline.state_at(clock.t_ns + LEAD_NS)
    assert np.max(np.abs(moving.qd)) > 1.0
    assert timeline.brake('someone else') is None
    stop = timeline.brake('a')
    assert stop.success and timeline.is_active('a')
    t = np.arange(first.start_ns, stop.end_ns + 50 * MS, MS)
    q, qd, qdd = states(timeline, t)
    assert_within_limits_and_continuous(q, qd, qdd, 1e-3, jerk_limited=True)
    after = t >= stop.start_ns
    # braking never reverses a joint and ends at rest short of the target
    assert np.all(qd[after] * np.sign(moving.qd) >= -1e-9)
    assert np.all(qd[-1] == 0.0) and abs(q[-1, 0] - target[0]) > 0.1
    # braking again at rest holds still
    clock.t_ns = stop.end_ns + MS
    hold = timeline.brake('a')
    assert hold.success and hold.result.plan.duration_s == 0.0


def test_any_plan_with_evaluate_can_be_installed():
    """
    Check that any plan with evaluate, here a sampled plan, can be installed on the timeline.

    A sampled plan (what time-optimal or Cartesian planners produce) on the timeline: made
    from samples of a quintic it reproduces the quintic between its samples (a polynomial of
    degree 5 is its own quintic Hermite interpolant).
    """
    clock = Clock()
    timeline = make_timeline(clock)
    quintic = tj.QuinticPlan(HOME, HOME + [0.6, 0.2, -0.2, 1.0], 1.2)
    smp = tj.sample(quintic, 25)

    def make_plan(state):
        return tj.PlanResult(True, '', '', tj.SampledPlan(smp.t, smp.q, smp.qd, smp.qdd))
    done = timeline.install(make_plan, owner='s')
    assert done.success
    for frac in (0.013, 0.37, 0.5, 0.91):
        t = frac * 1.2
        got = timeline.state_at(done.start_ns + round(t * 1e9))
        want = quintic.evaluate(round(t * 1e9) / 1e9)
        np.testing.assert_allclose(got.q, want.q, atol=1e-12)
        np.testing.assert_allclose(got.qd, want.qd, atol=1e-9)
        np.testing.assert_allclose(got.qdd, want.qdd, atol=1e-6)


def test_readers_never_wait_for_an_installer_and_wait_wakes():
    """
    Check that readers never wait for an installer and that wait() wakes on the install.

    While make_plan runs (the install lock held) another thread still reads states (as the
    reference thread does: no lock on reading); wait() in a third thread wakes on the install.
    """
    timeline = tl.Timeline(DESC, HOME, time.monotonic_ns, start_lead_s=0.05, guard_s=0.002)
    read = threading.Event()
    states_read = []

    def reader():
        for _ in range(100):
            states_read.append(timeline.state())
        read.set()

    def make_plan(state):
        thread = threading.Thread(target=reader)
        thread.start()
        ok = read.wait(5.0)          # a reader needing the lock would never get here
        thread.join(5.0)
        assert ok, 'a reader waited for the installer'
        return tj.plan_move(DESC, state, HOME + [0.2, 0.1, -0.1, 0.3], 'jerk_limited')
    version = timeline.wait(0.0)
    woke = []
    waiter = threading.Thread(target=lambda: woke.append(timeline.wait(5.0, version)))
    waiter.start()
    done = timeline.install(make_plan, owner='a', order=1)
    waiter.join(5.0)
    assert done.success and len(states_read) == 100
    assert all(np.array_equal(st.q, HOME) for st in states_read)
    assert woke and woke[0] != version
