"""
Node latencies across processes, each against a baseline measured in the same run.

    scripts/with_env.sh python benchmarks/bench_nodes.py [--calls 2000] [--messages 2000]

1. IK service round trip: this process calls /parabot/solve_ik of ik_node (its own process)
   with fk poses of random in-limit configurations, interleaved call by call with a
   std_srvs/Trigger round trip to a bare Trigger server (another process, this file with
   --trigger-server). Client: SingleThreadedExecutor + client_util.call (spin_once loop).
   Targets (issue 5): IK p50 <= 1 ms, p99 <= 3 ms.
2. reference -> feedforward latency: this process publishes one-point JointTrajectory
   references at 250 Hz (header stamp = send time), alternately to dynamics_node and to the
   bare reference_echo_node (both their own processes, inputs remapped to two topics so that
   each message has one receiver and the two never share a period); latency = arrival of
   /parabot/feedforward (resp. /parabot/reference_echo) here minus the stamp.
   Both at normal scheduling (dynamics_node's realtime_priority := 0) for a like-for-like
   comparison. Targets: dynamics p50 <= 1.3 x echo p50, p99 <= 1.5 x echo p99.
Prints medians, p99 and ratios, and a markdown table for benchmarks/RESULTS.md.
"""

import argparse
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np


# --------------------------------------------------------------- the Trigger baseline server
def trigger_server():
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_srvs.srv import Trigger

    rclpy.init()
    node = rclpy.create_node('bench_trigger_server')

    def handle(request, response):
        response.success = True
        return response

    node.create_service(Trigger, '/bench/trigger', handle)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


# --------------------------------------------------------------- helpers
def percentiles_ms(samples_s):
    a = np.asarray(samples_s) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.mean()), a.size


def stop(proc):
    """SIGINT, then wait (the process's own PID)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.terminate()
            proc.wait(5)


def random_poses(n, seed=11):
    from parabot_control.conversions import pose_stamped
    from parabot_model import load_robot
    robot = load_robot()
    lim = robot.description.limits
    names = robot.motor_joints
    lo = np.array([lim[j].lower for j in names])
    hi = np.array([lim[j].upper for j in names])
    pmin, pmax = robot.description.parallelogram_range
    rng = np.random.default_rng(seed)
    poses = []
    while len(poses) < n:
        q = rng.uniform(lo, hi)
        if pmin < q[1] - q[2] < pmax and math.hypot(*robot.fk(q)[:2, 3]) > 1e-3:
            poses.append(pose_stamped(robot.fk(q)))
    return poses


# --------------------------------------------------------------- 1. IK service
def bench_ik(node, executor, calls):
    from parabot_control.client_util import call
    from parabot_interfaces.srv import SolveIK
    from std_srvs.srv import Trigger

    ik = node.create_client(SolveIK, '/parabot/solve_ik')
    trig = node.create_client(Trigger, '/bench/trigger')
    poses = random_poses(100)
    requests = [SolveIK.Request(pose_stamped=p) for p in poses]
    # warm-up (discovery, first calls)
    for k in range(100):
        r1 = call(executor, ik, requests[k % len(requests)], 30.0)
        r2 = call(executor, trig, Trigger.Request(), 30.0)
        if r1 is None or r2 is None or not r1.success:
            raise SystemExit(f'bench: warm-up call failed: ik={r1!r} trigger={r2!r}')
    t_ik, t_trig = [], []
    clock = time.perf_counter
    for k in range(calls):
        req = requests[k % len(requests)]
        t0 = clock()
        r = call(executor, ik, req, 5.0)
        t1 = clock()
        call(executor, trig, Trigger.Request(), 5.0)
        t2 = clock()
        if r is None or not r.success:
            raise SystemExit(f'bench: solve_ik failed at call {k}: {r!r}')
        t_ik.append(t1 - t0)
        t_trig.append(t2 - t1)
        if (k + 1) % 500 == 0:
            print(f'  ik: {k + 1}/{calls} calls', flush=True)
    return t_ik, t_trig


# --------------------------------------------------------------- 2. reference -> feedforward
def bench_feedforward(node, executor, messages, period_s=0.004):
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    qos = QoSProfile(depth=10)
    pubs = {'dynamics': node.create_publisher(JointTrajectory, '/bench/reference_dynamics', qos),
            'echo': node.create_publisher(JointTrajectory, '/bench/reference_echo_in', qos)}
    lat = {'dynamics': [], 'echo': []}
    sent = {'dynamics': {}, 'echo': {}}
    measuring = {'on': False}

    def on_reply(kind):
        def cb(msg):
            now = time.time_ns()
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if measuring['on'] and sent[kind].pop(ns, None) is not None:
                lat[kind].append((now - ns) * 1e-9)
        return cb

    node.create_subscription(JointState, '/parabot/feedforward', on_reply('dynamics'), qos)
    node.create_subscription(JointState, '/parabot/reference_echo', on_reply('echo'), qos)
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            raise SystemExit('bench: dynamics_node / reference_echo_node did not subscribe')
        executor.spin_once(timeout_sec=0.05)
    from parabot_model.description import MOTOR_JOINTS
    rng = np.random.default_rng(2)
    home = np.array([0.0, -math.pi / 2, -math.pi, 0.0])

    def reference():
        msg = JointTrajectory()
        msg.joint_names = list(MOTOR_JOINTS)
        msg.points = [JointTrajectoryPoint(
            positions=(home + rng.uniform(-0.3, 0.3, 4)).tolist(),
            velocities=rng.uniform(-1, 1, 4).tolist(),
            accelerations=rng.uniform(-3, 3, 4).tolist())]
        return msg

    total = 2 * messages + 200          # 100 per node of warm-up
    t_next = time.perf_counter()
    for k in range(total):
        kind = 'dynamics' if k % 2 == 0 else 'echo'
        measuring['on'] = k >= 200
        msg = reference()
        ns = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        if measuring['on']:
            sent[kind][ns] = True
        pubs[kind].publish(msg)
        t_next += period_s
        while True:
            left = t_next - time.perf_counter()
            if left <= 0:
                break
            executor.spin_once(timeout_sec=left)
        if (k + 1) % 1000 == 0:
            print(f'  reference: {k + 1}/{total} messages', flush=True)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    lost = {k: len(v) for k, v in sent.items()}
    return lat['dynamics'], lat['echo'], lost


# --------------------------------------------------------------- main
def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--calls', type=int, default=2000, help='IK / Trigger calls (each)')
    parser.add_argument('--messages', type=int, default=2000,
                        help='references to each of dynamics_node and the echo node')
    parser.add_argument('--trigger-server', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.trigger_server:
        return trigger_server()

    from parabot_control.processes import config_dir, NodeProcess, reserve_domain_id
    # a domain of this run's own (locked against other runs), unless one is forced
    os.environ['ROS_DOMAIN_ID'] = (os.environ.get('ROS_DOMAIN_ID_OVERRIDE')
                                   or str(reserve_domain_id()))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    print(f'bench_nodes: ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}; starting processes',
          flush=True)
    logs = '/tmp/bench_nodes_'
    trig = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--trigger-server'],
                            stdin=subprocess.DEVNULL, start_new_session=True)
    procs = [
        NodeProcess('ik_node', config_dir() / 'ik_node.yaml', log_path=logs + 'ik.log'),
        NodeProcess('dynamics_node', None, [
            '--params-file', str(config_dir() / 'dynamics_node.yaml'),
            '-r', '/parabot/reference:=/bench/reference_dynamics',
            '-p', 'expected_period_s:=0.008',
            '-p', 'realtime_priority:=0'],        # normal scheduling, as the echo node
            log_path=logs + 'dynamics.log'),
        NodeProcess('reference_echo_node', None, [
            '-r', '/parabot/reference:=/bench/reference_echo_in'], log_path=logs + 'echo.log'),
    ]
    rclpy.init()
    node = rclpy.create_node('bench_nodes_client')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        print('1. IK service round trip (interleaved with a Trigger round trip)', flush=True)
        t_ik, t_trig = bench_ik(node, executor, args.calls)
        print('2. reference -> feedforward (alternating with the bare echo node)', flush=True)
        t_dyn, t_echo, lost = bench_feedforward(node, executor, args.messages)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in reversed(procs):
            p.stop()
        stop(trig)

    ik50, ik99, ikm, n_ik = percentiles_ms(t_ik)
    tr50, tr99, trm, _ = percentiles_ms(t_trig)
    dy50, dy99, dym, n_dy = percentiles_ms(t_dyn)
    ec50, ec99, ecm, n_ec = percentiles_ms(t_echo)
    ok = {
        'ik p50 <= 1 ms': ik50 <= 1.0, 'ik p99 <= 3 ms': ik99 <= 3.0,
        'ff p50 <= 1.3x echo': dy50 <= 1.3 * ec50, 'ff p99 <= 1.5x echo': dy99 <= 1.5 * ec99,
    }
    print()
    print('| round trip / latency (ms)                 |   n  |  p50  |  p99  | mean  | '
          'ratio p50 | ratio p99 |')
    print('|-------------------------------------------|------|-------|-------|-------|'
          '-----------|-----------|')
    print(f'| std_srvs Trigger (baseline)               | {n_ik:4d} | {tr50:5.3f} | {tr99:5.3f} '
          f'| {trm:5.3f} |     1     |     1     |')
    print(f'| /parabot/solve_ik                         | {n_ik:4d} | {ik50:5.3f} | {ik99:5.3f} '
          f'| {ikm:5.3f} | {ik50 / tr50:9.2f} | {ik99 / tr99:9.2f} |')
    print(f'| reference -> reference_echo (baseline)    | {n_ec:4d} | {ec50:5.3f} | {ec99:5.3f} '
          f'| {ecm:5.3f} |     1     |     1     |')
    print(f'| reference -> /parabot/feedforward         | {n_dy:4d} | {dy50:5.3f} | {dy99:5.3f} '
          f'| {dym:5.3f} | {dy50 / ec50:9.2f} | {dy99 / ec99:9.2f} |')
    print(f'\nunanswered references: dynamics {lost["dynamics"]}, echo {lost["echo"]}')
    for name, good in ok.items():
        print(f'  {"PASS" if good else "FAIL"}  {name}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
