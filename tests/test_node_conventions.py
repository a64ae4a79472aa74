"""
Node conventions for every node executable started as a real process.

Node conventions, for every node executable started as a real process (what `ros2 run`
execs): a parameter outside its range, a parameter of the wrong type, an integer parameter
outside its integer range and, for the nodes that load the robot, a bad `robot_config` each
give exactly one line on stderr naming the node, the parameter, the value and what is
allowed, exit status 2 and no traceback.

The ranges expected here are the documented ones (config/<node>.yaml comments, README); an
integer parameter must carry an integer range (rclpy's IntegerRange), so that an integer
outside it is refused too.
"""

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
import re
import signal
import subprocess

from parabot_control.node_util import installed_robot_config
from parabot_control.processes import node_executable
import pytest

START_TIMEOUT_S = 20.0   # a refusal comes at start-up (1-3 s here; margin for a loaded machine)

# node -> (float parameter, a value outside its range, the allowed range as refused),
#         (integer parameter, a value outside its range)
CASES = {
    'ik_node': (('orientation_tolerance_rad', '5.0', r'\[0, 3\.14159\]'),
                ('request_queue_depth', '0')),
    'trajectory_node': (('rate_hz', '9000.0', r'\[1, 5000\]'), ('realtime_priority', '100')),
    'dynamics_node': (('singularity_threshold', '2.0', r'\[0, 1\]'),
                      ('realtime_priority', '100')),
    'robot_sim_node': (('rate_hz', '9000.0', r'\[1, 2000\]'), ('realtime_priority', '100')),
    'recorder_node': (('flush_period_s', '7200.0', r'\[0\.01, 3600\]'),
                      ('realtime_priority', '100')),
    'player_node': (('rate', '5000.0', r'\[0\.001, 1000\]'), ('qos_depth', '0')),
    'viz_node': (('rate_hz', '5000.0', r'\[50, 1000\]'), ('port', '70000')),
}
ROBOT_NODES = ['ik_node', 'trajectory_node', 'dynamics_node', 'robot_sim_node', 'viz_node']


def run_node(node, *ros_args):
    """
    Run the node with these ROS arguments; return its exit status and output.

    (exit status, stderr, stdout, '') of the node started with these ROS arguments; a
    node still running after START_TIMEOUT_S is stopped by its PID (SIGINT, then wait) and
    its last item says so.
    """
    proc = subprocess.Popen([node_executable(node), '--ros-args', *ros_args],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=START_TIMEOUT_S)
        return proc.returncode, err, out, ''
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        return proc.returncode, err, out, f'still running after {START_TIMEOUT_S} s'


def negative_length_config(directory) -> Path:
    text = Path(installed_robot_config()).read_text()
    bad = directory / 'negative_d3.yaml'
    bad.write_text(re.sub(r'(?m)^(\s*d3:\s*)\S+', r'\g<1>-0.2', text, count=1))
    assert '-0.2' in bad.read_text()
    return bad


def huge_limit_config(directory) -> Path:
    text = Path(installed_robot_config()).read_text()
    bad = directory / 'huge_limit.yaml'
    bad.write_text(re.sub(r'(?m)^(\s*joint4: \{position: )\[[^\]]*\]',
                          r'\g<1>[-1.0e+308, 1.0e+308]', text, count=1))
    assert '[-1.0e+308, 1.0e+308]' in bad.read_text()     # YAML 1.1 floats need the dot
    return bad


@pytest.fixture(scope='module')
def refusals(tmp_path_factory):
    """
    Run every refusal case, 3 at a time: {(node, case): run_node(...)}.

    {(node, case): run_node(...)} for every case, started 3 at a time (each start is a
    second or two of imports; the cases are independent processes).
    """
    directory = tmp_path_factory.mktemp('conventions')
    runs = {}
    for node, ((fname, fvalue, _), (iname, ivalue)) in CASES.items():
        runs[node, 'float_range'] = ['-p', f'{fname}:={fvalue}']
        runs[node, 'float_type'] = ['-p', f'{fname}:=fast']
        runs[node, 'int_range'] = ['-p', f'{iname}:={ivalue}']
    for node in ROBOT_NODES:
        runs[node, 'config'] = ['-p', f'robot_config:={negative_length_config(directory)}']
    runs['ik_node', 'huge_limit'] = ['-p', f'robot_config:={huge_limit_config(directory)}']
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {key: pool.submit(run_node, key[0], *args) for key, args in runs.items()}
        return {key: f.result() for key, f in futures.items()}


def assert_one_line_refusal(node, result, *needles):
    status, err, out, timed_out = result
    assert not timed_out, f'{node}: {timed_out} (no refusal):\n{err}'
    lines = [line for line in err.splitlines() if line.strip()]
    assert 'Traceback' not in err + out, f'{node}: a traceback:\n{err}'
    assert status == 2, f'{node}: exit status {status}, expected 2; stderr:\n{err}'
    assert len(lines) == 1, f'{node}: {len(lines)} lines on stderr, expected 1:\n{err}'
    line = lines[0]
    assert line.startswith(f'{node}: '), line
    for needle in needles:
        assert re.search(needle, line), f'{node}: {needle!r} not in {line!r}'
    return line


@pytest.mark.parametrize('node', sorted(CASES))
def test_float_parameter_out_of_range(refusals, node):
    (name, value, allowed), _ = CASES[node]
    assert_one_line_refusal(node, refusals[node, 'float_range'], rf'\b{name}\b',
                            re.escape(value), allowed)


@pytest.mark.parametrize('node', sorted(CASES))
def test_float_parameter_of_the_wrong_type(refusals, node):
    (name, _, allowed), _ = CASES[node]
    assert_one_line_refusal(node, refusals[node, 'float_type'], rf'\b{name}\b', r'\bfast\b',
                            r'a number', allowed)


@pytest.mark.parametrize('node', sorted(CASES))
def test_integer_parameter_out_of_its_integer_range(refusals, node):
    _, (name, value) = CASES[node]
    assert_one_line_refusal(node, refusals[node, 'int_range'], rf'\b{name}\b',
                            rf'={value}\b', r'allowed .*\[-?\d+, \d+\]')


@pytest.mark.parametrize('node', ROBOT_NODES)
def test_bad_robot_config_is_one_line(refusals, node):
    assert_one_line_refusal(node, refusals[node, 'config'], r'robot_config',
                            r'lengths_m\.d3', r'-0\.2')


def test_absurd_limit_is_refused_at_start(refusals):
    """
    Issue 16: a joint4 limit of +-1e308 hung ik_node's warm-up (never ready).

    It is a bad robot_config: one line naming the limit, exit 2, within the start-up timeout.
    """
    assert_one_line_refusal('ik_node', refusals['ik_node', 'huge_limit'], r'robot_config',
                            r'joint4', r'e\+?308')
