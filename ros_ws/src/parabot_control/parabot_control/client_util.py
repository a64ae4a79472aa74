"""
Client-side helpers: service calls and action goals that spin with `spin_once`.

In rclpy 7.1.6 `spin_until_future_complete` adds 10-20 ms to a round trip (its wait set is
rebuilt with a guard timer each call); a `spin_once` loop on the caller's executor answers in
well under a millisecond. Examples and tests use these helpers.
"""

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
