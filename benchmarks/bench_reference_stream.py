"""
Streaming /parabot/reference at 1 kHz: a deadline thread against a plain rclpy timer.

    scripts/with_env.sh python benchmarks/bench_reference_stream.py [--seconds 10] [--rate 1000]

Target (issue 5): at most 1 % of periods late by more than half a period, no drift of the mean
period. Three publishers, one after the other in the same run, each in its own process, each
received by a subscriber in ANOTHER process:

  timer    baseline: an rclpy timer at 1/rate under executor.spin() (SingleThreadedExecutor)
  thread   the same publisher on parabot_control.realtime.DeadlineLoop (absolute
           deadlines from a fixed start, time.sleep then ~100 us busy-wait), while a
           MultiThreadedExecutor spins the node in the main thread
  node     the real trajectory_node (rate_hz := rate), idle for the first half, then executing
           back-to-back Move goals sent by the subscriber process (action load)

--sub-priority N runs the subscriber at SCHED_FIFO N (a receiver at normal priority on a
loaded machine loses messages and sees late arrivals whatever the publisher does).
--goal-duration S makes the node case send goals of that duration (600, 3600: issue 16.3),
one every --goal-interval s, each preempting the last (the stream must keep its deadlines
while such goals are planned). --install DIR runs the trajectory_node of another tree's
ros_ws/install (e.g. <main checkout>/ros_ws/install, run from that tree's environment), with
that tree's config/trajectory_node.yaml: a baseline in the same run.

Each publisher evaluates a quintic plan at the sample time and publishes the one-point
JointTrajectory that trajectory_node publishes. Measured: the header stamps (the sample times)
received by the subscriber, the arrival times at the subscriber, and, for timer and thread,
the send-side callback start times. Per series: periods late > P/2 (interval > 1.5 P), samples
missing against rate x span, relative drift of the mean period, p99 of |period - P|.
"""

import argparse
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


# --- roles run in child processes ------------------------------------------------------------

def _callback_factory(pub, clock):
    from parabot_control.conversions import reference_msg
    from parabot_model import load_robot
    from parabot_model import trajectory as tj
    robot = load_robot()
    home = np.array(robot.home)
    plan = tj.QuinticPlan(home, home + [0.5, 0.2, -0.2, 1.0], 1.0)

    def publish():
        t_ns = clock.now().nanoseconds
        st = plan.evaluate((t_ns * 1e-9) % 2.0)
        pub.publish(reference_msg(st.q, st.qd, st.qdd, t_ns))
    return publish


def role_publisher(args):
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, \
        SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from trajectory_msgs.msg import JointTrajectory

    rclpy.init()
    node = rclpy.create_node(f'bench_{args.role}')
    pub = node.create_publisher(JointTrajectory, args.topic, QoSProfile(depth=10))
    publish = _callback_factory(pub, node.get_clock())
    send = np.full(int(args.seconds * args.rate * 3) + 1000, np.nan)
    count = [0]
    loop = None
    if args.role == 'timer':
        def on_timer():
            if count[0] < send.size:
                send[count[0]] = time.perf_counter()
            count[0] += 1
            publish()
        node.create_timer(1.0 / args.rate, on_timer)
        executor = SingleThreadedExecutor()
        if args.priority > 0:     # the whole (single-threaded) process at SCHED_FIFO
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
    else:
        from parabot_control.realtime import DeadlineLoop
        sys.setswitchinterval(5e-4)   # as trajectory_node does (gil_switch_interval_s)
        loop = DeadlineLoop(1.0 / args.rate, lambda k, d: publish(), 1e-4, record=send.size,
                            priority=args.priority)
        loop.start()
        print(f'deadline thread realtime: {loop.realtime} {loop.realtime_error}', flush=True)
        executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if loop is not None:
            loop.stop()
            times = loop.wake_times()
        else:
            times = send[:min(count[0], send.size)]
        np.save(args.out, times)
        node.destroy_node()
        rclpy.try_shutdown()


def role_subscriber(args):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from trajectory_msgs.msg import JointTrajectory

    if args.priority > 0:   # before the node exists: its DDS threads inherit the policy
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
    rclpy.init()
    node = rclpy.create_node('bench_stream_subscriber')
    n_max = int(args.seconds * args.rate * 2) + 1000
    stamps = np.zeros(n_max, dtype=np.int64)
    arrivals = np.zeros(n_max, dtype=np.int64)
    count = [0]

    def on_msg(msg):
        i = count[0]
        if i < n_max:
            arrivals[i] = time.time_ns()
            stamps[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            count[0] = i + 1
    node.create_subscription(JointTrajectory, args.topic, on_msg, QoSProfile(depth=100))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    goals = None
    if args.moves:
        goals = _MoveSender(node, args.goal_duration, args.goal_interval)
    t_end = None
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        if count[0] > 0 and t_end is None:
            t_end = time.monotonic() + args.seconds
            t_moves = time.monotonic() + args.seconds / 2
        if t_end is not None:
            if goals is not None and time.monotonic() >= t_moves:
                goals.step()
            if time.monotonic() >= t_end:
                break
    n = count[0]
    np.savez(args.out, stamps=stamps[:n], arrivals=arrivals[:n],
             goals=np.array(goals.sent if goals else 0))
    node.destroy_node()
    rclpy.try_shutdown()


class _MoveSender:
    """Back-to-back Move goals (alternating targets, jerk_limited and quintic)."""

    def __init__(self, node, duration_s=0.0, interval_s=1.0):
        from parabot_interfaces.action import Move
        from parabot_model import load_robot
        from rclpy.action import ActionClient
        self.Move = Move
        self.client = ActionClient(node, Move, '/parabot/move')
        home = np.array(load_robot().home)
        self.targets = [home + [0.6, 0.2, -0.2, 1.5], home]
        self.k = 0
        self.sent = 0
        self._send = None      # future of the goal request
        self._result = None    # future of the result
        self.duration_s = float(duration_s)   # > 0: long goals, one every interval_s
        self.interval_s = float(interval_s)
        self._next = 0.0

    def step(self):
        from parabot_control.conversions import joint_state_motors
        if self.duration_s > 0.0:
            if time.monotonic() < self._next or not self.client.server_is_ready():
                return
            self._next = time.monotonic() + self.interval_s
            self._send = None
            self._result = None
        if self._send is not None:
            if not self._send.done():
                return
            handle = self._send.result()
            self._send = None
            self._result = handle.get_result_async() if handle and handle.accepted else None
            return
        if self._result is not None and not self._result.done():
            return
        if not self.client.server_is_ready():
            return
        goal = self.Move.Goal()
        goal.target_type = self.Move.Goal.TARGET_JOINTS
        goal.joint_target = joint_state_motors(self.targets[self.k % 2])
        goal.profile = ('jerk_limited', 'quintic')[self.k % 2]
        goal.speed_scale = 1.0
        if self.duration_s > 0.0:
            goal.duration.sec = int(self.duration_s)
        self.k += 1
        self.sent += 1
        self._result = None
        self._send = self.client.send_goal_async(goal)


# --- the orchestrating parent ----------------------------------------------------------------

def stats(times_s, period_s):
    """
    Compute the timing of one series of sample times (s).

    Periods are counted on the publisher's grid (deadline k = t0 + k P; an rcl timer keeps such a
    grid too): a sample is late when it comes more than P/2 after its grid time; a grid period
    without a sample (skipped by the publisher, or lost on the way for receiver series) counts as
    late too.
    """
    t = np.asarray(times_s, dtype=float)
    t = t[np.isfinite(t)]
    t = t - t[0]
    P = period_s
    # the grid's phase: the densest cluster of t mod P (the on-time samples), then its low
    # edge; lateness is read in [-0.1 P, 0.9 P) (a publisher that skips late periods never
    # comes later than P; one between 0.9 P and P would be read as early: not seen here)
    hist, edges = np.histogram(t % P, bins=100, range=(0.0, P))
    phase = edges[np.argmax(hist)]
    resid = (t - phase + 0.25 * P) % P - 0.25 * P
    phase += np.percentile(resid, 1)
    resid = (t - phase + 0.1 * P) % P - 0.1 * P
    k = np.round((t - phase - resid) / P)
    expected = int(k[-1] - k[0]) + 1
    unique = np.unique(k).size
    late = int(np.sum(resid > 0.5 * P))
    missing = max(0, expected - unique)
    d = np.diff(t)
    slope = np.polyfit(k, t, 1)[0]          # mean period on the grid: drift = slope / P - 1
    return {
        'samples': int(t.size),
        'missing': int(missing),
        'late_fraction': float((late + missing) / expected),
        'late_samples': late,
        'intervals_over_1.5P': float(np.mean(d > 1.5 * P)),
        'mean_interval_ms': float(d.mean() * 1e3),
        'drift_rel': float(slope / P - 1.0),
        'p50_jitter_ms': float(np.percentile(np.abs(d - P), 50) * 1e3),
        'p99_jitter_ms': float(np.percentile(np.abs(d - P), 99) * 1e3),
        'max_interval_ms': float(d.max() * 1e3),
    }


def _env():
    if 'ROS_DOMAIN_ID' not in os.environ:      # a domain of this run's own, locked
        from parabot_control.processes import reserve_domain_id
        os.environ['ROS_DOMAIN_ID'] = str(reserve_domain_id())
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env


def _stop(proc, timeout_s=10.0):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.terminate()
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:   # a node that hangs in its shutdown
                print(f'  pid {proc.pid} ignored SIGINT and SIGTERM: SIGKILL', flush=True)
                proc.kill()
                proc.wait(5.0)


CASES = (   # name, role, SCHED_FIFO priority (0 = normal scheduling)
    ('timer', 'timer', 0),              # the baseline of the issue
    ('timer_fifo', 'timer', 20),        # the same process at SCHED_FIFO: is priority enough?
    ('thread_normal', 'thread', 0),     # deadline thread at normal priority
    ('thread', 'thread', 20),           # deadline thread at SCHED_FIFO 20 (the node's default)
    ('node', 'node', 20),               # trajectory_node itself (realtime_priority 20)
)


def run_case(name, role, priority, args, tmp, env):
    topic = '/parabot/reference' if role == 'node' else f'/bench/reference_{name}'
    sub_out = tmp / f'sub_{name}.npz'
    send_out = tmp / f'send_{name}.npy'
    me = [sys.executable, __file__, '--seconds', str(args.seconds), '--rate', str(args.rate),
          '--goal-duration', str(args.goal_duration), '--goal-interval', str(args.goal_interval)]
    sub = subprocess.Popen(me + ['--role', 'subscriber', '--topic', topic, '--out', str(sub_out),
                                 '--priority', str(args.sub_priority)]
                           + (['--moves'] if role == 'node' else []),
                           env=env, start_new_session=True)
    log = open(tmp / f'{name}.log', 'wb')
    if role == 'node':
        install = Path(args.install) if args.install else ROOT / 'ros_ws' / 'install'
        exe = install / 'parabot_control' / 'lib' / 'parabot_control' / 'trajectory_node'
        pub = subprocess.Popen([str(exe), '--ros-args', '--params-file',
                                str(install.parents[1] / 'config' / 'trajectory_node.yaml'),
                                '-p', f'rate_hz:={float(args.rate)}',
                                '-p', f'realtime_priority:={priority}']
                               + [a for p in args.node_param for a in ('-p', p)],
                               env=env, stdout=log, stderr=subprocess.STDOUT,
                               start_new_session=True)
    else:
        pub = subprocess.Popen(me + ['--role', role, '--topic', topic, '--out', str(send_out),
                                     '--priority', str(priority)],
                               env=env, stdout=log, stderr=subprocess.STDOUT,
                               start_new_session=True)
    try:
        sub.wait(args.seconds + 90.0)
    finally:
        _stop(sub)
        _stop(pub)
        log.close()
    period = 1.0 / args.rate
    data = np.load(sub_out)
    out = {'stamps (receiver)': stats(data['stamps'] * 1e-9, period),
           'arrivals (receiver)': stats(data['arrivals'] * 1e-9, period)}
    if send_out.exists():
        out['send side'] = stats(np.load(send_out), period)
    if role == 'node':
        out['goals sent'] = int(data['goals'])
        text = (tmp / f'{name}.log').read_text(errors='replace')
        lines = [ln for ln in text.splitlines() if 'reference stream:' in ln]
        out['node log'] = lines[-1].split('] ')[-1] if lines else '(no stats line)'
        m = re.search(r'(\d+) samples, (\d+) late > half a period, (\d+) periods skipped',
                      out['node log'])
        if m:
            n, late, skipped = (int(g) for g in m.groups())
            out['node send side'] = {'ticks': n, 'late': late, 'skipped': skipped,
                                     'late_fraction': (late + skipped) / (n + skipped)}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--role', default='')
    ap.add_argument('--topic', default='')
    ap.add_argument('--out', default='')
    ap.add_argument('--moves', action='store_true')
    ap.add_argument('--json', default='')
    ap.add_argument('--priority', type=int, default=0)
    ap.add_argument('--sub-priority', type=int, default=0,
                    help='SCHED_FIFO priority of the subscriber process (0 = normal)')
    ap.add_argument('--cases', default=','.join(c[0] for c in CASES),
                    help='comma-separated subset of ' + ', '.join(c[0] for c in CASES))
    ap.add_argument('--goal-duration', type=float, default=0.0,
                    help='node case: goals of this duration, s (0 = back-to-back moves)')
    ap.add_argument('--goal-interval', type=float, default=1.0,
                    help='with --goal-duration: one goal every this many s')
    ap.add_argument('--install', default='',
                    help="another tree's ros_ws/install whose trajectory_node to run")
    ap.add_argument('--node-param', action='append', default=[],
                    help='extra trajectory_node parameter name:=value (repeatable)')
    args = ap.parse_args()
    if args.role == 'subscriber':
        return role_subscriber(args)
    if args.role in ('timer', 'thread'):
        return role_publisher(args)

    import tempfile
    env = _env()
    print(f'reference streaming at {args.rate:g} Hz, {args.seconds:g} s per case '
          f'(ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f}, subscriber priority {args.sub_priority})', flush=True)
    results = {}
    with tempfile.TemporaryDirectory() as d:
        for name, role, priority in [c for c in CASES if c[0] in args.cases.split(',')]:
            print(f'  running {name} ...', flush=True)
            results[name] = run_case(name, role, priority, args, Path(d), env)
    keys = ('samples', 'missing', 'late_samples', 'late_fraction', 'intervals_over_1.5P',
            'drift_rel', 'p50_jitter_ms', 'p99_jitter_ms', 'max_interval_ms')
    print(f'\n{"case / series":38s}' + ''.join(f'{k:>15s}' for k in keys))
    for name, res in results.items():
        for series, st in res.items():
            if not isinstance(st, dict) or 'samples' not in st:
                print(f'  {name}: {series}: {st}')
                continue
            row = f'{name + " / " + series:38s}'
            for k in keys:
                v = st[k]
                row += f'{v:15.4%}' if k in ('late_fraction', 'intervals_over_1.5P') else \
                    f'{v * 1e6:13.1f}ppm' if k == 'drift_rel' else (
                    f'{v:15d}' if isinstance(v, int) else f'{v:15.4f}')
            print(row)
    print('late_fraction = (samples late > P/2 + grid periods without a sample) / periods')
    for name in results:
        res = results[name]
        series = 'send side' if 'send side' in res else 'node send side' \
            if 'node send side' in res else 'stamps (receiver)'
        late = res[series]['late_fraction']
        drift = res['stamps (receiver)']['drift_rel'] if series == 'node send side' else \
            res[series]['drift_rel']
        print(f'{name:14s} {series:18s} late {late:8.3%}  drift {drift * 1e6:8.1f} ppm  '
              f'(target <= 1 %): {"OK" if late <= 0.01 else "MISSED"}')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == '__main__':
    main()
