"""
viz_node over the Foxglove WebSocket protocol, fed by a running robot_sim_node.

A `websockets` client speaks the Foxglove WebSocket protocol v1 as Foxglove does (spec:
github.com/foxglove/ws-protocol docs/spec.md): serverInfo and advertise (JSON text), subscribe,
then binary Message Data frames (opcode 0x01, uint32 subscription id, uint64 log time,
payload). foxglove-sdk's server names that protocol `foxglove.sdk.v1` in the handshake
(rust/foxglove/src/websocket/handshake.rs); it answers 400 to `foxglove.websocket.v1`. The
payloads are decoded with google.protobuf from the FileDescriptorSet the server advertises, not
with our code. Independent expectations: the tool frame composed down the received transforms
equals robot.fk of the /joint_states message with the same stamp (recorded by this process's
own subscription), the two frames of the cut joint7 coincide in the base frame, the view comes
at >= 50 Hz, and a client that never reads does not slow a client that does.
"""

import asyncio
import base64
import json
import math
import socket
import struct
import threading
import time

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
import numpy as np
from parabot_control.conversions import joint_trajectory_msg, reference_msg
from parabot_control.processes import config_dir
from parabot_model import load_robot
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
import websockets
import yaml

SUBPROTOCOL = 'foxglove.sdk.v1'
TF_TOPIC = '/parabot/viz/tf'
TOPICS = {TF_TOPIC, '/parabot/viz/scene', '/parabot/viz/motor_torques',
          '/parabot/viz/singularity', '/parabot/viz/tracking_error'}
VIEW_RATE_HZ = 100.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def quaternion_matrix(x, y, z, w):
    """Rotation of a unit quaternion (Hamilton convention, written out by hand)."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def message_class(channel):
    """Return the protobuf class of an advertised channel, built from its FileDescriptorSet."""
    assert channel['encoding'] == 'protobuf', channel
    assert channel['schemaEncoding'] == 'protobuf', channel
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel['schemaName']))


class Peer:
    """This process's node: streams references to the sim and records its /joint_states."""

    def __init__(self, context):
        self.node = rclpy.create_node('viz_test_peer', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.states = {}                   # stamp ns -> motor angles
        self.pub = self.node.create_publisher(JointTrajectory, '/parabot/reference', 10)
        self.plan_pub = self.node.create_publisher(JointTrajectory,
                                                   '/parabot/planned_trajectory', 10)
        # a plan of 5 configurations (motor order), sent every 0.5 s (a late subscriber too)
        self.plan_q = np.array([self.reference(t) for t in np.linspace(0.0, 4.0, 5)])
        self.node.create_subscription(JointState, '/joint_states', self._on_state, 100)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.monotonic()

    def _on_state(self, msg):
        pos = dict(zip(msg.name, msg.position))
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.states[ns] = np.array([pos['joint1'], pos['joint2'], pos['joint5'], pos['joint4']])

    def reference(self, t):
        """Return a slow motion inside the joint limits (rad): every motor moves."""
        return np.array([0.6 * math.sin(0.7 * t), -1.4 + 0.3 * math.sin(0.5 * t),
                         -3.0 + 0.3 * math.cos(0.6 * t), 1.0 * math.sin(0.9 * t)])

    def _run(self):
        next_pub = next_plan = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_plan:
                self.plan_pub.publish(joint_trajectory_msg(
                    np.arange(5) * 1.0, self.plan_q, np.zeros_like(self.plan_q),
                    np.zeros_like(self.plan_q)))
                next_plan = now + 0.5
            if now >= next_pub:
                q = self.reference(now - self.t0)
                self.pub.publish(reference_msg(q, np.zeros(4), np.zeros(4), time.time_ns()))
                next_pub = now + 0.01
            self.executor.spin_once(timeout_sec=0.002)

    def close(self):
        self.stop.set()
        self.thread.join(5.0)
        self.node.destroy_node()


async def _recv_json(ws, op, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        raw = await asyncio.wait_for(ws.recv(), deadline - time.monotonic())
        if isinstance(raw, str):
            msg = json.loads(raw)
            if msg.get('op') == op:
                return msg
    raise AssertionError(f'no {op!r} message within {timeout_s} s')


async def _session(port, listen_s, stalled_clients=0):
    """
    Connect, check serverInfo and the channels, subscribe to all, collect for listen_s.

    Returns the channels and [(receive time, channel, log time, payload)]; `stalled_clients`
    other clients subscribe to everything and never read.
    """
    url = f'ws://127.0.0.1:{port}'
    stalled = []
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = await _recv_json(ws, 'serverInfo', 10.0)
        assert 'name' in info and isinstance(info.get('capabilities'), list), info
        channels = {}
        deadline = time.monotonic() + 10.0
        while not TOPICS <= {c['topic'] for c in channels.values()}:
            assert time.monotonic() < deadline, f'advertised: {channels}'
            adv = await _recv_json(ws, 'advertise', deadline - time.monotonic())
            channels.update({c['id']: c for c in adv['channels']})
        subs = {k + 1: cid for k, cid in enumerate(sorted(channels))}
        for _ in range(stalled_clients):
            other = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None,
                                             max_queue=1)
            await other.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': k, 'channelId': c} for k, c in subs.items()]}))
            stalled.append(other)
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': k, 'channelId': c} for k, c in subs.items()]}))
        received = []
        end = time.monotonic() + listen_s
        while time.monotonic() < end:
            try:
                raw = await asyncio.wait_for(ws.recv(), end - time.monotonic())
            except asyncio.TimeoutError:
                break
            if isinstance(raw, bytes) and raw[0] == 0x01:
                sub_id, log_time = struct.unpack_from('<IQ', raw, 1)
                received.append((time.monotonic(), channels[subs[sub_id]], log_time, raw[13:]))
        # a stalled client that goes away abruptly, the other stays connected and unread
        if stalled:
            stalled[0].transport.abort()
    for other in stalled[1:]:
        other.transport.abort()
    return channels, received


@pytest.fixture
def viz(node_processes, ros_context, tmp_path):
    port = free_port()
    sim = node_processes('robot_sim_node', config_dir() / 'robot_sim_node.yaml',
                         log_path=tmp_path / 'sim.log')
    viz = node_processes('viz_node', config_dir() / 'viz_node.yaml',
                         ros_args=['-p', f'port:={port}', '-p', f'rate_hz:={VIEW_RATE_HZ}',
                                   # below the sim (10): the test measures the node, not the
                                   # machine's load (normal scheduling where refused)
                                   '-p', 'realtime_priority:=5'],
                         log_path=tmp_path / 'viz.log')
    peer = Peer(ros_context)
    peer.thread.start()
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(('127.0.0.1', port), timeout=0.5):
                break
        except OSError:
            assert viz.running(), (tmp_path / 'viz.log').read_text()
            time.sleep(0.1)
    deadline = time.monotonic() + 30.0
    while not peer.states and time.monotonic() < deadline:
        time.sleep(0.05)
    assert peer.states, (tmp_path / 'sim.log').read_text()
    # viz_node has discovered this process's plan and reference publishers (seen once in a full
    # run: matched only after the 3 s a test listens, so no planned path was drawn)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not (peer.plan_pub.get_subscription_count() >= 1
                                               and peer.pub.get_subscription_count() >= 2):
        time.sleep(0.05)
    assert peer.plan_pub.get_subscription_count() >= 1, (tmp_path / 'viz.log').read_text()
    assert peer.pub.get_subscription_count() >= 2, (tmp_path / 'viz.log').read_text()
    yield port, peer, sim, viz
    peer.close()


def _tool_and_cut(transforms):
    """Pose in base_link of tool0 and of both cut-joint frames, composed down the tree."""
    local = {}
    parent_of = {}
    for tf in transforms:
        T = np.eye(4)
        T[:3, :3] = quaternion_matrix(tf.rotation.x, tf.rotation.y, tf.rotation.z,
                                      tf.rotation.w)
        T[:3, 3] = [tf.translation.x, tf.translation.y, tf.translation.z]
        local[tf.child_frame_id] = T
        parent_of[tf.child_frame_id] = tf.parent_frame_id

    def pose(name):
        T = np.eye(4)
        while name != 'base_link':
            T = local[name] @ T
            name = parent_of[name]
        return T
    return pose('tool0'), pose('joint7_link6'), pose('joint7_link3')


def test_frames_over_websocket_match_fk_of_the_sims_joint_states(viz):
    port, peer, _, viz_proc = viz
    robot = load_robot()
    channels, received = asyncio.run(_session(port, listen_s=3.0))
    tf_msgs = [(t, log_time, p) for t, c, log_time, p in received if c['topic'] == TF_TOPIC]
    assert len(tf_msgs) >= 2, f'{len(received)} messages, none on {TF_TOPIC}'
    span = tf_msgs[-1][0] - tf_msgs[0][0]
    rate = (len(tf_msgs) - 1) / span
    assert rate >= 50.0, f'{len(tf_msgs)} FrameTransforms in {span:.2f} s: {rate:.1f} Hz'
    cls = message_class(next(c for c in channels.values() if c['topic'] == TF_TOPIC))
    expected_frames = {'base_link', 'tool0', 'joint7_link6', 'joint7_link3'} | {
        f'link{i}' for i in range(1, 7)}
    checked = 0
    moved = []
    for _, log_time, payload in tf_msgs:
        msg = cls.FromString(payload)
        names = {tf.child_frame_id for tf in msg.transforms} | {
            tf.parent_frame_id for tf in msg.transforms}
        assert names == expected_frames, names
        stamp = msg.transforms[0].timestamp
        ns = stamp.seconds * 1_000_000_000 + stamp.nanos
        assert ns == log_time
        q = peer.states.get(ns)
        if q is None:
            continue                       # a state this process has not received (yet)
        T_tool, T_cut6, T_cut3 = _tool_and_cut(msg.transforms)
        fk = robot.fk(q)
        assert np.abs(T_tool[:3, 3] - fk[:3, 3]).max() <= 1e-9, (T_tool, fk, q)
        assert np.abs(T_tool[:3, :3] - fk[:3, :3]).max() <= 1e-9
        assert np.linalg.norm(T_cut6[:3, 3] - T_cut3[:3, 3]) <= 1e-9, (T_cut6, T_cut3)
        assert np.abs(T_cut6[:3, :3] - T_cut3[:3, :3]).max() <= 1e-9
        moved.append(q)
        checked += 1
    assert checked >= 0.8 * len(tf_msgs), f'{checked} of {len(tf_msgs)} matched a stamp'
    # the arm moved while we watched: the check ran on many poses, not on one
    assert np.ptp(np.array(moved), axis=0).min() > 1e-3
    # torques against their limits: the limit is design.drives.<joint>.peak_torque_nm
    with open(robot.description.source) as f:
        drives = yaml.safe_load(f)['design']['drives']
    torque = [json.loads(p) for _, c, _, p in received
              if c['topic'] == '/parabot/viz/motor_torques']
    assert torque, 'no motor torques'
    for j in ('joint1', 'joint2', 'joint5', 'joint4'):
        assert torque[-1][f'{j}_limit_nm'] == drives[j]['peak_torque_nm']
        assert math.isfinite(torque[-1][f'{j}_nm'])
    margin = [json.loads(p)['measure'] for _, c, _, p in received
              if c['topic'] == '/parabot/viz/singularity']
    assert margin and all(0.0 < m < 1.0 for m in margin)
    scene_cls = message_class(next(c for c in channels.values()
                                   if c['topic'] == '/parabot/viz/scene'))
    scenes = [scene_cls.FromString(p) for _, c, _, p in received
              if c['topic'] == '/parabot/viz/scene']
    ids = {e.id for s in scenes for e in s.entities}
    assert {'upper_arm_tube', 'forearm_tube', 'crank_tube', 'coupler_tube',
            'tool_trail'} <= ids, ids
    # the planned tool path: fk of each planned configuration, in base_link
    paths = [e for s in scenes for e in s.entities if e.id == 'planned_path' and e.lines
             and len(e.lines[0].points) == len(peer.plan_q)]
    assert paths, 'no planned path drawn'
    assert paths[-1].frame_id == 'base_link'
    drawn = np.array([[p.x, p.y, p.z] for p in paths[-1].lines[0].points])
    np.testing.assert_allclose(drawn, robot.fk(peer.plan_q)[:, :3, 3], atol=1e-12)
    assert viz_proc.running()


def test_a_client_that_never_reads_does_not_slow_the_stream(viz):
    """
    Two stalled clients (one then drops): the reading one still gets >= 50 Hz.

    Both subscribe to everything and never read; viz_node keeps running.
    """
    port, _, _, viz_proc = viz
    _, received = asyncio.run(_session(port, listen_s=4.0, stalled_clients=2))
    tf_times = [t for t, c, _, _ in received if c['topic'] == TF_TOPIC]
    # the last 2 s, when the stalled clients' backlogs are long full
    late = [t for t in tf_times if t >= tf_times[-1] - 2.0]
    rate = (len(late) - 1) / (late[-1] - late[0])
    assert rate >= 50.0, f'{rate:.1f} Hz with two stalled clients'
    _, received = asyncio.run(_session(port, listen_s=1.5))
    assert sum(1 for _, c, _, _ in received if c['topic'] == TF_TOPIC) >= 50
    assert viz_proc.running()


def test_a_port_in_use_is_one_line_and_exit_2(node_processes, tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        s.listen(1)
        port = s.getsockname()[1]
        log = tmp_path / 'viz.log'
        proc = node_processes('viz_node', ros_args=['-p', f'port:={port}'], log_path=log)
        proc.proc.wait(60.0)
    assert proc.proc.returncode == 2, log.read_text()
    lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
    assert lines[-1].startswith(f'viz_node: parameter port={port}: allowed '), lines
    assert 'Traceback' not in log.read_text()


def test_a_view_rate_below_50_hz_is_refused(node_processes, tmp_path):
    log = tmp_path / 'viz.log'
    proc = node_processes('viz_node', ros_args=['-p', 'rate_hz:=10.0', '-p', 'port:=0'],
                          log_path=log)
    proc.proc.wait(60.0)
    assert proc.proc.returncode == 2, log.read_text()
    assert 'viz_node: parameter rate_hz=10.0: allowed [50, 1000]' in log.read_text()


def test_view_launch_file_matches_the_urdf_the_sim_and_the_rviz_config():
    """
    The view launch file loads our URDF, our sim and an RViz config that shows it.

    launch/view.launch.py is for a full ROS install only (no launch, robot_state_publisher or
    RViz wheels), so it is read without running it: the URDF exists, the RViz config shows
    that URDF's root frame, and every moving joint of the URDF is one the sim publishes.
    """
    import ast
    import xml.etree.ElementTree as ET
    from parabot_model.description import ALL_JOINTS
    root = config_dir().parent
    pkg = root / 'ros_ws' / 'src' / 'parabot_control'
    path = pkg / 'launch' / 'view.launch.py'
    tree = ast.parse(path.read_text())
    consts = {t.id: ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
              for t in n.targets if isinstance(t, ast.Name)}
    text = path.read_text()
    for arg in ('sim', 'rviz'):
        assert f"DeclareLaunchArgument('{arg}'" in text
    for executable in ("executable='robot_state_publisher'", "executable='rviz2'",
                       'executable=SIM'):
        assert executable in text
    urdf = root / 'ros_ws' / 'src' / consts['URDF'][0] / consts['URDF'][1] / consts['URDF'][2]
    rviz = pkg / consts['RVIZ_CONFIG'][1] / consts['RVIZ_CONFIG'][2]
    assert (config_dir() / f"{consts['SIM']}.yaml").is_file()
    robot = ET.parse(urdf).getroot()
    # the kinematic joints are the robot's direct children (<ros2_control> has <joint> too)
    children = {j.find('child').get('link') for j in robot.findall('joint')}
    roots = [link.get('name') for link in robot.iter('link') if link.get('name') not in children]
    assert roots == ['base_link']
    moving = [j.get('name') for j in robot.findall('joint') if j.get('type') != 'fixed']
    assert moving and set(moving) <= set(ALL_JOINTS), moving
    cfg = yaml.safe_load(rviz.read_text())['Visualization Manager']
    assert cfg['Global Options']['Fixed Frame'] == roots[0]
    model = next(d for d in cfg['Displays'] if d['Class'] == 'rviz_default_plugins/RobotModel')
    assert model['Description Topic']['Value'] == '/robot_description'


def test_an_unknown_host_is_one_line_and_exit_2(node_processes, tmp_path):
    log = tmp_path / 'viz.log'
    proc = node_processes('viz_node', ros_args=['-p', 'host:=no-such-host.invalid',
                                                '-p', 'port:=0'], log_path=log)
    proc.proc.wait(60.0)
    assert proc.proc.returncode == 2, log.read_text()
    lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
    assert lines[-1].startswith("viz_node: parameter host='no-such-host.invalid': allowed "), \
        lines


def test_a_bad_robot_config_stops_viz_node_with_its_name(ros_context, tmp_path):
    from parabot_control.viz_node import VizNode
    from rclpy.parameter import Parameter
    missing = tmp_path / 'missing.yaml'
    with pytest.raises(SystemExit) as info:
        VizNode(context=ros_context, parameter_overrides=[
            Parameter('robot_config', value=str(missing)), Parameter('port', value=0)])
    assert str(info.value).startswith('viz_node: robot_config: ') and 'missing.yaml' in str(
        info.value)


def test_replay_with_the_view_draws_the_bag(tmp_path):
    """
    Check that a replayed bag is drawn with the recorded stamps and poses.

    `make replay BAG=bags/demo ARGS='--viz'` (= bringup --replay BAG --viz): player_node
    publishes the bag and viz_node draws it; each FrameTransforms carries the stamp of a
    recorded /joint_states and its tool0 is robot.fk of that recorded state.
    """
    from parabot_control.bag import read_messages
    from parabot_control.processes import ManagedProcess, node_executable
    from rclpy.serialization import deserialize_message
    root = config_dir().parent
    recorded = {}
    msgs, problems = read_messages(root / 'bags' / 'demo', topics=['/joint_states'])
    assert not problems
    for m in msgs:
        js = deserialize_message(m.data, JointState)
        pos = dict(zip(js.name, js.position))
        recorded[js.header.stamp.sec * 1_000_000_000 + js.header.stamp.nanosec] = np.array(
            [pos['joint1'], pos['joint2'], pos['joint5'], pos['joint4']])
    port = free_port()
    proc = ManagedProcess('bringup', [node_executable('bringup'), '--replay',
                                      str(root / 'bags' / 'demo'), '--viz', '--viz-port',
                                      str(port)], log_path=tmp_path / 'bringup.log')
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(('127.0.0.1', port), timeout=0.5):
                    break
            except OSError:
                assert proc.running(), (tmp_path / 'bringup.log').read_text()
                time.sleep(0.1)
        channels, received = asyncio.run(_session(port, listen_s=4.0))
    finally:
        code = proc.stop()
    assert code == 0, (tmp_path / 'bringup.log').read_text()
    cls = message_class(next(c for c in channels.values() if c['topic'] == TF_TOPIC))
    robot = load_robot()
    checked = 0
    for _, c, log_time, payload in received:
        if c['topic'] != TF_TOPIC:
            continue
        msg = cls.FromString(payload)
        assert log_time in recorded, 'a FrameTransforms whose stamp is no recorded state'
        T_tool, T_cut6, T_cut3 = _tool_and_cut(msg.transforms)
        assert np.abs(T_tool[:3, 3] - robot.fk(recorded[log_time])[:3, 3]).max() <= 1e-9
        assert np.linalg.norm(T_cut6[:3, 3] - T_cut3[:3, 3]) <= 1e-9
        checked += 1
    assert checked >= 20, f'{checked} FrameTransforms from the replay'


def test_the_foxglove_layout_plots_fields_viz_node_serves():
    """
    Check that the Foxglove layout plots only what viz_node serves.

    config/foxglove/parabot_layout.json: every plotted path is a field of a channel viz_node
    serves (the channels' JSON fields as its module docstring lists them), the 3D panel shows
    the scene, and the torque plot has the three arm motors and both peak-torque lines.
    """
    motors = ('joint1', 'joint2', 'joint5', 'joint4')
    fields = {'/parabot/viz/motor_torques': {f'{j}_{k}' for j in motors
                                             for k in ('nm', 'limit_nm', 'limit_low_nm')},
              '/parabot/viz/singularity': {'measure'},
              '/parabot/viz/tracking_error': {f'{j}_rad' for j in motors}}
    layout = json.loads((config_dir() / 'foxglove' / 'parabot_layout.json').read_text())
    panels = layout['configById']
    plotted = []
    for panel_id, cfg in panels.items():
        for path in cfg.get('paths', []):
            topic, field = path['value'].split('.', 1)
            assert field in fields.get(topic, ()), f'{panel_id}: {path["value"]}'
            plotted.append(path['value'])
    three_d = [cfg for pid, cfg in panels.items() if pid.startswith('3D!')]
    assert three_d and three_d[0]['topics']['/parabot/viz/scene']['visible']
    assert three_d[0]['followTf'] == 'base_link'
    torques = '/parabot/viz/motor_torques'
    for needed in ('joint1_nm', 'joint2_nm', 'joint5_nm', 'joint1_limit_nm',
                   'joint1_limit_low_nm'):
        assert f'{torques}.{needed}' in plotted
    assert layout['layout'], 'no panel arrangement'
