"""
Start every parabot node with its parameter file; stop them all cleanly on Ctrl-C.

bringup: start every parabot node with its parameter file (config/<node>.yaml) and stop them
all cleanly on Ctrl-C (SIGINT to each PID, then wait). The embedded stand-in for
`ros2 launch parabot_control parabot.launch.py` (launch/ has that file for full ROS installs).

Usage: bringup [--nodes ik_node,trajectory_node,...] [--sim-mode dynamic|kinematic]
               [--record [--bag-dir DIR]] [--viz [--viz-port PORT]]
               [--replay BAG [player -p overrides]] [--robot-config PATH]

Default nodes: robot_sim_node, ik_node, trajectory_node, dynamics_node; --record adds
recorder_node (config/recorder_node.yaml: a bag under bags/, or DIR), started last and stopped
first so that the bag holds the whole session. player_node needs a bag (`make replay`) and
reference_echo_node is a benchmark baseline: neither is started by default. --viz adds
viz_node (config/viz_node.yaml: the Foxglove view on ws://127.0.0.1:8765). --replay BAG runs
player_node on BAG instead of the default nodes, staying up after the bag has played (with
--viz: watch it in Foxglove); further `-p name:=value` arguments go to player_node.
--robot-config PATH gives every node that reads the robot description (ROBOT_CONFIG_NODES)
`-p robot_config:=PATH` (checked first: a file that does not load is one line, exit 2).
"""

import argparse
import os
import signal
import sys
import time

from .processes import config_dir, NodeProcess, stop_all

DEFAULT_NODES = ('robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node')
# the nodes with a `robot_config` parameter (node_util.robot_config_parameter)
ROBOT_CONFIG_NODES = ('robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node',
                      'viz_node')


def robot_config_overrides(path):
    """
    Return ({node: ['-p', 'robot_config:=ABS']}, '') for a robot YAML, or ({}, reason).

    The file is loaded once here, so that a bad one is refused before any node starts (the
    reason names the path and the ConfigError's key and value).
    """
    from parabot_model import ConfigError, load_robot
    absolute = os.path.abspath(path)
    try:
        load_robot(absolute)
    except (ConfigError, OSError) as exc:
        return {}, f'--robot-config {path}: {exc}'
    return {node: ['-p', f'robot_config:={absolute}'] for node in ROBOT_CONFIG_NODES}, ''


def start_nodes(nodes, extra_args=None, env=None, log_dir=None):
    """Start `nodes` with config/<node>.yaml; returns the NodeProcess list (already started)."""
    cfg = config_dir()
    procs = []
    try:
        for node in nodes:
            params = cfg / f'{node}.yaml'
            ros_args = list((extra_args or {}).get(node, ()))
            log = (log_dir / f'{node}.log') if log_dir else None
            procs.append(NodeProcess(node, params if params.is_file() else None, ros_args,
                                     env=env, log_path=log))
    except Exception:
        stop_all(procs)
        raise
    return procs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--nodes', default=','.join(DEFAULT_NODES),
                        help='comma-separated node executables (default: %(default)s)')
    parser.add_argument('--sim-mode', choices=('dynamic', 'kinematic'), default=None,
                        help='override robot_sim_node mode')
    parser.add_argument('--record', action='store_true',
                        help='also record the session with recorder_node')
    parser.add_argument('--bag-dir', default=None,
                        help='with --record: the directory the bag goes in (default: bags/)')
    parser.add_argument('--viz', action='store_true',
                        help='also start viz_node (Foxglove view, config/viz_node.yaml)')
    parser.add_argument('--viz-port', type=int, default=None,
                        help="with --viz: viz_node's port (default: config/viz_node.yaml)")
    parser.add_argument('--replay', metavar='BAG', default=None,
                        help='replay BAG with player_node instead of the default nodes')
    parser.add_argument('--robot-config', metavar='PATH', default=None,
                        help='robot description YAML for every node (default: the installed '
                             'config/parabot.yaml)')
    args, player_args = parser.parse_known_args(argv)
    if args.bag_dir and not args.record:
        parser.error('--bag-dir needs --record')
    if player_args and not args.replay:
        parser.error(f'unrecognized arguments: {" ".join(player_args)}')
    nodes = [n for n in args.nodes.split(',') if n]
    extra = {}
    if args.replay:
        nodes = ['player_node']
        extra['player_node'] = ['-p', f'bag:={os.path.abspath(args.replay)}',
                                '-p', 'exit_when_done:=false'] + player_args
    if args.viz_port is not None and not args.viz:
        parser.error('--viz-port needs --viz')
    if args.viz and 'viz_node' not in nodes:
        nodes.append('viz_node')
    if args.viz_port is not None:
        extra['viz_node'] = ['-p', f'port:={args.viz_port}']
    if args.sim_mode:
        extra['robot_sim_node'] = ['-p', f'mode:={args.sim_mode}']
    if args.record:
        nodes = [n for n in nodes if n != 'recorder_node'] + ['recorder_node']
        if args.bag_dir:
            extra['recorder_node'] = ['-p', f'output_dir:={args.bag_dir}']
    if args.robot_config:
        overrides, reason = robot_config_overrides(args.robot_config)
        if reason:
            print(f'bringup: {reason}', file=sys.stderr, flush=True)
            return 2
        for node, more in overrides.items():
            extra[node] = extra.get(node, []) + more
    stop = {'flag': False}

    def _on_signal(signum, frame):
        stop['flag'] = True

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    procs = start_nodes(nodes, extra)
    print(f'bringup: started {", ".join(f"{p.node} (pid {p.pid})" for p in procs)}; '
          f'Ctrl-C stops them all', flush=True)
    code = 0
    while not stop['flag']:
        dead = [p for p in procs if not p.running()]
        if dead:
            print(f'bringup: {dead[0].node} exited with code {dead[0].proc.returncode}; '
                  f'stopping the others', file=sys.stderr, flush=True)
            code = 1
            break
        time.sleep(0.2)
    codes = stop_all(procs)
    print('bringup: stopped ' + ', '.join(f'{n} ({c})' for n, c in codes.items()), flush=True)
    return code


if __name__ == '__main__':
    sys.exit(main())
