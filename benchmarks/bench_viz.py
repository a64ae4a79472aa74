"""
viz_node's CPU under a 1 kHz /joint_states stream, against its view rate.

Part 1, in process (load-independent: CPU time of this process, every thread, including the
SDK's server threads that encode and send): a VizNode with one Foxglove client (in another
process) subscribed to every channel and reading; one view tick (deserialize the latest
/joint_states, frames of all bodies, FrameTransforms, torques, margin, tracking error, sent)
timed over many ticks. CPU per 100 Hz of view rate = 100 x the CPU time of one tick. Baselines
in the same run: robot.fk of one configuration and deserializing one JointState.

Part 2, across processes: robot_sim_node (kinematic, rate_hz 1000, SCHED_FIFO where allowed)
publishes /joint_states at 1 kHz; viz_node runs at each view rate in turn with one Foxglove
client subscribed to every channel and reading. The CPU of the viz_node process (utime + stime
from /proc/<pid>/stat over a window, in % of one core) is measured at each rate, and the slope
by least squares gives the CPU added per 100 Hz of view rate. Baseline in the same run: the
same viz_node with no client (nothing is encoded; it still takes the 1 kHz stream). Also
printed: the rate the client received FrameTransforms at.

Usage: .venv/bin/python benchmarks/bench_viz.py [--window-s 6] [--rates 50,100,200,400]
"""

import argparse
import asyncio
import json
import multiprocessing
import os
import socket
import sys
import threading
import time

import numpy as np
from parabot_control.processes import config_dir, NodeProcess, reserve_domain_id, stop_all
import websockets

SUBPROTOCOL = 'foxglove.sdk.v1'
TF_TOPIC = '/parabot/viz/tf'
TICKS = os.sysconf('SC_CLK_TCK')
# part 2: viz_node at SCHED_FIFO 5 (below the sim's 10, where allowed), so that on a loaded
# machine it runs its ticks and the measure is of the node, not of the load
REALTIME_PRIORITY = 5


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def cpu_s(pid):
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS      # utime, stime


class Client(threading.Thread):
    """A Foxglove client that subscribes to every channel and reads until stopped."""

    def __init__(self, port):
        super().__init__(daemon=True)
        self.port = port
        self.tf_times = []
        self.ready = threading.Event()
        self.stop = threading.Event()

    def run(self):
        asyncio.run(self._main())

    async def _main(self):
        url = f'ws://127.0.0.1:{self.port}'
        async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            channels = {}
            while len(channels) < 5:
                msg = await ws.recv()
                if isinstance(msg, str) and json.loads(msg).get('op') == 'advertise':
                    channels.update({c['id']: c['topic']
                                     for c in json.loads(msg)['channels']})
            subs = {k + 1: cid for k, cid in enumerate(sorted(channels))}
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': k, 'channelId': c} for k, c in subs.items()]}))
            self.ready.set()
            while not self.stop.is_set():
                try:
                    raw = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                if isinstance(raw, bytes) and raw[0] == 1:
                    sub = int.from_bytes(raw[1:5], 'little')
                    if channels[subs[sub]] == TF_TOPIC:
                        self.tf_times.append(time.monotonic())


def _client_process(port, ready, stop, count):
    client = Client(port)
    client.start()
    client.ready.wait(30.0)
    ready.set()
    stop.wait()
    count.value = len(client.tf_times)
    client.stop.set()
    client.join(5.0)


def wait_port(port, proc, timeout_s=60.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not proc.running():
            raise RuntimeError(f'viz_node exited with {proc.proc.returncode}')
        try:
            with socket.create_connection(('127.0.0.1', port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.1)
    raise RuntimeError('viz_node did not open its port')


def measure(rate_hz, window_s, with_client):
    port = free_port()
    viz = NodeProcess('viz_node', config_dir() / 'viz_node.yaml',
                      ['-p', f'port:={port}', '-p', f'rate_hz:={rate_hz}',
                       '-p', f'realtime_priority:={REALTIME_PRIORITY}'],
                      log_path=f'/tmp/bench_viz_{os.getpid()}.log')
    client = None
    try:
        wait_port(port, viz)
        if with_client:
            client = Client(port)
            client.start()
            if not client.ready.wait(30.0):
                raise RuntimeError('the client did not subscribe')
        time.sleep(2.0)                          # warm-up: discovery, first messages
        c0, t0 = cpu_s(viz.pid), time.monotonic()
        n0 = len(client.tf_times) if client else 0
        time.sleep(window_s)
        c1, t1 = cpu_s(viz.pid), time.monotonic()
        n1 = len(client.tf_times) if client else 0
        return 100.0 * (c1 - c0) / (t1 - t0), (n1 - n0) / (t1 - t0)
    finally:
        if client is not None:
            client.stop.set()
            client.join(5.0)
        stop_all([viz])


def per_tick(ticks=3000):
    """(us of CPU per view tick, per scene tick, per fk, per JointState deserialization)."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message
    from parabot_control.conversions import joint_state_all, reference_msg
    from parabot_control.viz_node import VizNode
    from sensor_msgs.msg import JointState
    rclpy.init()
    port = free_port()
    node = VizNode(parameter_overrides=[Parameter('port', value=port)])
    ctx = multiprocessing.get_context('spawn')
    ready, stop, count = ctx.Event(), ctx.Event(), ctx.Value('i', 0)
    client = ctx.Process(target=_client_process, args=(port, ready, stop, count))
    client.start()
    deadline = time.monotonic() + 30.0
    while not ready.is_set():
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise RuntimeError('the client did not subscribe')
    robot = node.robot
    rng = np.random.default_rng(3)
    q_home = np.asarray(robot.home)
    qs = q_home + rng.uniform(-0.2, 0.2, size=(ticks, 4))
    msgs = [serialize_message(joint_state_all(robot.joint_angles(q), effort=np.zeros(7)))
            for q in qs]
    node._on_reference(reference_msg(q_home, np.zeros(4), np.zeros(4), 0))
    time.sleep(1.0)
    c0, t0 = time.process_time(), time.thread_time()
    for m in msgs:
        node.latest = m
        node._on_tick()
    tick_us = (time.process_time() - c0) / ticks * 1e6
    thread_us = (time.thread_time() - t0) / ticks * 1e6
    c0 = time.process_time()
    for _ in range(200):
        node._on_scene_tick()
    scene_us = (time.process_time() - c0) / 200 * 1e6
    c0 = time.process_time()
    for q in qs:
        robot.fk(q)
    fk_us = (time.process_time() - c0) / ticks * 1e6
    c0 = time.process_time()
    for m in msgs:
        deserialize_message(m, JointState)
    des_us = (time.process_time() - c0) / ticks * 1e6
    time.sleep(1.0)
    stop.set()
    client.join(10.0)
    received = count.value
    node.destroy_node()
    rclpy.try_shutdown()
    return tick_us, thread_us, scene_us, fk_us, des_us, received


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--window-s', type=float, default=6.0)
    p.add_argument('--rates', default='50,100,200,400')
    args = p.parse_args(argv)
    rates = [float(r) for r in args.rates.split(',')]
    os.environ.setdefault('ROS_DOMAIN_ID', str(reserve_domain_id()))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print(f'load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    tick_us, thread_us, scene_us, fk_us, des_us, received = per_tick()
    print(f'part 1 (CPU time, all threads of the process): view tick {tick_us:.0f} us '
          f'({thread_us:.0f} us in the ticking thread; client received {received} '
          f'FrameTransforms), scene tick {scene_us:.0f} us; baselines robot.fk {fk_us:.1f} '
          f'us, deserialize JointState {des_us:.1f} us')
    print(f'  -> CPU added per 100 Hz of view rate: {tick_us * 100 / 1e4:.2f} % of a core '
          f'(+ the scene at scene_rate_hz: {scene_us * 10 / 1e4:.2f} % at 10 Hz)')
    sim = NodeProcess('robot_sim_node', config_dir() / 'robot_sim_node.yaml',
                      ['-p', 'rate_hz:=1000.0'], log_path=f'/tmp/bench_viz_sim_{os.getpid()}.log')
    try:
        time.sleep(3.0)
        base_cpu, _ = measure(rates[0], args.window_s, with_client=False)
        print(f'baseline: viz_node at {rates[0]:g} Hz, no client: {base_cpu:.1f} % of a core')
        rows = []
        for r in rates:
            cpu, got = measure(r, args.window_s, with_client=True)
            rows.append((r, cpu, got))
            print(f'view {r:6.0f} Hz, one client: {cpu:5.1f} % of a core, client got '
                  f'FrameTransforms at {got:6.1f} Hz')
        x = np.array([r for r, _, _ in rows])
        y = np.array([c for _, c, _ in rows])
        slope = np.polyfit(x, y, 1)[0] * 100.0
        print(f'CPU added per 100 Hz of view rate (least squares over {len(rows)} rates): '
              f'{slope:.2f} % of a core')
        print(f'load average at end: {os.getloadavg()[0]:.1f}')
        if not sim.running():
            print('robot_sim_node stopped during the run', file=sys.stderr)
            return 1
    finally:
        stop_all([sim])
    return 0


if __name__ == '__main__':
    sys.exit(main())
