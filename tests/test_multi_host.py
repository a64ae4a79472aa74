"""
The nodes across two hosts: robot side and operator side on either end of one network link.

The test makes its own two hosts on this machine (tests/netns_hosts.py): network namespaces
'robot' (192.0.2.1) and 'operator' (192.0.2.2, TEST-NET-1), each with a TAP device, joined by
tests/link_relay.py, the wire: it copies the Ethernet frames between the two TAP devices, and
can delay them (10 ms +- 2 ms, order kept), lose them (1 %) and drop multicast. On a kernel with
netem, `tc qdisc add dev <dev> root netem delay 10ms 2ms loss 1%` on a veth pair is the
standard equivalent (this machine's kernel has no CONFIG_NET_SCH_NETEM); the first test
measures the emulated link with UDP probes, so that it is shown to be what it claims.

Robot side (robot_sim_node, dynamics_node, recorder_node) on 'robot', operator side (ik_node,
trajectory_node, and tests/multi_host_operator.py running the demo's pick-and-place cycle) on
'operator'; each node is started by its PID and stopped with SIGINT then wait. The cycle
succeeds with (a) default multicast discovery (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET), (b)
ROS_STATIC_PEERS with multicast blocked on the link, (c) a Fast DDS discovery server (the
wheels' fast-discovery-server, on the robot host; multicast blocked too), and under the
emulated delay and loss, where the recorder's bag shows every reference late by the link's
delay and dynamics_node's /diagnostics count them; with LOCALHOST nothing crosses.

Every process is told to use UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4): the two hosts share
this machine's /dev/shm, and Fast DDS's shared-memory transport would carry the data past the
link (two real machines share nothing). Needs root; without it the test fails, it does not skip.
"""

import importlib.util
import json
import os
from pathlib import Path
import shutil
import signal
import statistics
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from parabot_control import bag
from parabot_control.processes import config_dir, ManagedProcess, NodeProcess, stop_all
import pytest
from rclpy.serialization import deserialize_message

HERE = Path(__file__).resolve().parent
RELAY = HERE / 'link_relay.py'
OPERATOR = HERE / 'multi_host_operator.py'
ROBOT_NODES = ('robot_sim_node', 'dynamics_node', 'recorder_node')
OPERATOR_NODES = ('ik_node', 'trajectory_node')
SERVER_PORT = 11811
RELAY_PRIORITY = 30           # above every node (trajectory_node's stream: 20)
NETEM = {'delay_ms': 10.0, 'jitter_ms': 2.0, 'loss': 0.01}
STREAM = 'dynamics_node: reference stream'
CYCLE_TIMEOUT_S = 100.0


def _helper(name):
    # tests/ is no package and pytest imports in importlib mode: load the helper by its path
    spec = importlib.util.spec_from_file_location(name, HERE / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


netns_hosts = _helper('netns_hosts')
exec_prefix, Hosts = netns_hosts.exec_prefix, netns_hosts.Hosts


@pytest.fixture(scope='module')
def hosts():
    if os.geteuid() != 0:
        pytest.fail(f'tests/test_multi_host.py needs root (it makes two network namespaces and '
                    f'TAP devices); running as uid {os.geteuid()}. Run make test as root.')
    h = Hosts()
    try:
        yield h
    finally:
        left = h.close()
        assert not left, f'processes outlived the test in its namespaces: {left}'


class Link:
    """The relay on the two hosts' TAP fds; `stop()` returns its counts."""

    def __init__(self, hosts, tmp_path, delay_ms=0.0, jitter_ms=0.0, loss=0.0,
                 block_multicast=False, watch_port=0):
        self.stats_path = tmp_path / 'relay_stats.json'
        fds = (hosts.robot.tap_fd, hosts.operator.tap_fd)
        cmd = [sys.executable, str(RELAY), 'relay', '--fds', f'{fds[0]},{fds[1]}',
               '--delay-ms', str(delay_ms), '--jitter-ms', str(jitter_ms), '--loss', str(loss),
               '--stats', str(self.stats_path), '--priority', str(RELAY_PRIORITY)]
        if block_multicast:
            cmd.append('--block-multicast')
        if watch_port:
            cmd += ['--watch-port', str(watch_port)]
        self.log = tmp_path / 'relay.log'
        self.proc = ManagedProcess('link_relay', cmd, log_path=self.log, pass_fds=fds)
        assert _wait_for(lambda: 'running' in self.log.read_text(), 10.0), self.log.read_text()

    def stop(self):
        code = self.proc.stop()
        assert code == 0, self.log.read_text()
        return json.loads(self.stats_path.read_text())


def _wait_for(predicate, timeout_s, period_s=0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


def _env(range_='SUBNET', static_peer='', server='', super_client=False):
    env = dict(os.environ)
    for key in ('ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT',
                'ROS_LOCALHOST_ONLY', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                'FASTDDS_DEFAULT_PROFILES_FILE'):
        env.pop(key, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = range_
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    if static_peer:
        env['ROS_STATIC_PEERS'] = static_peer
    if server:
        env['ROS_DISCOVERY_SERVER'] = server
    if super_client:
        env['ROS_SUPER_CLIENT'] = 'TRUE'   # sees the whole graph (the recorder, the client)
    return env


def _discovery_server(hosts, tmp_path):
    """fast-discovery-server of the Fast DDS wheels (or a system install) on the robot host."""
    exe = shutil.which('fast-discovery-server') or str(Path(sys.prefix) / 'bin' /
                                                       'fast-discovery-server')
    assert Path(exe).is_file(), f'no fast-discovery-server (looked on PATH and in {sys.prefix})'
    env = dict(os.environ)
    # The wheels' binary does not find its own libraries (RPATH of a site-packages layout).
    libs = [str(Path(exe).resolve().parent.parent / 'lib')]
    libs += [str(Path(p) / 'ros_fastrtps.libs') for p in sys.path
             if (Path(p) / 'ros_fastrtps.libs').is_dir()]
    env['LD_LIBRARY_PATH'] = ':'.join(libs + [env.get('LD_LIBRARY_PATH', '')]).rstrip(':')
    log = tmp_path / 'discovery_server.log'
    proc = ManagedProcess('fast-discovery-server', exec_prefix(hosts.robot) + [
        exe, '-i', '0', '-l', hosts.robot.address, '-p', str(SERVER_PORT)], env=env,
        log_path=log)
    assert _wait_for(lambda: 'Server is running' in log.read_text() or not proc.running(),
                     10.0) and proc.running(), log.read_text()
    return proc


def _start_side(host, nodes, env, tmp_path, recorder_env=None):
    cfg = config_dir()
    procs = []
    for node in nodes:
        extra = []
        if node == 'recorder_node':
            extra = ['-p', f'output_dir:={tmp_path}', '-p', 'bag_name:=bag']
        procs.append(NodeProcess(
            node, cfg / f'{node}.yaml', extra,
            env=recorder_env if node == 'recorder_node' and recorder_env else env,
            log_path=tmp_path / f'{node}.log', prefix=exec_prefix(host)))
    return procs


def _stop(procs):
    """
    Stop the recorder, then the rest; returns {name: exit code}.

    The recorder goes first (its bag is finished while the publishers still run), then every
    other process gets one SIGINT at once and is waited for by its PID.
    """
    codes = stop_all([p for p in procs if p.name == 'recorder_node'])
    rest = [p for p in procs if p.name != 'recorder_node']
    for p in rest:
        if p.running():
            p.proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 10.0
    for p in rest:             # one SIGINT each: a second one would interrupt its shutdown
        try:
            p.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass               # stop() below escalates (SIGINT again, SIGTERM, SIGKILL)
    codes.update(stop_all(rest))
    return codes


def _result(log_path):
    for line in log_path.read_text().splitlines():
        if line.startswith('RESULT '):
            return json.loads(line[len('RESULT '):])
    return None


def _logs(tmp_path):
    return '\n'.join(f'--- {p.name}\n' + p.read_text()[-3000:]
                     for p in sorted(tmp_path.glob('*.log')))


def _run_cycle(hosts, tmp_path, robot_env, operator_env, link_opts, server=False):
    """
    Start everything and run the cycle from the operator host.

    Returns (result, relay stats, bag dir). Every process is stopped (recorder first)
    whatever happens.
    """
    t0 = time.monotonic()
    link = Link(hosts, tmp_path, **link_opts)
    procs, stats, result = [], None, None
    try:
        if server:
            procs.append(_discovery_server(hosts, tmp_path))
        super_env = dict(robot_env, ROS_SUPER_CLIENT='TRUE') if server else None
        procs += _start_side(hosts.robot, ROBOT_NODES, robot_env, tmp_path, super_env)
        procs += _start_side(hosts.operator, OPERATOR_NODES, operator_env, tmp_path)
        client_env = dict(operator_env, ROS_SUPER_CLIENT='TRUE') if server else operator_env
        client_log = tmp_path / 'operator_client.log'
        client = ManagedProcess('operator_client', exec_prefix(hosts.operator) + [
            sys.executable, str(OPERATOR), 'cycle'], env=client_env, log_path=client_log)
        procs.append(client)
        try:
            client.proc.wait(CYCLE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pass                  # the result says what is missing; stopped below
        result = _result(client_log)
    finally:
        t1 = time.monotonic()
        codes = _stop(procs)
        stats = link.stop()
        print(f'\nstarted and ran the cycle in {t1 - t0:.1f} s, stopped in '
              f'{time.monotonic() - t1:.1f} s')
    assert result is not None and result['ok'], (result, _logs(tmp_path))
    assert all(c == 0 for c in codes.values()), (codes, _logs(tmp_path))   # SIGINT reached each
    assert (tmp_path / 'bag' / 'metadata.yaml').is_file(), _logs(tmp_path)  # the bag finished
    return result, stats, tmp_path / 'bag'


def _crossed(stats):
    """Both ways carried DDS (UDP) traffic."""
    assert stats['a_to_b'].get('udp_forwarded', 0) > 100, stats
    assert stats['b_to_a'].get('udp_forwarded', 0) > 100, stats


def _references(bag_dir):
    """
    Delays and gaps of the bag's /parabot/reference messages.

    Returns (delays in ms: receive time at the recorder - stamp, of each; the number missing:
    gaps in the stamps, in periods of 4 ms; the number recorded).
    """
    msgs, problems = bag.read_messages(bag_dir, topics=['/parabot/reference'])
    assert problems == [] and msgs, problems
    delays = [(m.log_time_ns - m.publish_time_ns) / 1e6 for m in msgs]
    stamps = sorted(m.publish_time_ns for m in msgs)
    period_ns = 4e6
    missing = sum(max(0, round((b - a) / period_ns) - 1) for a, b in zip(stamps, stamps[1:]))
    return delays, missing, len(msgs)


def _level(level):
    return level[0] if isinstance(level, bytes) else int(level)   # a byte in rclpy


WARN, STALE = _level(DiagnosticStatus.WARN), _level(DiagnosticStatus.STALE)


def _stream_reports(bag_dir):
    """
    Return dynamics_node's 'reference stream' statuses in the bag, in order.

    Each is (level, message, values, stamp in ns).
    """
    msgs, problems = bag.read_messages(bag_dir, topics=['/diagnostics'])
    assert problems == [], problems
    out = []
    for m in msgs:
        for s in deserialize_message(m.data, DiagnosticArray).status:
            if s.name == STREAM:
                out.append((_level(s.level), s.message, {kv.key: kv.value for kv in s.values},
                            m.publish_time_ns))
    return out


def _max_delays(reports):
    """'max delay after stamp (ms)' of each report whose window received references."""
    out = [float(r[2]['max delay after stamp (ms)']) for r in reports
           if int(r[2]['received in window']) > 0]
    assert out, reports
    return out


def _figures(name, result, stats, bag_dir):
    delays, missing, n = _references(bag_dir)
    reports = _stream_reports(bag_dir)
    late = [r for r in reports if r[0] == WARN]
    stale = [r for r in reports if r[0] == STALE]
    # Missing at dynamics_node: received in its report windows against what 250 Hz brings
    received = sum(int(r[2]['received in window']) for r in reports[1:])
    expected = 250.0 * (reports[-1][3] - reports[0][3]) / 1e9
    q = statistics.quantiles(delays, n=100)
    lost = stats['a_to_b'].get('lost', 0) + stats['b_to_a'].get('lost', 0)
    frames = stats['a_to_b'].get('frames', 0) + stats['b_to_a'].get('frames', 0)
    print(f'\n{name}: cycle {sum(m["seconds"] for m in result["moves"]):.1f} s in '
          f'{len(result["moves"])} moves (ready after {result["ready_s"]:.1f} s); link: '
          f'{frames} frames, {lost} lost; bag: {n} references, {missing} missing, delay '
          f'stamp->recorder min {min(delays):.2f} p50 {q[49]:.2f} p99 {q[98]:.2f} max '
          f'{max(delays):.2f} ms; /diagnostics reference stream: {len(reports)} reports, '
          f'{len(late)} WARN (late), {len(stale)} STALE, max delay per window '
          f'{min(_max_delays(reports)):.1f}..{max(_max_delays(reports)):.1f} ms, received '
          f'{received} of {expected:.0f} (250 Hz over the windows)')
    return delays, missing, reports


# --------------------------------------------------------------------------------------------


def test_emulated_link_delays_loses_and_keeps_order(hosts, tmp_path):
    """
    The emulated link delays by 10 ms +- 2 ms, keeps the order and loses 1 %.

    UDP probes both ways, 3000 each at 0.5 ms: every probe takes at least 8 ms (10 - 2), the
    median lies near 10 ms, the spread covers both sides of it, the order is kept, and 0.5 to
    1.6 % are lost (1 % of 6000: 60 expected, sd 7.7; the bounds are 3.9 sd below, 4.7 above).
    """
    link = Link(hosts, tmp_path, **NETEM)
    procs = []
    try:
        for name, src, dst, port in (('a_to_b', hosts.robot, hosts.operator, 47001),
                                     ('b_to_a', hosts.operator, hosts.robot, 47002)):
            ready = tmp_path / f'{name}.ready'
            procs.append(ManagedProcess(f'recv_{name}', exec_prefix(dst) + [
                sys.executable, str(RELAY), 'probe-recv', '--port', str(port), '--count',
                '3000', '--out', str(tmp_path / f'{name}.json'), '--ready', str(ready),
                '--priority', '25'], log_path=tmp_path / f'recv_{name}.log'))
            assert _wait_for(ready.exists, 10.0), _logs(tmp_path)
        senders = [ManagedProcess(f'send_{name}', exec_prefix(src) + [
            sys.executable, str(RELAY), 'probe-send', '--to', f'{dst.address}:{port}',
            '--count', '3000', '--interval-ms', '0.5', '--priority', '25'],
            log_path=tmp_path / f'send_{name}.log')
            for name, src, dst, port in (('a_to_b', hosts.robot, hosts.operator, 47001),
                                         ('b_to_a', hosts.operator, hosts.robot, 47002))]
        procs += senders
        for p in procs:
            p.proc.wait(30.0)
            assert p.proc.returncode == 0, _logs(tmp_path)
    finally:
        stop_all(procs)
        stats = link.stop()
    received = 0
    for name in ('a_to_b', 'b_to_a'):
        got = json.loads((tmp_path / f'{name}.json').read_text())
        received += len(got)
        seqs = [s for s, _ in got]
        assert seqs == sorted(seqs), f'{name}: probes reordered'
        d = sorted(ns / 1e6 for _, ns in got)
        q = statistics.quantiles(d, n=100)
        print(f'\n{name}: {len(got)}/3000 received, one-way delay min {d[0]:.2f} p1 {q[0]:.2f} '
              f'p50 {q[49]:.2f} p90 {q[89]:.2f} p99 {q[98]:.2f} max {d[-1]:.2f} ms; relay '
              f'{stats[name]}')
        assert d[0] >= 8.0, f'{name}: a probe took {d[0]:.3f} ms, less than 10 - 2 ms'
        assert 9.0 <= q[49] <= 11.5, f'{name}: median one-way delay {q[49]:.2f} ms'
        assert q[0] < 9.0 and q[98] > 11.0, f'{name}: spread p1 {q[0]:.2f}, p99 {q[98]:.2f} ms'
        assert q[89] <= 12.5, f'{name}: p90 {q[89]:.2f} ms: the relay runs late'
    loss = 1.0 - received / 6000
    assert 0.005 <= loss <= 0.016, f'probe loss {100 * loss:.2f} %'


def test_cycle_with_default_multicast_discovery(hosts, tmp_path):
    """
    (a) The cycle succeeds with multicast discovery.

    SUBNET, no peers: multicast discovery finds the other host (multicast frames crossed).
    Without the emulated delay some references reach the recorder sooner than 8 ms after their
    stamp (under the delayed link below, none does).
    """
    env = _env('SUBNET')
    result, stats, bag_dir = _run_cycle(hosts, tmp_path, env, env, {})
    _crossed(stats)
    assert stats['a_to_b'].get('multicast_forwarded', 0) > 0, stats
    delays, _, _ = _figures('default multicast', result, stats, bag_dir)
    assert min(delays) < 8.0     # the contrast to the delayed link below


def test_cycle_with_static_peers_and_multicast_blocked(hosts, tmp_path):
    """
    (b) The cycle succeeds with static peers while multicast is blocked.

    ROS_STATIC_PEERS = the other host; the link drops every multicast frame (some were sent
    and dropped, none crossed): unicast discovery alone.
    """
    result, stats, bag_dir = _run_cycle(
        hosts, tmp_path, _env('SUBNET', static_peer=hosts.operator.address),
        _env('SUBNET', static_peer=hosts.robot.address), {'block_multicast': True})
    _crossed(stats)
    for way in ('a_to_b', 'b_to_a'):
        assert stats[way].get('multicast_forwarded', 0) == 0, stats
    assert stats['a_to_b'].get('multicast_blocked', 0) + \
        stats['b_to_a'].get('multicast_blocked', 0) > 0, stats
    _figures('static peers', result, stats, bag_dir)


def test_cycle_with_discovery_server(hosts, tmp_path):
    """
    (c) The cycle succeeds with a Fast DDS discovery server.

    ROS_DISCOVERY_SERVER = fast-discovery-server on the robot host, multicast blocked:
    every node a client of the server (the recorder and the client super clients, as `ros2`
    tools must be, to see the whole graph); the operator's clients talked to the server's port
    across the link, and the cycle succeeds.
    """
    server = f'{hosts.robot.address}:{SERVER_PORT}'
    env = _env('SUBNET', server=server)
    result, stats, bag_dir = _run_cycle(
        hosts, tmp_path, env, env, {'block_multicast': True, 'watch_port': SERVER_PORT},
        server=True)
    _crossed(stats)
    for way in ('a_to_b', 'b_to_a'):
        assert stats[way].get('multicast_forwarded', 0) == 0, stats
    assert stats['b_to_a'].get('to_watched_port', 0) > 0, stats   # the operator's clients
    _figures('discovery server', result, stats, bag_dir)


def test_cycle_under_delay_and_loss(hosts, tmp_path):
    """
    The cycle completes under 10 ms +- 2 ms and 1 % loss, and the bag shows the effect.

    Every reference reached the recorder at least 8 ms after its stamp (it crossed the link),
    and dynamics_node's /diagnostics call the stream late (WARN: more than 2 periods of
    4 ms) in its reports during the cycle, with a max delay of at least 8 ms in each.
    """
    env = _env('SUBNET')
    result, stats, bag_dir = _run_cycle(hosts, tmp_path, env, env, dict(NETEM))
    _crossed(stats)
    lost = stats['a_to_b'].get('lost', 0) + stats['b_to_a'].get('lost', 0)
    assert lost > 0, stats
    delays, missing, reports = _figures('delay 10 +- 2 ms, loss 1 %', result, stats, bag_dir)
    assert min(delays) >= 8.0, f'a reference reached the recorder {min(delays):.3f} ms ' \
        f'after its stamp: it did not cross the delayed link'
    assert min(_max_delays(reports)) >= 8.0, reports
    streaming = [r for r in reports if int(r[2]['received in window']) > 0]
    assert all(r[0] >= WARN for r in streaming
               if float(r[2]['max delay after stamp (ms)']) > 8.0), streaming


def test_localhost_range_nothing_crosses(hosts, tmp_path):
    """
    With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST nothing crosses.

    LOCALHOST on both hosts: a graph probe on the operator host sees none of the robot side's
    nodes or topics within 8 s, one on the robot host sees the robot side (it works) and none
    of the operator's; no DDS traffic crosses the link.
    """
    env = _env('LOCALHOST')
    link = Link(hosts, tmp_path)
    procs = []
    try:
        procs += _start_side(hosts.robot, ('robot_sim_node', 'dynamics_node'), env, tmp_path)
        procs += _start_side(hosts.operator, OPERATOR_NODES, env, tmp_path)
        probes = {}
        for name, host, expect in (('robot', hosts.robot, 'robot_sim_node,dynamics_node'),
                                   ('operator', hosts.operator, '')):
            probes[name] = ManagedProcess(f'probe_{name}', exec_prefix(host) + [
                sys.executable, str(OPERATOR), 'graph', '--wait', '8', '--expect', expect],
                env=env, log_path=tmp_path / f'probe_{name}.log')
        procs += probes.values()
        for p in probes.values():
            p.proc.wait(30.0)
    finally:
        _stop(procs)
        stats = link.stop()
    seen = {name: _result(tmp_path / f'probe_{name}.log') for name in probes}
    assert all(seen.values()), _logs(tmp_path)
    print(f'\nLOCALHOST: robot host sees {seen["robot"]["nodes"]}, operator host sees '
          f'{seen["operator"]["nodes"]}; link {stats}')
    assert {'robot_sim_node', 'dynamics_node'} <= set(seen['robot']['nodes']), seen
    assert not {'ik_node', 'trajectory_node'} & set(seen['robot']['nodes']), seen
    assert not {'robot_sim_node', 'dynamics_node'} & set(seen['operator']['nodes']), seen
    # /joint_states is not in this set: the operator's own trajectory_node subscribes to it
    # (FollowTrajectory's path tolerance), so its graph lists the topic whatever crosses; the
    # link's forwarded count below shows that nothing does
    assert not {'/parabot/feedforward', '/diagnostics'} & set(seen['operator']['topics']), seen
    for way in ('a_to_b', 'b_to_a'):
        assert stats[way].get('udp_forwarded', 0) == 0, stats
