"""
Fast DDS profiles of parabot's nodes (config/fastdds_profiles.xml), and the test domain's guard.

A service server sends its response only once its response writer has matched the client's
response reader, waiting at most the writer's max_blocking_time (100 ms by default in Fast
DDS); a loaded machine can match later and the response is dropped ("failed to send response
(timeout)", seen once in a full run). The nodes load a profile that raises the wait.
"""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

from parabot_control.processes import (config_dir, DDS_PROFILES_FILE, NodeProcess,
                                       processes_in_domain, reserve_domain_id, use_dds_profiles,
                                       wait_until)
import rclpy
from rclpy.executors import SingleThreadedExecutor

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
MARK_S = 7            # a deadline no ROS QoS of ours asks for: shows whose profile a writer got


def _service_profile(root):
    found = root.findall(".//f:publisher[@profile_name='service']", NS)
    assert len(found) == 1, ET.tostring(root)
    return found[0]


def test_the_service_profile_waits_2_s_for_the_client():
    root = ET.parse(config_dir() / DDS_PROFILES_FILE).getroot()
    wait = _service_profile(root).find('f:qos/f:reliability/f:max_blocking_time', NS)
    assert wait is not None
    assert float(wait.find('f:sec', NS).text) + 1e-9 * float(wait.find('f:nanosec', NS).text) \
        == 2.0
    # nothing else: no participant or default profile that would change discovery
    assert [e.get('profile_name') for e in root.find('f:profiles', NS)] == ['service']


def test_use_dds_profiles_leaves_a_users_file_and_other_rmws_alone(tmp_path):
    env = {}
    assert use_dds_profiles(env) == str(config_dir() / DDS_PROFILES_FILE)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(config_dir() / DDS_PROFILES_FILE)
    mine = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(tmp_path / 'mine.xml')}
    assert use_dds_profiles(mine) is None
    assert mine == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(tmp_path / 'mine.xml')}
    cyclone = {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert use_dds_profiles(cyclone) is None and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in cyclone


def test_a_node_gives_its_service_responses_the_profile(ros_context, tmp_path):
    """
    ik_node, started with no profiles file in its environment, loads config/ the profile.

    The node's config directory is a copy (PARABOT_ROOT) whose "service" profile also carries
    a 7 s deadline, a QoS the graph shows: the response writer of /parabot/compute_fk has it,
    so the node loaded the file by itself and rmw_fastrtps gave the "service" profile to its
    response writer (where the 2 s max_blocking_time sits too).
    """
    root = ET.parse(config_dir() / DDS_PROFILES_FILE).getroot()
    period = ET.SubElement(ET.SubElement(_service_profile(root).find('f:qos', NS),
                                         f'{{{NS["f"]}}}deadline'), f'{{{NS["f"]}}}period')
    ET.SubElement(period, f'{{{NS["f"]}}}sec').text = str(MARK_S)
    ET.SubElement(period, f'{{{NS["f"]}}}nanosec').text = '0'
    (tmp_path / 'config').mkdir()
    ET.register_namespace('', NS['f'])        # Fast DDS reads unprefixed element names only
    ET.ElementTree(root).write(tmp_path / 'config' / DDS_PROFILES_FILE)
    env = {k: v for k, v in os.environ.items() if k != 'FASTRTPS_DEFAULT_PROFILES_FILE'}
    env['PARABOT_ROOT'] = str(tmp_path)
    node = rclpy.create_node('profile_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    proc = NodeProcess('ik_node', env=env, log_path=tmp_path / 'ik.log')
    try:
        def reply_writers():
            executor.spin_once(timeout_sec=0.05)
            return node.get_publishers_info_by_topic('rr/parabot/compute_fkReply',
                                                     no_mangle=True)
        assert wait_until(lambda: bool(reply_writers()), 30.0), (tmp_path / 'ik.log').read_text()
        deadlines = {i.qos_profile.deadline.nanoseconds for i in reply_writers()}
        assert deadlines == {MARK_S * 10 ** 9}, deadlines
        # and our own (test-process) writers got the repository's file, without the mark
        ours = str(config_dir() / DDS_PROFILES_FILE)
        assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == ours
    finally:
        proc.stop()
        node.destroy_node()


def test_a_domain_a_leftover_process_is_in_is_not_reserved(tmp_path):
    """
    A process started in a domain keeps a new run out of that domain.

    A node left over by a killed run holds no lock: it is found by its environment, and stops
    being in the way when it ends (lock directories of the test's own: only the process can
    keep it out).
    """
    (tmp_path / 'a').mkdir()
    domain = reserve_domain_id(lock_dir=tmp_path / 'a')   # one no process is in now
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    # a stand-in for the leftover node: it waits on its stdin, which this test closes
    proc = subprocess.Popen([sys.executable, '-c', 'import sys; sys.stdin.read()'], env=env,
                            stdin=subprocess.PIPE)
    try:
        assert wait_until(lambda: proc.pid in processes_in_domain(domain), 5.0)
        assert 'sys.stdin.read()' in processes_in_domain(domain)[proc.pid]
        assert os.getpid() not in processes_in_domain(int(os.environ['ROS_DOMAIN_ID']))
        got = reserve_domain_id(start=domain - 1, lock_dir=tmp_path)   # starts at that domain
        assert got != domain
    finally:
        proc.stdin.close()
        proc.wait(10.0)
    assert proc.pid not in processes_in_domain(domain)
    fresh = tmp_path / 'again'
    fresh.mkdir()
    probe = ('import sys; from parabot_control.processes import reserve_domain_id; '
             'print(reserve_domain_id(start=int(sys.argv[1]) - 1, lock_dir=sys.argv[2]))')
    env.pop('ROS_DOMAIN_ID')
    again = subprocess.run([sys.executable, '-c', probe, str(domain), str(fresh)], env=env,
                           capture_output=True, text=True, check=True)
    assert int(again.stdout) == domain, again.stdout
