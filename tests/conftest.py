"""Cross-package test set-up: a ROS domain of our own per test run, and node-process helpers.

Tests use the real rclpy over Fast DDS (installed from the Jazzy wheels, or a system install).
"""

import os

import pytest


def pytest_configure(config):
    # Each run gets its own DDS domain so that parallel runs (CI, developers) never see each
    # other's nodes; a caller may pin one with ROS_DOMAIN_ID.
    if 'PARABOT_TEST_DOMAIN' not in os.environ:
        os.environ['PARABOT_TEST_DOMAIN'] = str(10 + os.getpid() % 200)
    os.environ['ROS_DOMAIN_ID'] = os.environ.get('ROS_DOMAIN_ID_OVERRIDE',
                                                 os.environ['PARABOT_TEST_DOMAIN'])
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.fixture
def ros_context():
    """An rclpy context of its own (initialised with this run's domain id), shut down after."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    yield context
    context.try_shutdown()


@pytest.fixture
def node_processes():
    """Start node processes with `start(node, params_file=None, ros_args=())`; all are stopped
    by PID (SIGINT, then wait) at the end of the test, whatever happens."""
    from parabot_control.processes import NodeProcess, stop_all
    procs = []

    def start(node, params_file=None, ros_args=(), log_path=None):
        p = NodeProcess(node, params_file, ros_args, log_path=log_path)
        procs.append(p)
        return p

    yield start
    stop_all(procs)
