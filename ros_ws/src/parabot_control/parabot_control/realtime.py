"""
Real-time helpers: SCHED_FIFO for a thread and a periodic loop with absolute deadlines.

Real-time helpers in one place: SCHED_FIFO for a thread (`set_fifo`, `set_fifo_all_threads`)
and a periodic loop on its own thread with absolute deadlines (`DeadlineLoop`, no drift), for
1 kHz streams.

Why not an rclpy timer: under `executor.spin()` an rclpy timer at 1 ms runs ~18 % of its
periods late by more than half a period on this machine (issue 5; benchmarks/RESULTS.md), because
the executor rebuilds its wait set and dispatches in Python between wake-ups. Here deadline k is
``t0 + k * period`` from one fixed start (errors never accumulate: no drift of the mean period);
the thread sleeps with `time.sleep` until ``busy_wait_s`` before the deadline, then busy-waits
the rest (the kernel's sleep overshoot, ~50-100 us, would otherwise be added to every period).
A period that is missed entirely (the callback, or the machine, took longer than a period) is
skipped rather than caught up in a burst; skips are counted.

On a loaded machine a normal-priority thread waits for a CPU for milliseconds: with
``priority > 0`` the loop thread (only it) asks for SCHED_FIFO at that priority, as ros2_control's
controller manager does; if the system refuses (no CAP_SYS_NICE / rtprio limit) it runs at normal
priority and `realtime_error` says why.
"""

import os
import threading
import time

import numpy as np


def set_fifo(priority, tid=0) -> str:
    """
    Set SCHED_FIFO at `priority` (1..99) for thread `tid` (0: the calling thread).

    SCHED_FIFO at `priority` (1..99) for thread `tid` (0: the calling thread); a priority
    <= 0 leaves normal scheduling. Returns '' when set (or not asked), else why the system
    refused (no CAP_SYS_NICE, an rtprio limit): the caller says so and runs at normal
    priority. The one place where parabot asks for real-time scheduling.
    """
    priority = int(priority)
    if priority <= 0:
        return ''
    try:
        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError, ValueError) as exc:   # PermissionError: not allowed here
        return f'SCHED_FIFO priority {priority} refused: {exc}'
    return ''


def set_fifo_all_threads(priority) -> str:
    """
    Set SCHED_FIFO at `priority` for every thread of this process still at normal scheduling.

    `set_fifo(priority)` for every thread of this process still at normal scheduling
    (executor, DDS, logging; as if started with `chrt -f`), so that a normal-priority lock
    holder cannot stall a real-time thread (priority inversion). Threads created later inherit
    the policy of the thread that creates them. Returns '' or the last refusal.
    """
    if int(priority) <= 0:
        return ''
    try:
        tids = [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        tids = [0]
    refused = ''
    for tid in tids:
        try:
            if os.sched_getscheduler(tid) != os.SCHED_OTHER:
                continue
        except ProcessLookupError:
            continue              # the thread ended meanwhile
        except OSError as exc:
            refused = str(exc)
            continue
        refused = set_fifo(priority, tid) or refused
    return refused


class DeadlineLoop:
    """
    Call ``callback(k, deadline_s)`` every ``period_s`` on a dedicated daemon thread.

    ``deadline_s`` is on the `time.perf_counter` clock. `stats()` gives the count of ticks,
    of ticks that started late by more than half a period, and of skipped periods; with
    ``record=N`` the start time of the first N callbacks is kept (`wake_times()`).
    """

    def __init__(self, period_s, callback, busy_wait_s=1e-4, name='deadline_loop',
                 on_error=None, record=0, priority=0):
        if not period_s > 0.0:
            raise ValueError(f'period_s: must be > 0, got {period_s!r}')
        self.period_s = float(period_s)
        self.busy_wait_s = max(0.0, float(busy_wait_s))
        self._callback = callback
        self._on_error = on_error
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._record = np.full(int(record), np.nan)
        self.ticks = 0
        self.late = 0          # ticks started more than period/2 after their deadline
        self.skipped = 0       # periods skipped because the loop was more than a period late
        self.max_late_s = 0.0
        self.slow_callbacks = 0    # callbacks that took more than half a period
        self.max_callback_s = 0.0
        self.priority = int(priority)
        self.realtime_error = ''   # why SCHED_FIFO could not be set ('' = set, or not asked)
        self._started = threading.Event()
        self._tick = threading.Condition()

    def start(self):
        """Start the thread; returns once it runs (and has set its scheduling policy)."""
        self._thread.start()
        self._started.wait(2.0)
        return self

    def wait_for_tick(self, timeout_s=None) -> bool:
        """
        Block until the loop has finished its next callback (False on timeout).

        Work that holds the GIL for a while without releasing it (converting a big message in
        `publish`) is best started right after a tick: it then has a whole period.
        """
        if not self._thread.is_alive():
            return False
        with self._tick:
            return self._tick.wait(timeout_s if timeout_s is not None else 2 * self.period_s)

    @property
    def realtime(self) -> bool:
        return self.priority > 0 and not self.realtime_error

    def stop(self, timeout_s=2.0):
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def stats(self) -> dict:
        return {'ticks': self.ticks, 'late': self.late, 'skipped': self.skipped,
                'max_late_s': self.max_late_s, 'slow_callbacks': self.slow_callbacks,
                'max_callback_s': self.max_callback_s}

    def wake_times(self):
        n = min(self.ticks, self._record.size)
        return self._record[:n].copy()

    def _set_priority(self):
        self.realtime_error = set_fifo(self.priority)

    def _run(self):
        self._set_priority()
        self._started.set()
        period, busy = self.period_s, self.busy_wait_s
        clock = time.perf_counter
        t0 = clock() + period
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * period
            remaining = deadline - clock()
            if remaining > busy:
                time.sleep(remaining - busy)
            while clock() < deadline:
                pass
            now = clock()
            late = now - deadline
            if late > period:                       # missed whole periods: skip, no burst
                k_now = int(late // period)
                self.skipped += k_now
                k += k_now
                deadline = t0 + k * period
                late = now - deadline
            if late > 0.5 * period:
                self.late += 1
            if late > self.max_late_s:
                self.max_late_s = late
            if self.ticks < self._record.size:
                self._record[self.ticks] = now
            self.ticks += 1
            try:
                self._callback(k, deadline)
            except Exception as exc:  # the stream must not die of one bad tick
                if self._on_error is not None:
                    self._on_error(exc)
            with self._tick:
                self._tick.notify_all()
            spent = clock() - now
            if spent > 0.5 * period:
                self.slow_callbacks += 1
            if spent > self.max_callback_s:
                self.max_callback_s = spent
            k += 1
