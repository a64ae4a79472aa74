"""
`make identify`: identify the arm's dynamics from its own MCAP bags and feed the model back.

Two ways to run it (python -m parabot_control.identify ...):

* **From bags**: ``--bag B [--bag B2 ...] [--unloaded-bag U ...] --validation-bag V --out DIR``.
  B: /joint_states recorded with the payload on (positions, velocities, effort = the torque the
  drives applied), U: the same arm without the payload (then the payload is separated from
  body 3, see parabot_model.identification.identify_arm), V: a held-out bag (not fitted) on
  which the measured torque is compared with the identified and the nominal model's.
* **End to end**: ``--plant PLANT.yaml [--out DIR]`` (default DIR bags/identify_<date>_<time>):
  optimises a Fourier excitation (cond(W) before/after printed), then for each phase starts
  the dynamic bring-up (robot_sim_node integrating PLANT with measurement noise, ik_node,
  trajectory_node, dynamics_node on the nominal config/parabot.yaml) and recorder_node, and:
  1. plays the excitation on the arm without its payload (PLANT with the payload part at 0 kg:
     what an operator does by taking the load off) through /parabot/follow_trajectory,
  2. plays it with the payload, 3. runs the demo's pick-and-place cycle (the held-out
  validation bag), then identifies from these bags and 4. runs the cycle again with
  dynamics_node and the sim's controller model on identified.yaml, and prints the RMS tracking
  error of the cycle with the nominal and with the identified feedforward. Each phase's
  processes are stopped by PID (SIGINT, recorder first).

Output in DIR (written only when the identification succeeded; a failure leaves no partial
file): identified.yaml (a robot config load_robot reads: the nominal one with
design.standard_parameters and the drives' rotor inertia and friction identified),
report.md + validation_torques.png, summary.json, and in end-to-end mode the bags and logs.
A bag without /joint_states, without effort, too short, or too poorly excited
(cond(W) > --cond-max) gives one line naming what is missing, exit status 2.
"""

import argparse
import os
from pathlib import Path
import sys
import time

from parabot_model import identification as idn
from parabot_model import load_robot
from parabot_model.description import ConfigError

from .identify_offline import BagError, identify_bags, say

DEFAULT_NOISE = {'effort_noise_nm': 0.05, 'position_noise_rad': 1e-4,
                 'velocity_noise_rad_s': 2e-3}


# --------------------------------------------------------------------------------------------
def parse_args(argv):
    root = Path(os.environ.get('PARABOT_ROOT', Path.cwd()))
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--plant', help='end to end: the plant robot YAML robot_sim_node integrates')
    p.add_argument('--bag', action='append', default=[], help='a bag with the payload on')
    p.add_argument('--unloaded-bag', action='append', default=[],
                   help='a bag of the same arm without the payload')
    p.add_argument('--validation-bag', action='append', default=[],
                   help='a held-out bag (compared, not fitted)')
    p.add_argument('--out', default=None,
                   help='output directory (default: bags/identify_<date>_<time>)')
    p.add_argument('--config', default=None,
                   help='the nominal robot config (default: the installed config/parabot.yaml)')
    p.add_argument('--cond-max', type=float, default=idn.COND_MAX,
                   help='refuse records whose cond(W) is above this (default: %(default)g)')
    p.add_argument('--validation-speed-scale', type=float, default=0.5,
                   help='end to end: Move speed_scale of the validation cycle (default: '
                        '%(default)g: at 1.0 the example plant, 8.5 N.m of its 9 N.m just to '
                        'hold joint5 at home, saturates throughout)')
    p.add_argument('--excitation', default=None,
                   help='end to end: the excitation file (default: config/excitation.yaml, '
                        'written by python -m parabot_model.excitation)')
    p.add_argument('--excitation-budget-s', type=float, default=0.0,
                   help='end to end: > 0 optimises the excitation now for this long instead '
                        'of reading --excitation (default: %(default)g)')
    p.add_argument('--rate-hz', type=float, default=250.0)
    for name, value in DEFAULT_NOISE.items():
        p.add_argument('--' + name.replace('_', '-'), type=float, default=value,
                       help=f'end to end: robot_sim_node {name} (default: %(default)g)')
    p.add_argument('--noise-seed', type=int, default=1)
    args = p.parse_args(argv)
    if args.out is None:
        args.out = str(root / 'bags' / time.strftime('identify_%Y%m%d_%H%M%S'))
    if not args.plant and not (args.bag and args.validation_bag):
        p.error('give --plant PLANT.yaml (end to end), or --bag and --validation-bag')
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from .node_util import installed_robot_config
    config = args.config or installed_robot_config()
    try:
        robot = load_robot(config)
        if args.plant:
            from .identify_run import run_end_to_end
            return run_end_to_end(args, robot, config)
        identify_bags(robot, config, args.bag, args.unloaded_bag, args.validation_bag,
                      args.out, args.cond_max)
    except (BagError, ConfigError, OSError) as exc:
        say(f'error: {exc}')
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
