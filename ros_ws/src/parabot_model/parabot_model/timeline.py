"""
The reference timeline of the motor joints: which plan applies at which time, pure Python.

A :class:`Timeline` holds an immutable tuple of :class:`Segment` (a plan and the clock time it
starts at), replaced whole when a plan is installed; :meth:`Timeline.state_at` reads one
snapshot without a lock, so a 1 kHz reference thread never waits for an installing thread.

Any plan can be installed: an object with ``duration_s``, ``q_goal`` and ``evaluate(t)`` that
gives the :class:`~parabot_model.trajectory.MotionState` at t s from its start and rest at
``q_goal`` from ``duration_s`` on (the quintic, ruckig, hold and sampled plans of
:mod:`parabot_model.trajectory`, or a planner's own).

Installing (:meth:`Timeline.install`) is a preemption from the state the timeline will be in
at the new plan's start: the plan is made from that state (``make_plan(state)``), so a
jerk-limited plan continues position, velocity and acceleration. The start lies
``start_lead_s`` ahead of the clock to leave time for planning; the retry rule: if planning
overran the start (less than ``guard_s`` left), the plan is redone from a later start with
twice the time planning took added to the lead, up to ``max_attempts`` times; when the
timeline is at rest by the start, the start is simply pushed back (the state does not change).
Plans carry an owner (a goal) and an order (its arrival): an older goal never replaces one
installed after it (REASON_SUPERSEDED). A plan that fails to install leaves the timeline
untouched. :meth:`Timeline.brake` replaces an owner's plan by a stop within the limits.
"""

from dataclasses import dataclass
import threading
from typing import Any, Callable, Optional, Tuple

from numpy.typing import ArrayLike

from .description import RobotDescription
from .trajectory import check_path, HoldPlan, KinematicLimits, MotionState, PlanResult, \
    REASON_PLANNER, stop_plan

NS = 1_000_000_000
REASON_SUPERSEDED = 'superseded'     # a goal that arrived later was installed first
MAX_ATTEMPTS = 6


@dataclass(frozen=True)
class Segment:
    """A plan on the timeline: it applies from start_ns (the timeline's clock) on."""

    start_ns: int
    plan: object
    owner: object = None

    @property
    def end_ns(self) -> int:
        return self.start_ns + int(round(self.plan.duration_s * NS))


@dataclass(frozen=True)
class Installed:
    """
    What install() or brake() did.

    The planner's result and, on success, the segment's start and end times (clock ns).
    """

    result: PlanResult
    start_ns: int = 0
    end_ns: int = 0

    @property
    def success(self) -> bool:
        return self.result.success


def progress(start_ns: int, end_ns: int, t_ns: int) -> Tuple[float, float]:
    """(fraction of the segment done in [0, 1], time left in s) at t_ns."""
    span = max(end_ns - start_ns, 1)
    done = min(1.0, max(0.0, (t_ns - start_ns) / span))
    return done, max(0, end_ns - t_ns) / NS


class Timeline:
    """The reference timeline (module docstring); thread-safe as described there."""

    def __init__(self, desc: RobotDescription, q_rest: ArrayLike, clock_ns: Callable[[], int],
                 start_lead_s: float = 0.02, guard_s: float = 0.008,
                 max_attempts: int = MAX_ATTEMPTS) -> None:
        self._desc = desc
        self._stop_limits = KinematicLimits.from_description(desc)
        self._clock_ns = clock_ns
        self._lead_ns = int(round(float(start_lead_s) * NS))
        self._guard_ns = int(round(float(guard_s) * NS))
        self._max_attempts = int(max_attempts)
        self._lock = threading.Lock()           # one installer at a time
        self._segments = (Segment(0, HoldPlan(q_rest)),)
        self._owner = None                       # owner of the last segment
        self._order = None                       # its order
        self._changed = threading.Condition()   # notified on every change (and by notify())
        self._version = 0

    # --- reading (any thread, no lock) -----------------------------------------------------
    @property
    def segments(self) -> Tuple[Segment, ...]:
        return self._segments

    def now_ns(self) -> int:
        return self._clock_ns()

    @staticmethod
    def _state_in(segments, t_ns) -> MotionState:
        seg = segments[0]
        for s in segments[1:]:
            if s.start_ns <= t_ns:
                seg = s
        return seg.plan.evaluate((t_ns - seg.start_ns) / NS)

    def state_at(self, t_ns: int) -> MotionState:
        """Return the reference state at clock time t_ns (on the current snapshot)."""
        return self._state_in(self._segments, t_ns)

    def state(self) -> MotionState:
        return self.state_at(self._clock_ns())

    @property
    def end_ns(self) -> int:
        """When the last plan ends (the timeline is at rest from then on)."""
        return self._segments[-1].end_ns

    def is_active(self, owner: Any) -> bool:
        """Return True while owner's plan is the last on the timeline."""
        return owner is not None and self._owner is owner

    # --- waiting ----------------------------------------------------------------------------
    def wait(self, timeout_s: float, version: Optional[int] = None) -> int:
        """
        Block until the timeline changes (or notify()) after `version`, at most timeout_s.

        Returns the current version (pass it to the next call).
        """
        with self._changed:
            if version is None or version == self._version:
                self._changed.wait(max(0.0, timeout_s))
            return self._version

    def notify(self) -> None:
        """Wake every wait() (something else a waiter watches changed, e.g. a cancel)."""
        with self._changed:
            self._version += 1
            self._changed.notify_all()

    # --- changing (serialised) --------------------------------------------------------------
    def install(self, make_plan: Callable[[MotionState], PlanResult], owner: Any = None,
                order: Any = None) -> Installed:
        """
        Plan from the state at the start time and put the plan on the timeline.

        make_plan(start_state) -> PlanResult (called under the install lock). `order` (any
        comparable, e.g. a goal's arrival count): a plan older than the last installed one is
        not installed (REASON_SUPERSEDED). On failure the timeline is untouched.
        """
        with self._lock:
            if order is not None and self._order is not None and order < self._order:
                return Installed(PlanResult(False, REASON_SUPERSEDED,
                                            'superseded by a newer goal'))
            return self._install(make_plan, owner, order)

    def _install(self, make_plan, owner, order) -> Installed:
        lead_ns = self._lead_ns
        for _ in range(self._max_attempts):
            t0 = self._clock_ns()
            start_ns = t0 + lead_ns
            segments = self._segments
            res = make_plan(self._state_in(segments, start_ns))
            if not res.success:
                return Installed(res)
            t1 = self._clock_ns()
            settled = segments[-1].end_ns <= start_ns   # the state stays put from there on
            if t1 + self._guard_ns > start_ns and settled:
                start_ns = t1 + self._guard_ns
            if t1 + self._guard_ns <= start_ns:
                # keep what applies before start_ns: the segment running now and any pending
                # one that starts before start_ns (the start state came from it)
                keep = [s for s in segments if s.start_ns <= start_ns]
                first = max([i for i, s in enumerate(keep) if s.start_ns <= t1] or [0])
                seg = Segment(start_ns, res.plan, owner)
                self._segments = tuple(keep[first:]) + (seg,)
                self._owner = owner
                if order is not None:
                    self._order = order
                self.notify()
                return Installed(res, start_ns, seg.end_ns)
            lead_ns = 2 * (t1 - t0) + lead_ns
        return Installed(PlanResult(False, REASON_PLANNER,
                                    'planning kept overrunning its start time'))

    def brake(self, owner: Any) -> Optional[Installed]:
        """
        Replace owner's plan by a stop as fast as the limits allow.

        Only if it is still the active one (else None). A stop that would leave the joint limits
        or the parallelogram range is not installed (the result says why; the plan goes on).
        """
        def make_stop(state):
            if state.is_at_rest():
                return PlanResult(True, '', '', HoldPlan(state.q))
            res = stop_plan(state, self._stop_limits)
            if res.success:
                reason, message = check_path(self._desc, res.plan)
                if reason:
                    return PlanResult(False, reason, message)
            return res
        with self._lock:
            if not self.is_active(owner):
                return None
            return self._install(make_stop, owner, self._order)
