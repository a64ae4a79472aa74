"""
Client-side helpers: service calls and action goals that spin with `spin_once`.

In rclpy 7.1.6 `spin_until_future_complete` adds 10-20 ms to a round trip (its wait set is
rebuilt with a guard timer each call); a `spin_once` loop on the caller's executor answers in
well under a millisecond. Examples and tests use these helpers.
"""

import queue
import threading
import time


def spin_until(executor, future, timeout_s: float):
    """Spin `executor` with spin_once until `future` is done or the timeout passes."""
    deadline = time.monotonic() + timeout_s
    while not future.done():
        left = deadline - time.monotonic()
        if left <= 0.0:
            return False
        executor.spin_once(timeout_sec=min(left, 0.05))
    return True


def call(executor, client, request, timeout_s: float = 5.0):
    """Call a service synchronously from a single-threaded program; None on timeout."""
    if not client.service_is_ready():
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                return None
            executor.spin_once(timeout_sec=0.05)
    future = client.call_async(request)
    if not spin_until(executor, future, timeout_s):
        client.remove_pending_request(future)
        return None
    return future.result()


class ExecutorThread:
    """
    Spins an executor in a thread with `spin_once` until stopped, then shuts it down.

    Two rclpy 7.1.6 races are kept out of a client (tests, examples) here:
    - `Thread(target=executor.spin)` + `executor.shutdown()` from another thread destroys the
      executor's guard condition while `spin()` may be building its wait set (AttributeError:
      'NoneType' object has no attribute 'handle' in the spin thread). The loop stops first;
      `shutdown()` comes after the join.
    - ActionClient.send_goal_async / get_result_async / cancel_goal_async called from one
      thread while another spins the client can lose the response (ros2/rclpy#1123: "Ignoring
      unexpected goal response", the future never completes). `call()` runs them in the spin
      thread, between two `spin_once`, so the request is registered before its response can
      be taken. Use it with a single-threaded executor for the client.
    """

    def __init__(self, executor, period_s: float = 0.01):
        self.executor = executor
        self._period_s = period_s
        self._stop = threading.Event()
        self._calls = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            while True:
                try:
                    fn, box, done = self._calls.get_nowait()
                except queue.Empty:
                    break
                try:
                    box.append(fn())
                except Exception as exc:   # handed to the caller
                    box.append(exc)
                done.set()
            self.executor.spin_once(timeout_sec=self._period_s)

    def call(self, fn, timeout_s=5.0):
        box, done = [], threading.Event()
        self._calls.put((fn, box, done))
        self.executor.wake()
        assert done.wait(timeout_s), 'the spin thread did not run the call'
        if isinstance(box[0], Exception):
            raise box[0]
        return box[0]

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)
        assert not self._thread.is_alive(), 'executor thread did not stop'
        self.executor.shutdown()


def joint_goal(q, profile: str = '', speed_scale: float = 0.0, duration_s: float = 0.0):
    """
    Return a Move goal to the motor angles q (joint1, joint2, joint5, joint4), in rad.

    profile '' / speed_scale 0 / duration 0 take trajectory_node's defaults (see Move.action).
    """
    from parabot_interfaces.action import Move

    from .conversions import joint_state_motors
    goal = Move.Goal()
    goal.target_type = Move.Goal.TARGET_JOINTS
    goal.joint_target = joint_state_motors(q)
    goal.profile = profile
    goal.speed_scale = float(speed_scale)
    goal.duration.sec = int(duration_s)
    goal.duration.nanosec = int(round((duration_s - int(duration_s)) * 1e9))
    return goal
