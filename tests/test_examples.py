"""
The scripts of examples/: each runs from a temporary working directory and says the right thing.

Each example is run as a user would run it (`python <repo>/examples/x.py`, in the parabot
environment, from another directory), against the nodes it needs started here by PID. What
it prints is checked against independent facts: the forward kinematics of the printed angles
gives back the requested pose (robot.fk, itself checked against the URDF chain elsewhere),
the hand geometry of the tool0 convention (z_tool along the forearm: (-cos t5, 0, sin t5) in
the arm plane), the bag's own metadata.yaml read as YAML, and the drives' 9 N.m limit.
"""

import math
import os
from pathlib import Path
import re
import subprocess
import sys
import time

import numpy as np
from parabot_control.processes import config_dir, NodeProcess
from parabot_model import load_robot
import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / 'examples'
MOTORS = ('joint1', 'joint2', 'joint5', 'joint4')
ROBOT = load_robot()


def run_example(name, cwd, *args, timeout_s=90.0):
    """Run examples/<name> with this interpreter from `cwd`; return its stdout (exit 0)."""
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd,
                       env=dict(os.environ), capture_output=True, text=True,
                       timeout=timeout_s)
    assert r.returncode == 0, f'{name} exited {r.returncode}:\n{r.stdout}\n{r.stderr}'
    return r.stdout


def angles(line):
    """{joint: angle} of a printed 'jointN=+0.1234, ...' list."""
    return {j: float(v) for j, v in re.findall(r'(joint\d)=([+-][0-9.]+)', line)}


def motor_vector(found):
    return np.array([found[j] for j in MOTORS])


@pytest.fixture(scope='module')
def ik_node(tmp_path_factory):
    log = tmp_path_factory.mktemp('ik') / 'ik_node.log'
    proc = NodeProcess('ik_node', config_dir() / 'ik_node.yaml', log_path=log)
    deadline = time.monotonic() + 30.0
    while 'ik_node ready' not in log.read_text():
        assert proc.running() and time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)
    yield proc
    assert proc.stop() == 0, log.read_text()


def test_every_example_is_tested():
    tested = {'solve_ik_position.py', 'solve_ik_orientation.py', 'move_client.py',
              'model_tour.py', 'read_bag.py'}
    assert {p.name for p in EXAMPLES.glob('*.py')} == tested


def test_solve_ik_position(ik_node, tmp_path):
    out = run_example('solve_ik_position.py', tmp_path)
    assert 'success=True error_code=1' in out, out
    sols = [angles(line) for line in out.splitlines() if line.startswith('solution ')]
    assert sols and all(set(s) == {f'joint{i}' for i in range(1, 8)} for s in sols), out
    for s in sols:       # 4 printed decimals: 5e-5 rad each, at most 0.8 m of lever arm
        np.testing.assert_allclose(ROBOT.fk(motor_vector(s))[:3, 3], [0.5, 0.0, 0.3],
                                   atol=3e-4)
    far = subprocess.run([sys.executable, str(EXAMPLES / 'solve_ik_position.py'), '2', '0',
                          '0'], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert far.returncode == 2 and 'error_code=-31' in far.stdout
    assert 'outside the reach [0.139, 0.788] m' in far.stdout, far.stdout


def test_solve_ik_orientation(ik_node, tmp_path):
    out = run_example('solve_ik_orientation.py', tmp_path)
    lines = out.splitlines()
    err = float(re.search(r'round-trip error ([0-9.e+-]+) rad', out).group(1))
    assert err < 1e-9, out
    i = next(k for k, line in enumerate(lines) if line.startswith('tool 45 deg down:'))
    assert 'success=True error_code=1' in lines[i], out
    q = motor_vector(angles(lines[i + 1]))
    T = ROBOT.fk(q)
    a = math.radians(45.0)
    where = [0.4 * math.cos(math.pi / 3) + 0.4 * math.cos(a), 0.0,
             0.4 * math.sin(math.pi / 3) - 0.4 * math.sin(a)]
    np.testing.assert_allclose(T[:3, 3], where, atol=3e-4)
    np.testing.assert_allclose(T[:3, 2], [math.cos(a), 0.0, -math.sin(a)], atol=3e-4)
    # hand geometry (thesis angles, positive downwards): upper arm 60 deg up is t2 = -60 deg;
    # z_tool = (-cos t5, 0, sin t5) in the arm plane (theta1 = 0), so t5 = -135 deg; roll 0
    assert q[0] == pytest.approx(0.0, abs=1e-4) and q[3] == pytest.approx(0.0, abs=1e-4)
    assert q[1] == pytest.approx(-math.pi / 3, abs=1e-4)
    assert q[2] == pytest.approx(-0.75 * math.pi, abs=1e-4)
    np.testing.assert_allclose(T[:3, 1], [0.0, -1.0, 0.0], atol=3e-4)
    j = next(k for k, line in enumerate(lines) if line.startswith('tool sideways:'))
    assert 'success=False error_code=-35' in lines[j], out
    residual = float(re.search(r'orientation_error=([0-9.]+) rad', lines[j]).group(1))
    assert residual == pytest.approx(math.pi / 2, abs=1e-3)     # +y is normal to the plane
    listed = int(re.search(r'closest configurations listed: (\d+)', out).group(1))
    assert listed >= 1
    np.testing.assert_allclose(ROBOT.fk(motor_vector(angles(lines[j + 1])))[:3, 3], where,
                               atol=3e-4)


def test_move_client(tmp_path):
    log = tmp_path / 'trajectory_node.log'
    proc = NodeProcess('trajectory_node', config_dir() / 'trajectory_node.yaml', log_path=log)
    try:
        deadline = time.monotonic() + 30.0
        while 'trajectory_node ready' not in log.read_text():
            assert proc.running() and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        target = [0.5, -1.3, -3.3, 1.0]
        out = run_example('move_client.py', tmp_path, *map(str, target))
    finally:
        assert proc.stop() == 0, log.read_text()
    progress = [float(p) for p in re.findall(r'feedback: progress\s+([0-9.]+)%', out)]
    assert len(progress) >= 2 and progress == sorted(progress), out
    assert 'goal accepted: True' in out
    assert 'result: success=True error_code=1' in out, out
    final = angles(next(line for line in out.splitlines() if line.startswith('final state')))
    np.testing.assert_allclose(motor_vector(final), target, atol=1e-4)


def test_model_tour(tmp_path):
    out = run_example('model_tour.py', tmp_path)
    assert 'ik(T): success=True, 1 solution(s)' in out, out
    assert "ik(tilted T): success=False, reason='orientation_unreachable'" in out
    # tilting about x4 turns z4 by the tilt, which no roll undoes: the residual is 0.3 rad
    assert 'ik(tilted T, LOOSE): success=True, orientation error 0.300 rad' in out
    check = re.search(r'check J qd = \[\s*([0-9.e+-]+)\s+([0-9.e+-]+)\s+([0-9.e+-]+)\s*\]', out)
    np.testing.assert_allclose([float(v) for v in check.groups()], [0.05, 0.0, 0.0],
                               atol=1e-4)
    peaks = re.search(r'peak \|tau\| per motor \[([^\]]+)\] N.m', out).group(1).split()
    assert len(peaks) == 4 and all(0.0 < float(p) < 9.0 for p in peaks), out
    # 100 Hz over the printed duration (the rate is in Hz, not a count)
    m = re.search(r'quintic home -> q: ([0-9.]+) s, (\d+) samples', out)
    assert abs(int(m.group(2)) - float(m.group(1)) * 100.0) <= 2


def test_read_bag(tmp_path):
    out = run_example('read_bag.py', tmp_path)
    meta = yaml.safe_load((REPO / 'bags' / 'demo' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert f'{info["message_count"]} messages' in out, out
    for topic in info['topics_with_message_count']:
        name = topic['topic_metadata']['name']
        assert re.search(rf'{re.escape(name)}\s+\S+\s+{topic["message_count"]}\n', out), name
    first = {n: float(v) for n, v in re.findall(r'  (joint\d): position ([+-][0-9.]+)', out)}
    assert first['joint2'] == pytest.approx(-math.pi / 2, abs=1e-3)     # starts at home
    peak = float(re.search(r'largest motor torque: joint\d ([+-][0-9.]+) N.m', out).group(1))
    assert 0.0 < abs(peak) <= 9.0 + 1e-9                    # the drives' peak torque
