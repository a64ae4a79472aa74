"""
Closed loop (issue 11): demanding moves through the Move action on the dynamic simulation.

    .venv/bin/python benchmarks/bench_closed_loop.py [--moves 50] [--profiles quintic,...]
        [--policies slow_down,ignore] [--rate-hz 250]

Brings up robot_sim_node (mode dynamic: PD + feedforward saturated at each drive's
peak_torque_nm, RK4 on the closed-loop dynamics), dynamics_node and trajectory_node (with the
torque_policy under test) as processes, in a ROS domain of this run's own, and sends a chain of
moves through /parabot/move: each from the previous target to a new random one inside the
limits that the motors can hold, chosen "demanding" (at full speed it asks some motor for more
than peak x torque_margin: the model's torque_policy ignore says so). The same chain for every
profile and policy. Per run: the /joint_states samples during the moves whose applied torque
(effort) is at a drive's peak (|tau| >= peak - 1e-9: the sim clipped it), and the maximum
tracking error |q_ref - q| per motor, q_ref the /parabot/reference sample before each state
extrapolated to its stamp (q + qd h + qdd h^2 / 2), plus the largest feedback torque
|tau - tau_ff| (the share torque_margin leaves to the PD). Each profile gets a fresh bring-up
(in the simulation an arm that fell where its motors cannot lift it stays there).
--offline runs the same chain through simulation.simulate_plan (the sim's own closed loop,
faster than real time): on a loaded machine the processes miss ticks and measure the load.
Not a test.
"""

import argparse
import os
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'parabot_model'))

from parabot_model import load_robot  # noqa: E402
from parabot_model import torque_check as tc  # noqa: E402
from parabot_model.command_limits import peak_torques  # noqa: E402
from parabot_model.description import MOTOR_JOINTS  # noqa: E402


def demanding_chain(robot, n, seed=5):
    """Targets q_1..q_n from home: each move holdable at both ends and over the limit at speed."""
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in robot.motor_joints])
    hi = np.array([desc.limits[j].upper for j in robot.motor_joints])
    allowed = tc.torque_limits(robot)
    rng = np.random.default_rng(seed)
    chain, q = [], np.array(robot.home, dtype=float)
    while len(chain) < n:
        b = rng.uniform(lo, hi)
        if not robot.within_limits(b) or np.any(tc.static_torques(robot, b) >= allowed):
            continue
        fast = [robot.plan_move(q, b, p, torque_policy='ignore') for p in
                ('quintic', 'jerk_limited')]
        ok = [robot.plan_move(q, b, p) for p in ('quintic', 'jerk_limited', 'time_optimal')]
        if all(r.success for r in ok) and all(not r.torque_check.ok for r in fast):
            chain.append(b)
            q = b
    return chain


class Client:
    """Move action client; /joint_states and /parabot/reference recorded with their stamps."""

    def __init__(self, rclpy):
        from parabot_interfaces.action import Move
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory
        self.Move = Move
        self.node = rclpy.create_node('bench_closed_loop')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.action = ActionClient(self.node, Move, '/parabot/move')
        self.states, self.refs, self.ff = [], [], []
        self.node.create_subscription(JointState, '/joint_states', self._on_js,
                                      QoSProfile(depth=200))
        self.node.create_subscription(JointTrajectory, '/parabot/reference', self._on_ref,
                                      QoSProfile(depth=200))
        self.node.create_subscription(JointState, '/parabot/feedforward', self._on_ff,
                                      QoSProfile(depth=200))

    @staticmethod
    def _ns(stamp):
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def _on_js(self, msg):
        th = dict(zip(msg.name, zip(msg.position, msg.effort)))
        self.states.append((self._ns(msg.header.stamp), [th[j][0] for j in MOTOR_JOINTS],
                            [th[j][1] for j in MOTOR_JOINTS]))

    def _on_ref(self, msg):
        p = msg.points[0]
        self.refs.append((self._ns(msg.header.stamp), list(p.positions), list(p.velocities),
                          list(p.accelerations)))

    def _on_ff(self, msg):
        self.ff.append((self._ns(msg.header.stamp), list(msg.effort)))

    def spin_until(self, done, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        return done()

    def move(self, q, profile, timeout_s=60.0):
        from parabot_control.client_util import joint_goal
        fut = self.action.send_goal_async(joint_goal(q, profile))
        if not self.spin_until(fut.done, 10.0) or not fut.result().accepted:
            return None
        res = fut.result().get_result_async()
        if not self.spin_until(res.done, timeout_s):
            return None
        return res.result().result


def analyse(client, spans, peak):
    """Return (saturated samples, samples, max tracking error (4,), max |tau - tau_ff| (3,))."""
    st = client.states
    ns = np.array([s[0] for s in st], dtype=np.int64)
    q = np.array([s[1] for s in st])
    tau = np.array([s[2] for s in st])
    inside = np.zeros(len(st), dtype=bool)
    for a, b in spans:
        inside |= (ns >= a) & (ns <= b)
    ref_ns = np.array([r[0] for r in client.refs], dtype=np.int64)
    rq, rv, ra = (np.array([r[k] for r in client.refs]) for k in (1, 2, 3))
    k = np.clip(np.searchsorted(ref_ns, ns, side='right') - 1, 0, len(ref_ns) - 1)
    h = ((ns - ref_ns[k]) * 1e-9)[:, None]
    q_ref = rq[k] + rv[k] * h + 0.5 * ra[k] * h * h
    # a state more than 10 ms after the last reference this client received: not compared
    # (the client missed references; the extrapolation would measure the gap)
    near = inside & (h[:, 0] <= 0.01)
    err = np.max(np.abs(q_ref - q)[near], axis=0) if near.any() else np.full(4, np.nan)
    gaps = np.diff(ns[inside]) * 1e-9 if inside.sum() > 1 else np.zeros(1)
    ref_gaps = np.diff(ref_ns) * 1e-9 if ref_ns.size > 1 else np.zeros(1)
    print(f'    states received: {inside.sum()} over the moves, largest gap '
          f'{1e3 * gaps.max():.1f} ms; references: largest gap {1e3 * ref_gaps.max():.1f} ms; '
          f'{int((inside & ~near).sum())} states not compared (> 10 ms after a reference)',
          flush=True)
    saturated = np.any(np.abs(tau[inside]) >= peak - 1e-9, axis=1)
    ff_ns = np.array([f[0] for f in client.ff], dtype=np.int64)
    ff = np.array([f[1] for f in client.ff])
    j = np.clip(np.searchsorted(ff_ns, ns, side='right') - 1, 0, len(ff_ns) - 1)
    feedback = np.max(np.abs(tau[:, :3] - ff[j])[inside], axis=0)
    return int(saturated.sum()), int(inside.sum()), err, feedback


def run(policy, profiles, chain, rate_hz, log_dir, robot):
    from parabot_control.processes import config_dir, NodeProcess, stop_all, wait_until
    import rclpy
    cfg = config_dir()
    rate = ['-p', f'rate_hz:={rate_hz}']
    procs = [
        NodeProcess('robot_sim_node', None, ['--params-file', str(cfg / 'robot_sim_node.yaml'),
                                             '-p', 'mode:=dynamic'] + rate,
                    log_path=log_dir / f'sim_{policy}_{profiles[0]}.log'),
        NodeProcess('dynamics_node', None, ['--params-file', str(cfg / 'dynamics_node.yaml'),
                                            '-p', f'expected_period_s:={1.0 / rate_hz}'],
                    log_path=log_dir / f'dynamics_{policy}_{profiles[0]}.log'),
        NodeProcess('trajectory_node', None, ['--params-file', str(cfg / 'trajectory_node.yaml'),
                                              '-p', f'torque_policy:={policy}'] + rate,
                    log_path=log_dir / f'trajectory_{policy}_{profiles[0]}.log')]
    rclpy.init()
    client = Client(rclpy)
    results = {}
    try:
        if not client.spin_until(lambda: client.action.server_is_ready() and client.states
                                 and client.ff, 60.0):
            raise RuntimeError(f'bring-up failed: see {log_dir}')
        home = np.array(robot.home, dtype=float)
        for profile in profiles:
            client.move(home, 'jerk_limited')
            client.states.clear(), client.refs.clear(), client.ff.clear()
            spans, slowed, failed, t0 = [], [], 0, time.monotonic()
            for q in chain:
                a = time.time_ns()
                res = client.move(q, profile)
                spans.append((a, time.time_ns()))
                if res is None or not res.success:
                    failed += 1
                    print(f'    {profile}: move failed: {res.message if res else "timeout"}',
                          flush=True)
                elif res.slowed_by > 1.0:
                    slowed.append(res.slowed_by)
            client.spin_until(lambda: False, 0.3)
            sat, n, err, fb = analyse(client, spans, peak_torques(robot))
            cycle = sum(b - a for a, b in spans) * 1e-9
            results[profile] = (sat, n, err, fb, cycle, len(slowed), failed)
            print(f'  {policy:9s} {profile:12s}: {sat} of {n} states at a drive peak; max '
                  'tracking error (mrad) ' + ', '.join(f'{1e3 * e:.2f}' for e in err)
                  + '; max feedback torque (N.m) ' + ', '.join(f'{x:.2f}' for x in fb)
                  + f'; {len(slowed)} slowed; {failed} failed; moves {cycle:.1f} s '
                  f'({time.monotonic() - t0:.0f} s)', flush=True)
    finally:
        client.node.destroy_node()
        rclpy.try_shutdown()
        stop_all(procs)
        wait_until(lambda: not any(p.running() for p in procs), 10.0)
    return results


def offline(policy, profiles, chain, robot, rate_hz):
    """
    Run the same chain through simulation.simulate_plan: the sim's closed loop without ROS.

    The reference sampled at rate_hz as trajectory_node streams it, the feedforward of joints
    1, 2, 5 from each reference as dynamics_node computes it, joint4's in the sim, PD +
    saturation, RK4 at 1 ms: what robot_sim_node runs, faster than real time and untouched by
    the machine's load. Each move starts where the previous one's simulation ended (at rest
    after 0.3 s of settling).
    """
    from parabot_model.simulation import simulate_plan
    peak = peak_torques(robot)
    for profile in profiles:
        t0 = time.monotonic()
        q = np.array(robot.home, dtype=float)
        sat, n, err, fb, slowed, cycle = 0, 0, np.zeros(4), np.zeros(4), 0, 0.0
        for target in chain:
            res = robot.plan_move(q, target, profile, torque_policy=policy)
            slowed += res.slowed_by > 1.0
            sim = simulate_plan(robot, res.plan, reference_rate_hz=rate_hz, settle_s=0.3)
            sat += int(np.any(sim.saturated(peak), axis=1).sum())
            n += len(sim.t)
            err = np.maximum(err, sim.max_tracking_error_rad)
            # tau[k] was applied over the step before sample k, under tau_ff[k - 1]
            fb = np.maximum(fb, np.max(np.abs(sim.tau[1:] - sim.tau_ff[:-1]), axis=0))
            cycle += res.plan.duration_s
            q = target
        print(f'  {policy:9s} {profile:12s}: {sat} of {n} states at a drive peak; max tracking '
              'error (mrad) ' + ', '.join(f'{1e3 * e:.2f}' for e in err)
              + '; max feedback torque (N.m) ' + ', '.join(f'{x:.2f}' for x in fb)
              + f'; {slowed} slowed; planned durations {cycle:.1f} s '
              f'({time.monotonic() - t0:.0f} s)', flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--moves', type=int, default=50)
    p.add_argument('--profiles', default='quintic,jerk_limited,time_optimal')
    p.add_argument('--policies', default='slow_down,ignore')
    p.add_argument('--rate-hz', type=float, default=250.0)
    p.add_argument('--offline', action='store_true',
                   help='simulate_plan instead of the ROS processes (no load dependence)')
    p.add_argument('--log-dir', default=os.path.join(os.environ.get('TMPDIR', '/tmp'),
                                                     'bench_closed_loop'))
    args = p.parse_args(argv)
    if not args.offline:
        from parabot_control.processes import reserve_domain_id
        os.environ['ROS_DOMAIN_ID'] = str(reserve_domain_id())
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    robot = load_robot()
    log_dir = Path(args.log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    chain = demanding_chain(robot, args.moves)
    print(f'{len(chain)} demanding moves (over peak x margin at full speed), reference '
          f'{args.rate_hz:g} Hz, logs in {log_dir}', flush=True)
    for policy in args.policies.split(','):
        profiles = args.profiles.split(',')
        if policy == 'ignore':      # time_optimal plans within the torque limits whatever
            profiles = [x for x in profiles if x != 'time_optimal']
        if profiles and args.offline:
            offline(policy, profiles, chain, robot, args.rate_hz)
        else:
            for profile in profiles:        # a fresh bring-up each: a fallen arm stays fallen
                run(policy, [profile], chain, args.rate_hz, log_dir, robot)
    return 0


if __name__ == '__main__':
    sys.exit(main())
