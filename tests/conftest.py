"""
Cross-package test set-up: own ROS domain, node processes, real-time priority.

Cross-package test set-up: a ROS domain of our own per test run, node-process helpers, and
real-time priority for a test's own timed loops.

Tests use the real rclpy over Fast DDS (installed from the Jazzy wheels, or a system install).
"""

import contextlib
import os

import pytest


def pytest_configure(config):
    # Each run gets a DDS domain no other run on this machine holds (a lock per id, kept for
    # the whole run), so that parallel runs (CI, developers) never see each other's nodes.
    # PARABOT_TEST_DOMAIN pins one instead (at the caller's risk). The nodes the tests start
    # inherit ROS_DOMAIN_ID; discovery stays on this host.
    from parabot_control.processes import reserve_domain_id
    if 'PARABOT_TEST_DOMAIN' not in os.environ:
        os.environ['PARABOT_TEST_DOMAIN'] = str(reserve_domain_id())
        os.environ['PARABOT_TEST_DOMAIN_LOCKED'] = '1'
    os.environ['ROS_DOMAIN_ID'] = os.environ['PARABOT_TEST_DOMAIN']
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # this process's in-process servers and every node it starts: the nodes' DDS profiles
    from parabot_control.processes import use_dds_profiles
    use_dds_profiles()


@pytest.fixture(scope='module', autouse=True)
def _no_process_outlives_its_module(request):
    """
    After each test module: no process started in this run's domain is still running.

    A node process a test left behind keeps answering in the run's domain (a second
    trajectory_node holding home mixed its reference into a later test's stream): it is named
    here, at the module that left it, and stopped by its PID (SIGINT, then SIGTERM, then
    SIGKILL) so that the modules after it run clean. Module-scoped fixtures (a node shared by
    a module's tests) are torn down before this check.
    """
    yield
    from parabot_control.processes import processes_in_domain, stop_pid
    left = processes_in_domain(int(os.environ['ROS_DOMAIN_ID']))
    # processes of this run's own ancestry (an exported ROS_DOMAIN_ID in the caller's shell)
    # are not the tests'
    left = {pid: argv for pid, argv in left.items() if pid not in _ancestors()}
    for pid in left:
        stop_pid(pid)
    assert not left, (f'{request.module.__name__}: processes outlived its tests in ROS domain '
                      f'{os.environ["ROS_DOMAIN_ID"]} (stopped now): {left}')


def _ancestors():
    pids, pid = set(), os.getpid()
    while pid > 1:
        pids.add(pid)
        try:
            with open(f'/proc/{pid}/stat') as f:
                pid = int(f.read().rsplit(')', 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            break
    return pids


@pytest.fixture
def ros_context():
    """
    Yield an rclpy context of its own, shut down after.

    An rclpy context of its own (initialised with this run's domain id), shut down after.
    """
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    yield context
    context.try_shutdown()


@pytest.fixture
def node_processes():
    """
    Start node processes; stop them all by PID at the end of the test.

    Start node processes with `start(node, params_file=None, ros_args=())`; all are stopped
    by PID (SIGINT, then wait) at the end of the test, whatever happens.
    """
    from parabot_control.processes import NodeProcess, stop_all
    procs = []

    def start(node, params_file=None, ros_args=(), log_path=None):
        p = NodeProcess(node, params_file, ros_args, log_path=log_path)
        procs.append(p)
        return p

    yield start
    stop_all(procs)


@contextlib.contextmanager
def _realtime_thread(priority=10):
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        old = None                 # not allowed here: the loop runs at normal priority
    try:
        yield
    finally:
        if old is not None:
            os.sched_setscheduler(0, old[0], old[1])


@pytest.fixture
def realtime_thread():
    """
    Provide a context manager that runs the calling thread at SCHED_FIFO where allowed.

    `with realtime_thread(priority=10):` runs the calling thread at SCHED_FIFO where
    allowed, so that a test's own stimulus (a reference stream, a 1 kHz publisher) keeps its
    rate on a loaded machine and the test measures the node, not the machine's load.
    """
    return _realtime_thread
