"""
`make demo`: the main job — the whole product in one command.

1. Starts robot_sim_node (dynamic mode: forward dynamics under PD + feedforward, motors
   saturated at their peak torque), ik_node, trajectory_node, dynamics_node and recorder_node,
   each in its own process (config/<node>.yaml; /joint_states and /parabot/reference at
   --rate-hz, 250 Hz by default, see DEFAULT_RATE_HZ), logs in <output-dir>/<name>.logs/.
2. Runs a pick-and-place cycle between tool positions: each pose is solved by the IK service
   (/parabot/solve_ik, seeded with the previous solution) and reached with the Move action
   (/parabot/move) on the motor-joint solution; the wrist turns the part by 90 degrees between
   pick and place. The cycle runs once with the quintic profile, once jerk-limited and once
   time-optimal (each torque-checked by trajectory_node: slowed down where a motor would
   exceed peak x torque_margin); the approach and retreat are vertical LIN moves and the
   transfer a blended LIN sequence (Cartesian, time-optimal: the same in every pass), and the
   summary prints the tool's largest deviation from those lines.
3. Stops everything (SIGINT to each PID, recorder first so the bag is finished).
4. Reads the bag back and prints, per motor: peak and RMS torque against the motor's peak
   torque, peak velocity against its limit, maximum tracking error (reference - simulated
   state); per profile its cycle time and peak torques against the limit (peak x
   torque_margin); and the smallest singularity margin on the way (demo_analysis.py); writes
   torques.png, velocities.png and tracking_error.png (the analogue of the thesis's Fig. 4.8)
   beside the bag, in the bag directory (demo_plots.py), and the animation arm.gif
   (render.py). --viz also starts viz_node, to watch the run live in Foxglove.

This module is the orchestration: processes, the demo's client node, the cycle.

Usage: make demo [ARGS='...'], or python -m parabot_control.demo [--name NAME]
       [--output-dir DIR] [--speed-scale S] [--cycles N] [--rate-hz HZ] [--force] [--viz]
Exit code 0 when every move succeeded and the bag was read back whole.
"""

import argparse
import math
import os
from pathlib import Path
import shutil
import sys
import time
from typing import Tuple

from geometry_msgs.msg import PoseStamped
import numpy as np
from parabot_interfaces.action import Move as MoveAction
from parabot_interfaces.msg import CartesianWaypoint
from parabot_interfaces.srv import SolveIK
from parabot_model import load_robot
from parabot_model.collision import load_collision_model
from parabot_model.description import MOTOR_JOINTS
from parabot_model.geometry import polyline_distance
from parabot_model.planning_scene import load_scene, scene_clearance_summary
from parabot_model.torque_check import torque_limits
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from sensor_msgs.msg import JointState

from . import render
from .bringup import robot_config_overrides
from .client_util import call, spin_until
from .conversions import joint_state_motors, matrix_to_pose, pose_stamped
from .demo_analysis import cycle_window, Move, print_summary, read_run, Run, say, summarise
from .demo_plots import plot
from .node_util import installed_robot_config
from .processes import config_dir, NodeProcess, stop_all

NODES = ('robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node')
PROFILES = ('quintic', 'jerk_limited', 'time_optimal')
# Tool positions in base_link (m) and the wrist roll (rad) held at each; 'home' is the robot
# config's home configuration (joint target, no IK).
POSES = {
    'above_pick': ((0.35, -0.30, 0.30), 0.0),
    'pick': ((0.35, -0.30, 0.12), 0.0),
    'above_place': ((0.35, 0.30, 0.30), math.pi / 2),
    'place': ((0.35, 0.30, 0.12), math.pi / 2),
}
# The cell: a table and a fixture between pick and place (trajectory_node plans around it)
SCENE_CONFIG = 'scene.yaml'      # in config_dir()
CYCLE = ('above_pick', 'pick', 'above_pick', 'above_place', 'place', 'above_place', 'home')
# Cartesian steps of the cycle (issue 12): vertical LIN approach and retreat; the transfer is a
# blended sequence of two LIN segments over TRANSFER_VIA (blend radius TRANSFER_BLEND_M there)
LIN_STEPS = {('above_pick', 'pick'), ('pick', 'above_pick'), ('above_place', 'place'),
             ('place', 'above_place')}
TRANSFER = ('above_pick', 'above_place')
TRANSFER_VIA = (0.45, 0.0, 0.36)
TRANSFER_BLEND_M = 0.05
# The configs' rate. Measured here: with the sim, dynamics and trajectory nodes at SCHED_FIFO
# (their config files), 250 Hz tracks within 3.5 mrad and the applied torque follows the
# feedforward. Before those priorities, a loaded machine (load average 6-7) made the Python sim
# miss ticks at 250 Hz and saturate; on a machine without real-time permission, --rate-hz 100
# is the safe choice.
DEFAULT_RATE_HZ = 250.0
RECORDED = ('/joint_states', '/parabot/reference', '/parabot/feedforward',
            '/parabot/planned_trajectory', '/diagnostics')


# --------------------------------------------------------------------------------------------
# Talking to the nodes


class DemoClient:
    """The demo's own node: IK client, Move action client, a /joint_states watcher."""

    def __init__(self, robot):
        self.robot = robot
        self.node = rclpy.create_node('parabot_demo')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.ik = self.node.create_client(SolveIK, '/parabot/solve_ik')
        self.move = ActionClient(self.node, MoveAction, '/parabot/move')
        self.last_js = None
        self.node.create_subscription(JointState, '/joint_states', self._on_js, 10)

    def _on_js(self, msg):
        self.last_js = msg

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def wait_ready(self, procs, timeout_s=60.0):
        """
        Wait until every node is up; return '' or why not.

        Up: the sim publishes, the IK service and the Move server answer, and the recorder
        has subscribed every recorded topic that has a publisher.
        """
        deadline = time.monotonic() + timeout_s
        steps = [('robot_sim_node publishing /joint_states', lambda: self.last_js is not None),
                 ('ik_node /parabot/solve_ik', self.ik.service_is_ready),
                 ('trajectory_node /parabot/move', self.move.server_is_ready),
                 ('recorder_node subscribed', self._recorder_ready)]
        for what, ready in steps:
            while not ready():
                dead = [p for p in procs if not p.running()]
                if dead:
                    return (f'{dead[0].node} exited (code {dead[0].proc.returncode}) '
                            f'during start-up')
                if time.monotonic() > deadline:
                    return f'timed out after {timeout_s:.0f} s waiting for {what}'
                self.executor.spin_once(timeout_sec=0.05)
            say(f'  ready: {what}')
        return ''

    def _recorder_ready(self):
        for topic in RECORDED:
            if not self.node.get_publishers_info_by_topic(topic):
                return False
            subs = self.node.get_subscriptions_info_by_topic(topic)
            if not any(s.node_name == 'recorder_node' for s in subs):
                return False
        return True

    def solve(self, xyz, seed_q):
        req = SolveIK.Request()
        pose = PoseStamped()
        pose.header.frame_id = 'base_link'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = xyz
        pose.pose.orientation.w = 1.0
        req.pose_stamped = pose
        req.seed = joint_state_motors(seed_q)
        req.position_only = True
        resp = call(self.executor, self.ik, req, timeout_s=10.0)
        if resp is None:
            return None, 'solve_ik did not answer within 10 s'
        if not resp.success:
            return None, f'solve_ik: {resp.message} (error_code {resp.error_code})'
        sol = dict(zip(resp.solution.name, resp.solution.position))
        return np.array([sol[j] for j in MOTOR_JOINTS]), ''

    def move_to(self, q, profile, speed_scale, timeout_s=30.0):
        goal = MoveAction.Goal()
        goal.target_type = MoveAction.Goal.TARGET_JOINTS
        goal.joint_target = joint_state_motors(q)
        goal.profile = profile
        goal.speed_scale = float(speed_scale)
        return self.send(goal, timeout_s)

    def move_cartesian(self, points, speed_scale, timeout_s=30.0):
        """LIN to one pose (4x4), or a blended LIN sequence through several."""
        goal = MoveAction.Goal(speed_scale=float(speed_scale))
        if len(points) == 1:
            goal.target_type = MoveAction.Goal.TARGET_POSE
            goal.path_type = MoveAction.Goal.PATH_LIN
            goal.pose_target = pose_stamped(points[0])
        else:
            goal.target_type = MoveAction.Goal.TARGET_SEQUENCE
            goal.waypoints_frame_id = 'base_link'
            for k, T in enumerate(points):
                goal.waypoints.append(CartesianWaypoint(
                    pose=matrix_to_pose(T), path_type=CartesianWaypoint.PATH_LIN,
                    blend_radius=TRANSFER_BLEND_M if k < len(points) - 1 else 0.0))
        return self.send(goal, timeout_s)

    def send(self, goal, timeout_s):
        send = self.move.send_goal_async(goal)
        if not spin_until(self.executor, send, 10.0):
            return False, 'the Move goal was not answered within 10 s'
        handle = send.result()
        if not handle.accepted:
            return False, 'the Move goal was rejected'
        result = handle.get_result_async()
        if not spin_until(self.executor, result, timeout_s):
            return False, f'the move did not finish within {timeout_s:.0f} s'
        r = result.result().result
        return bool(r.success), r.message

    def close(self):
        self.move.destroy()
        self.node.destroy_node()


def run_cycles(client, robot, cycles, speed_scale) -> Tuple[Run, str]:
    run = Run()
    total = len(PROFILES) * cycles * len(CYCLE)
    q = np.asarray(robot.home, dtype=float)
    k, prev = 0, 'home'
    run.lines = []          # (move, programmed points) of the Cartesian steps
    for profile in PROFILES:
        for _ in range(cycles):
            for target in CYCLE:
                k += 1
                if target == 'home':
                    q_target = np.asarray(robot.home, dtype=float)
                else:
                    xyz, roll = POSES[target]
                    q_target, reason = client.solve(xyz, q)
                    if q_target is None:
                        return run, f'{target}: {reason}'
                    q_target[3] = roll
                move = Move(profile, target, time.time_ns())
                step = (prev, target)
                if step in LIN_STEPS or step == TRANSFER:
                    # the tool's programmed line(s): from fk of where it is to the target
                    T_goal = robot.fk(q_target)
                    points = [T_goal]
                    if step == TRANSFER:
                        # an orientation the arm reaches there: the roll half-way
                        q_via, reason = client.solve(TRANSFER_VIA, q)
                        if q_via is None:
                            return run, f'{target}: via point: {reason}'
                        q_via[3] = 0.5 * (q[3] + q_target[3])
                        points = [robot.fk(q_via), T_goal]
                    run.lines.append((move, [robot.fk(q)[:3, 3]] + [T[:3, 3] for T in points]))
                    ok, message = client.move_cartesian(points, speed_scale)
                else:
                    ok, message = client.move_to(q_target, profile, speed_scale)
                move.end_ns, move.ok, move.message = time.time_ns(), ok, message
                run.moves.append(move)
                say(f'[{k:2d}/{total}] {profile:12s} -> {target:12s} '
                    f'{(move.end_ns - move.start_ns) / 1e9:5.2f} s  '
                    f'{"ok" if ok else "FAILED: " + message}')
                if not ok:
                    return run, f'move to {target} ({profile}) failed: {message}'
                q, prev = q_target, target
    client.spin_for(0.5)     # let the arm settle on the recording
    return run, ''


# --------------------------------------------------------------------------------------------


def print_line_deviation(series, robot, run):
    """
    Print the tool's largest deviation from the programmed lines (issue 12).

    From /joint_states (the simulated arm) through fk, over each Cartesian move's time window:
    the distance to its polyline, outside the blend sphere of the transfer's corner.
    """
    worst = {'LIN approach/retreat': 0.0, 'blended transfer': 0.0}
    for move, pts in getattr(run, 'lines', []):
        t0, t1 = ((move.start_ns - series.t0_ns) / 1e9, (move.end_ns - series.t0_ns) / 1e9)
        rows = (series.t_s >= t0) & (series.t_s <= t1)
        if not rows.any():
            continue
        p = robot.fk(series.q[rows])[:, :3, 3]
        dist = polyline_distance(p, pts)
        for corner in pts[1:-1]:
            dist[np.linalg.norm(p - corner, axis=1) < TRANSFER_BLEND_M] = 0.0
        key = 'blended transfer' if len(pts) > 2 else 'LIN approach/retreat'
        worst[key] = max(worst[key], float(dist.max()))
    if getattr(run, 'lines', None):
        print('  Cartesian moves: largest tool deviation from the programmed lines '
              '(/joint_states through fk, dynamic sim): '
              + ', '.join(f'{k} {v * 1e3:.3f} mm' for k, v in worst.items())
              + f' (transfer outside its {TRANSFER_BLEND_M * 1e3:g} mm blend sphere)')


def parse_args(argv):
    root = Path(os.environ.get('PARABOT_ROOT', Path.cwd()))
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--name', default=time.strftime('demo_%Y%m%d_%H%M%S'),
                   help='bag directory name (default: demo_<date>_<time>)')
    p.add_argument('--output-dir', default=str(root / 'bags'),
                   help='where the bag directory goes (default: %(default)s)')
    p.add_argument('--speed-scale', type=float, default=1.0,
                   help='Move speed_scale in (0, 1] (default: %(default)s)')
    p.add_argument('--cycles', type=int, default=1,
                   help='pick-and-place cycles per profile (default: %(default)s)')
    p.add_argument('--rate-hz', type=float, default=DEFAULT_RATE_HZ,
                   help='rate of /joint_states and /parabot/reference (default: %(default)s; '
                        'the node configs say 250, see DEFAULT_RATE_HZ; bags/demo used 50)')
    p.add_argument('--force', action='store_true',
                   help='replace an existing bag directory of that name')
    p.add_argument('--viz', action='store_true',
                   help='also start viz_node: watch the run in Foxglove (config/viz_node.yaml)')
    p.add_argument('--robot-config', metavar='PATH', default=None,
                   help='robot description YAML for the nodes and the analysis (default: the '
                        'installed config/parabot.yaml)')
    args = p.parse_args(argv)
    if not 0.0 < args.speed_scale <= 1.0:
        p.error(f'--speed-scale {args.speed_scale}: must be in (0, 1]')
    if not 10.0 <= args.rate_hz <= 1000.0:
        p.error(f'--rate-hz {args.rate_hz}: must be in [10, 1000]')
    if args.cycles < 1:
        p.error(f'--cycles {args.cycles}: must be >= 1')
    return args


def _prepare_bag_dir(args):
    bag_dir = Path(args.output_dir) / args.name
    if bag_dir.exists():
        if not args.force:
            return None, f'{bag_dir} exists (use --force to replace it, or another --name)'
        if not (bag_dir / 'metadata.yaml').exists() and not list(bag_dir.glob('*.mcap')):
            return None, f'{bag_dir} exists and is not a bag: not replacing it'
        shutil.rmtree(bag_dir)
    return bag_dir, ''


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    t_start = time.monotonic()

    config_args = {}
    if args.robot_config:
        config_args, reason = robot_config_overrides(args.robot_config)
        if reason:
            say(reason)
            return 2
    robot = load_robot(os.path.abspath(args.robot_config) if args.robot_config
                       else installed_robot_config())
    bag_dir, reason = _prepare_bag_dir(args)
    if bag_dir is None:
        say(reason)
        return 2
    log_dir = Path(args.output_dir) / f'{args.name}.logs'
    if log_dir.exists():
        shutil.rmtree(log_dir)
    log_dir.mkdir(parents=True)
    cfg = config_dir()
    say(f'starting {", ".join(NODES)} and recorder_node (logs in {log_dir}) ...')
    # The overrides come after --params-file: with ROS 2 arguments the last one wins.
    rate = ['-p', f'rate_hz:={args.rate_hz}']
    period = ['-p', f'expected_period_s:={1.0 / args.rate_hz}']
    procs = []
    code = 1
    run = Run()
    client = None
    rclpy.init()
    try:
        for node, extra in (('robot_sim_node', ['-p', 'mode:=dynamic'] + rate),
                            ('ik_node', []),
                            ('trajectory_node',
                             rate + ['-p', f'scene_config:={cfg / SCENE_CONFIG}']),
                            ('dynamics_node', period)):
            procs.append(NodeProcess(node, None, [
                '--params-file', str(cfg / f'{node}.yaml')] + extra
                + config_args.get(node, []), log_path=log_dir / f'{node}.log'))
        if args.viz:
            procs.append(NodeProcess('viz_node', cfg / 'viz_node.yaml',
                                     config_args.get('viz_node', []),
                                     log_path=log_dir / 'viz_node.log'))
        recorder = NodeProcess('recorder_node', None, [
            '--params-file', str(cfg / 'recorder_node.yaml'),
            '-p', f'output_dir:={bag_dir.parent}', '-p', f'bag_name:={bag_dir.name}',
            # below the sim (10) and trajectory_node (20), above everything else
            '-p', 'realtime_priority:=5'],
            log_path=log_dir / 'recorder_node.log')
        procs.append(recorder)
        client = DemoClient(robot)
        reason = client.wait_ready(procs)
        if reason:
            say(f'start-up failed: {reason}; see the logs in {log_dir}')
            return 1
        say(f'all nodes up after {time.monotonic() - t_start:.1f} s; recording into {bag_dir}')
        run, reason = run_cycles(client, robot, args.cycles, args.speed_scale)
        if reason:
            say(f'cycle stopped: {reason}')
        else:
            code = 0
    except (KeyboardInterrupt, ExternalShutdownException):
        say('interrupted; stopping the nodes')
    finally:
        if client is not None:
            client.close()
        rclpy.try_shutdown()
        say('stopping the recorder, then the nodes ...')
        rec = [p for p in procs if p.node == 'recorder_node']
        codes = stop_all(rec)
        codes.update(stop_all([p for p in procs if p.node != 'recorder_node']))
        say('stopped: ' + ', '.join(f'{n} ({c})' for n, c in codes.items()))
        if any(c != 0 for c in codes.values()):
            code = 1
    if not (bag_dir / 'metadata.yaml').is_file():
        say(f'no finished bag in {bag_dir}')
        return 1
    say(f'reading {bag_dir} back ...')
    series = read_run(bag_dir)
    if series.problems:
        for p in series.problems:
            say(f'bag problem: {p}')
        code = 1
    if len(series.t_s) < 2:
        say('the bag holds no /joint_states: nothing to summarise')
        return 1
    motors, margin, per_profile = summarise(series, robot, run)
    print_summary(motors, margin, per_profile, series, bag_dir, cycle_window(series, run),
                  torque_limits(robot))
    print_line_deviation(series, robot, run)
    clearance, pair = scene_clearance_summary(load_collision_model(robot),
                                              load_scene(cfg / SCENE_CONFIG), series.q)
    print(f'  smallest clearance to the scene ({SCENE_CONFIG}) and self-collision over '
          f'the run, from /joint_states: {clearance * 1e3:.1f} mm ({pair[0]} - {pair[1]})')
    for path in plot(series, motors, run, bag_dir):
        say(f'wrote {path}')
    gif = bag_dir / 'arm.gif'
    frames = render.render(render.read_track(bag_dir), robot, gif, fps=render.GIF_FPS)
    say(f'wrote {gif} ({frames} frames at {render.GIF_FPS:g} fps)')
    say(f'done in {time.monotonic() - t_start:.1f} s; replay it with: make replay BAG={bag_dir}')
    return code


if __name__ == '__main__':
    sys.exit(main())
