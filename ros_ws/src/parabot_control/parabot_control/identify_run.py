"""
The end-to-end run of `make identify --plant PLANT.yaml` (see identify.py): phases of bring-up.

Each phase starts robot_sim_node (dynamic, integrating its plant, with measurement noise),
ik_node, trajectory_node, dynamics_node and recorder_node (config/<node>.yaml plus overrides),
waits until they are up (demo.DemoClient.wait_ready), runs its motion (the excitation through
/parabot/follow_trajectory, or the demo's pick-and-place cycle) and stops the recorder, then the
nodes, by PID (processes.stop_all).
"""

import json
import math
import os
from pathlib import Path
import time

import numpy as np
from parabot_interfaces.action import FollowTrajectory
from parabot_model import load_robot
from parabot_model.description import MOTOR_JOINTS
from parabot_model.excitation import condition_number, Fourier, initial, \
    load as load_excitation, optimise, violation
from parabot_model.regressor import base_parameters
from parabot_model.torque_check import check_torques
import rclpy
from rclpy.action import ActionClient
import yaml

from . import bag
from .client_util import spin_until
from .conversions import joint_trajectory_msg
from .demo import DemoClient, run_cycles
from .demo_analysis import cycle_window, read_run
from .identify_offline import BagError, EXCITATION_PERIOD_S, EXCITATION_PERIODS, \
    identify_bags, say, tracking_section, VALIDATED
from .processes import config_dir, NodeProcess, reserve_domain_id, stop_all

POINT_RATE_HZ = 50.0          # points of the excitation's FollowTrajectory goal


def unloaded_plant(plant_path, out_path) -> Path:
    """Write the plant config without its payload (design.bodies.body4 parts at 0 kg)."""
    cfg = yaml.safe_load(Path(plant_path).read_text())
    design = cfg.get('design') or {}
    if 'body4' in (design.get('standard_parameters') or {}):
        raise BagError(f'{plant_path}: design.standard_parameters.body4 is given: cannot take '
                       f'the payload off (it must be a part of design.bodies.body4)')
    parts = ((design.get('bodies') or {}).get('body4') or {}).get('parts') or []
    if not parts:
        raise BagError(f'{plant_path}: design.bodies.body4 has no parts (no payload to take off)')
    for part in parts:
        part['mass_kg'] = 0.0
    out_path.write_text(f'# {plant_path} without its payload (identify: the unloaded run)\n'
                        + yaml.safe_dump(cfg, sort_keys=False))
    load_robot(out_path)
    return out_path


class IdentifyClient(DemoClient):
    """The demo's client plus a /parabot/follow_trajectory action client."""

    def __init__(self, robot):
        super().__init__(robot)
        self.follow = ActionClient(self.node, FollowTrajectory, '/parabot/follow_trajectory')

    def play(self, traj, timeout_s):
        goal = FollowTrajectory.Goal()
        goal.trajectory = traj
        send = self.follow.send_goal_async(goal)
        if not spin_until(self.executor, send, 10.0):
            return 'the FollowTrajectory goal was not answered within 10 s'
        handle = send.result()
        if not handle.accepted:
            return 'the FollowTrajectory goal was rejected'
        result = handle.get_result_async()
        if not spin_until(self.executor, result, timeout_s):
            return f'the excitation did not finish within {timeout_s:.0f} s'
        r = result.result().result
        if r.error_code != FollowTrajectory.Result.SUCCESSFUL:
            return f'follow_trajectory error_code {r.error_code}: {r.error_string}'
        return ''

    def close(self):
        self.follow.destroy()
        super().close()


def run_phase(name, out, plant_cfg, model_cfg, nominal_cfg, args, motion):
    """Start the bring-up for one phase, run motion(client) -> (result, reason), stop it."""
    t0 = time.monotonic()
    bag_dir = out / name
    log_dir = out / f'{name}.logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    cfg = config_dir()
    rate = ['-p', f'rate_hz:={args.rate_hz}']
    noise = ['-p', f'effort_noise_nm:={args.effort_noise_nm}',
             '-p', f'position_noise_rad:={args.position_noise_rad}',
             '-p', f'velocity_noise_rad_s:={args.velocity_noise_rad_s}',
             '-p', f'noise_seed:={args.noise_seed + len(list(out.iterdir()))}',
             '-p', 'publish_every_period:=true']
    nodes = (('robot_sim_node', ['-p', 'mode:=dynamic', '-p', f'plant_config:={plant_cfg}',
                                 '-p', f'robot_config:={model_cfg}'] + rate + noise),
             ('ik_node', ['-p', f'robot_config:={nominal_cfg}']),
             ('trajectory_node', ['-p', f'robot_config:={nominal_cfg}'] + rate),
             ('dynamics_node', ['-p', f'robot_config:={model_cfg}',
                                '-p', f'expected_period_s:={1.0 / args.rate_hz}']))
    procs = []
    client = None
    try:
        for node, extra in nodes:
            procs.append(NodeProcess(node, None, ['--params-file', str(cfg / f'{node}.yaml')]
                                     + extra, log_path=log_dir / f'{node}.log'))
        procs.append(NodeProcess('recorder_node', None, [
            '--params-file', str(cfg / 'recorder_node.yaml'), '-p', f'output_dir:={out}',
            '-p', f'bag_name:={name}', '-p', 'realtime_priority:=5'],
            log_path=log_dir / 'recorder_node.log'))
        robot = load_robot(nominal_cfg)
        client = IdentifyClient(robot)
        reason = client.wait_ready(procs)
        if not reason:
            while not client.follow.server_is_ready():
                client.executor.spin_once(timeout_sec=0.05)
            say(f'[{name}] nodes up after {time.monotonic() - t0:.1f} s (plant '
                f'{Path(plant_cfg).name}, model {Path(model_cfg).name})')
            result, reason = motion(client)
            client.spin_for(0.5)
    finally:
        if client is not None:
            client.close()
        codes = stop_all([p for p in procs if p.node == 'recorder_node'])
        codes.update(stop_all([p for p in procs if p.node != 'recorder_node']))
    if reason:
        raise BagError(f'{name}: {reason} (logs in {log_dir})')
    if not (bag_dir / 'metadata.yaml').is_file():
        raise BagError(f'{name}: no finished bag in {bag_dir} (exit codes {codes})')
    say(f'[{name}] done in {time.monotonic() - t0:.1f} s: {bag_dir}')
    return bag_dir, result


def tracking_rms(bag_dir, run):
    """RMS of reference - state per motor over the cycle (rad)."""
    series = read_run(bag_dir)
    a, b = cycle_window(series, run)
    w = (series.t_s >= a) & (series.t_s <= b)
    err = (series.q_ref - series.q)[w]
    err = err[np.all(np.isfinite(err), axis=1)]
    return np.sqrt(np.mean(err ** 2, axis=0))


def reference_plan(bag_dir):
    """Return the recorded /parabot/reference of a bag as a trajectory.SampledPlan."""
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory
    from parabot_model.trajectory import SampledPlan
    from .conversions import time_to_ns
    rows = []
    for m in bag.BagReader(bag_dir).messages(['/parabot/reference']):
        ref = deserialize_message(m.data, JointTrajectory)
        p = ref.points[0]
        idx = [list(ref.joint_names).index(j) for j in MOTOR_JOINTS]
        rows.append([time_to_ns(ref.header.stamp)] + [p.positions[i] for i in idx]
                    + [p.velocities[i] for i in idx] + [p.accelerations[i] for i in idx])
    a = np.array(sorted(rows))
    t = (a[:, 0] - a[0, 0]) * 1e-9
    keep = np.concatenate([[True], np.diff(t) > 0.0])
    a, t = a[keep], t[keep]
    qd, qdd = a[:, 5:9].copy(), a[:, 9:13].copy()
    qd[-1], qdd[-1] = 0.0, 0.0
    return SampledPlan(t, a[:, 1:5], qd, qdd, profile='recorded reference')


def replay_tracking(plan, models, plant):
    """RMS tracking error (4,) of simulate_plan on the plant, per controller model."""
    from parabot_model.simulation import simulate_plan
    out = {}
    for name, model in models.items():
        res = simulate_plan(model, plan, plant=plant, settle_s=0.0)
        out[name] = np.sqrt(np.mean((res.q_ref - res.q) ** 2, axis=0))
    return out


def run_end_to_end(args, robot, config):
    t_start = time.monotonic()
    out = Path(args.out).resolve()
    if out.exists() and any(out.iterdir()):
        raise BagError(f'{out} exists and is not empty (give another --out)')
    out.mkdir(parents=True, exist_ok=True)
    plant_path = str(Path(args.plant).resolve())
    plant = load_robot(plant_path)
    unloaded = str(unloaded_plant(plant_path, out / 'plant_unloaded.yaml'))
    base = base_parameters(robot)
    exc_file = Path(args.excitation) if args.excitation else config_dir() / 'excitation.yaml'
    if args.excitation_budget_s > 0.0 or not exc_file.is_file():
        budget = args.excitation_budget_s or 12.0
        say(f'optimising the excitation ({EXCITATION_PERIOD_S:g} s period, budget '
            f'{budget:g} s) ...')
        start = initial(robot, period_s=EXCITATION_PERIOD_S)
        opt = optimise(robot, base, start, time_budget_s=budget, progress=say)
        ex0, found = start, opt.excitation
        how = f'optimised now ({opt.evaluations} evaluations, {opt.seconds:.1f} s)'
    else:
        found, raw = load_excitation(exc_file)
        ex0 = initial(robot, period_s=found.period_s, seed=int(raw.get('seed', 0)))
        how = f'optimised offline ({exc_file}; python -m parabot_model.excitation)'
    q, qd, qdd = found.sample(np.linspace(0.0, found.period_s, 1000))
    torques = check_torques(robot, found.plan())
    if violation(robot, q, qd, qdd, robot.motor_torques(q, qd, qdd)) > 0.0 or not torques.ok:
        raise BagError(f'{exc_file}: the excitation leaves the limits of {config}'
                       + (f' ({torques.message})' if not torques.ok else ''))
    cond0 = condition_number(robot, base, ex0)
    cond1 = condition_number(robot, base, found)
    say(f'excitation cond(W): {cond0:.1f} before (random start), {cond1:.1f} after, {how}')
    opt = _Cond(cond0, cond1)
    ex = Fourier(found.q0, found.a, found.b, found.period_s, EXCITATION_PERIODS)
    plan = ex.plan(POINT_RATE_HZ)
    traj = joint_trajectory_msg(plan.t, plan.q, plan.qd, plan.qdd)
    (out / 'excitation.json').write_text(json.dumps(
        {**ex.as_dict(), 'cond_initial': opt.cond_initial,
         'cond_optimised': opt.cond_optimised}, indent=2) + '\n')

    def excite(client):
        return None, client.play(traj, ex.duration_s + 20.0)

    def cycle(client):
        return run_cycles(client, client.robot, 1, args.validation_speed_scale)

    # a ROS domain of its own (as the tests do): another bring-up on this machine (a demo in
    # domain 0) would otherwise answer /parabot/follow_trajectory or publish /joint_states
    if 'ROS_DOMAIN_ID' not in os.environ:
        os.environ['ROS_DOMAIN_ID'] = str(reserve_domain_id())
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    say(f'ROS domain {os.environ["ROS_DOMAIN_ID"]}')
    rclpy.init()
    try:
        bag_u, _ = run_phase('excitation_unloaded', out, unloaded, config, config, args,
                             excite)
        bag_l, _ = run_phase('excitation', out, plant_path, config, config, args, excite)
        bag_v, run_n = run_phase('validation_nominal', out, plant_path, config, config, args,
                                 cycle)
        summary = identify_bags(robot, config, [bag_l], [bag_u], [bag_v], out, args.cond_max,
                                plant=plant)
        identified = str(out / 'identified.yaml')
        bag_i, run_i = run_phase('validation_identified', out, plant_path, identified, config,
                                 args, cycle)
    finally:
        rclpy.try_shutdown()
    e_n, e_i = tracking_rms(bag_v, run_n), tracking_rms(bag_i, run_i)
    idx = [MOTOR_JOINTS.index(j) for j in VALIDATED]
    say('replaying the recorded validation reference offline on the plant (simulate_plan, '
        'no real-time load): nominal vs identified feedforward ...')
    rep = replay_tracking(reference_plan(bag_v), {'nominal': robot,
                                                  'identified': load_robot(identified)}, plant)
    r125 = {k: float(math.sqrt(np.mean(v[idx] ** 2))) for k, v in rep.items()}
    n125, i125 = (float(math.sqrt(np.mean(e[idx] ** 2))) for e in (e_n, e_i))
    summary['tracking'] = {
        'nominal_rms_rad': dict(zip(MOTOR_JOINTS, map(float, e_n))),
        'identified_rms_rad': dict(zip(MOTOR_JOINTS, map(float, e_i))),
        'nominal_rms_125_rad': n125, 'identified_rms_125_rad': i125,
        'reduction_pct': 100.0 * (1.0 - i125 / n125),
        'replay_nominal_rms_rad': dict(zip(MOTOR_JOINTS, map(float, rep['nominal']))),
        'replay_identified_rms_rad': dict(zip(MOTOR_JOINTS, map(float, rep['identified']))),
        'replay_nominal_rms_125_rad': r125['nominal'],
        'replay_identified_rms_125_rad': r125['identified'],
        'replay_reduction_pct': 100.0 * (1.0 - r125['identified'] / r125['nominal'])}
    summary['excitation'] = {'cond_initial': opt.cond_initial,
                             'cond_optimised': opt.cond_optimised}
    _rewrite(out / 'summary.json', json.dumps(summary, indent=2) + '\n')
    report = (out / 'report.md').read_text()
    report = report.replace('## Base parameters', tracking_section(summary).lstrip('\n')
                            + '## Base parameters', 1)
    report = report.replace('cond(W) of the records', f'Excitation: Fourier series, cond(W) '
                            f'{opt.cond_initial:.1f} before and {opt.cond_optimised:.1f} after '
                            f'the optimisation.\n\ncond(W) of the records', 1)
    _rewrite(out / 'report.md', report)
    for j in MOTOR_JOINTS:
        m = summary['motors'][j]
        say(f'{j}: held-out RMS torque error {m["validation_rms_error_nm"]:.4f} N.m = '
            f'{100 * m["validation_rms_error_nm"] / m["validation_rms_torque_nm"]:.2f} % of '
            f'{m["validation_rms_torque_nm"]:.3f} N.m RMS (nominal model '
            f'{m["nominal_rms_error_nm"]:.4f} N.m); tracking RMS '
            f'{1e3 * e_n[MOTOR_JOINTS.index(j)]:.3f} -> {1e3 * e_i[MOTOR_JOINTS.index(j)]:.3f} '
            f'mrad')
    say(f'payload {summary["payload_mass_kg"]:.4f} kg (plant '
        f'{plant.dynamics.model.bodies[4].mass_kg:g} kg)')
    say(f'RMS tracking error of the cycle, motors {", ".join(VALIDATED)}: nominal feedforward '
        f'{1e3 * n125:.3f} mrad, identified {1e3 * i125:.3f} mrad '
        f'({summary["tracking"]["reduction_pct"]:.1f} % less)')
    say(f'same reference replayed offline on the plant: nominal {1e3 * r125["nominal"]:.3f} '
        f'mrad, identified {1e3 * r125["identified"]:.3f} mrad '
        f'({summary["tracking"]["replay_reduction_pct"]:.1f} % less)')
    say(f'done in {time.monotonic() - t_start:.1f} s: {out}')
    return 0


class _Cond:
    def __init__(self, cond_initial, cond_optimised):
        self.cond_initial, self.cond_optimised = cond_initial, cond_optimised


def _rewrite(path, text):
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)
