"""
Start every parabot node with its parameter file; stop them all cleanly on Ctrl-C.

bringup: start every parabot node with its parameter file (config/<node>.yaml) and stop them
all cleanly on Ctrl-C (SIGINT to each PID, then wait). The embedded stand-in for
`ros2 launch parabot_control parabot.launch.py` (launch/ has that file for full ROS installs).

Usage: bringup [--nodes ik_node,trajectory_node,...] [--sim-mode dynamic|kinematic]
               [--record [--bag-dir DIR]]

Default nodes: robot_sim_node, ik_node, trajectory_node, dynamics_node; --record adds
recorder_node (config/recorder_node.yaml: a bag under bags/, or DIR), started last and stopped
first so that the bag holds the whole session. player_node needs a bag (`make replay`) and
reference_echo_node is a benchmark baseline: neither is started by default.
"""

import argparse
import signal
import sys
import time

from .processes import config_dir, NodeProcess, stop_all

DEFAULT_NODES = ('robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node')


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
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--nodes', default=','.join(DEFAULT_NODES),
                        help='comma-separated node executables (default: %(default)s)')
    parser.add_argument('--sim-mode', choices=('dynamic', 'kinematic'), default=None,
                        help='override robot_sim_node mode')
    parser.add_argument('--record', action='store_true',
                        help='also record the session with recorder_node')
    parser.add_argument('--bag-dir', default=None,
                        help='with --record: the directory the bag goes in (default: bags/)')
    args = parser.parse_args(argv)
    if args.bag_dir and not args.record:
        parser.error('--bag-dir needs --record')
    nodes = [n for n in args.nodes.split(',') if n]
    extra = {}
    if args.sim_mode:
        extra['robot_sim_node'] = ['-p', f'mode:={args.sim_mode}']
    if args.record:
        nodes = [n for n in nodes if n != 'recorder_node'] + ['recorder_node']
        if args.bag_dir:
            extra['recorder_node'] = ['-p', f'output_dir:={args.bag_dir}']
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
