"""
python -m parabot_control.identify from bags: the simulated arm identified, bad bags refused.

The bags are written with our MCAP writer from parabot_model.simulation.simulate_plan runs of a
Fourier excitation on config/plant_example.yaml (the plant: payload 1.5 kg, body 3 +10 %,
friction x2 / x1.5), the nominal model controlling; the expected values are the plant's own
parameters mapped by the base-parameter expressions (not the identification's output).
"""

import json
from pathlib import Path

import numpy as np
from parabot_control import bag
from parabot_control.identify import main
from parabot_model import load_robot
from parabot_model.excitation import Fourier, initial
from parabot_model.regressor import base_parameters, standard_vector
from parabot_model.simulation import simulate_plan
import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'parabot.yaml'
PLANT = ROOT / 'config' / 'plant_example.yaml'
MOTORS = ['joint1', 'joint2', 'joint5', 'joint4']
T0 = 1_700_000_000_000_000_000


def _write_bag(path, t, q, qd, tau, effort=True, topic='/joint_states'):
    with bag.BagWriter(path) as w:
        if topic == '/joint_states':
            w.add_topic(topic, 'sensor_msgs/msg/JointState', [QoSProfile(depth=10)])
            for k in range(len(t)):
                ns = T0 + int(round(t[k] * 1e9))
                js = JointState(name=MOTORS, position=q[k].tolist(), velocity=qd[k].tolist(),
                                effort=tau[k].tolist() if effort else [])
                js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                w.write(topic, serialize_message(js), ns)
        else:
            w.add_topic(topic, 'std_msgs/msg/String', [QoSProfile(depth=10)])
            w.write(topic, serialize_message(String(data='x')), T0)
    return path


def _run(robot, plant, ex, seed):
    sim = simulate_plan(robot, ex.plan(), plant=plant, settle_s=0.3, reference_rate_hz=100.0)
    rng = np.random.default_rng(seed)
    n = len(sim.t)
    return (sim.t, sim.q + rng.normal(0, 1e-4, (n, 4)), sim.qd + rng.normal(0, 2e-3, (n, 4)),
            sim.tau + rng.normal(0, 0.05, (n, 4)))


@pytest.fixture(scope='module')
def records(tmp_path_factory):
    """Write loaded, unloaded and validation bags of the example plant (simulated, noisy)."""
    d = tmp_path_factory.mktemp('ident')
    robot = load_robot(CONFIG)
    plant = load_robot(PLANT)
    cfg = yaml.safe_load(PLANT.read_text())
    for part in cfg['design']['bodies']['body4']['parts']:
        part['mass_kg'] = 0.0
    (d / 'unloaded.yaml').write_text(yaml.safe_dump(cfg))
    plant0 = load_robot(d / 'unloaded.yaml')
    ex = initial(robot, seed=2, period_s=8.0, amplitude=0.6)
    ex = Fourier(ex.q0, ex.a, ex.b, ex.period_s, 2)
    val = initial(robot, seed=7, period_s=6.0, amplitude=0.6)
    out = {'robot': robot, 'plant': plant, 'dir': d}
    out['loaded'] = _write_bag(d / 'loaded', *_run(robot, plant, ex, 1))
    out['unloaded'] = _write_bag(d / 'unloaded', *_run(robot, plant0, ex, 2))
    out['validation'] = _write_bag(d / 'validation', *_run(robot, plant, val, 3))
    return out


def _identify(records, out, *extra):
    return main(['--config', str(CONFIG), '--bag', str(records['loaded']), '--unloaded-bag',
                 str(records['unloaded']), '--validation-bag', str(records['validation']),
                 '--out', str(out), '--cond-max', '1e4', *extra])


def test_identifies_the_plant_from_its_bags(records, tmp_path, capsys):
    out = tmp_path / 'out'
    assert _identify(records, out) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert {p.name for p in out.iterdir()} == {'identified.yaml', 'report.md', 'summary.json',
                                               'validation_torques.png'}
    # payload: the plant's 1.5 kg
    assert summary['payload_mass_kg'] == pytest.approx(1.5, rel=0.02)
    # every well-determined base parameter within 2 % of the plant's (same mapping)
    robot, plant = records['robot'], records['plant']
    base = base_parameters(robot)
    truth = base.values(standard_vector(plant.dynamics.model))
    good = [b for b in summary['base_parameters'] if b['rel_std_pct'] < 1.0]
    assert len(good) >= 5
    for b in good:
        i = base.names.index(b['name'])
        assert b['identified'] == pytest.approx(truth[i], rel=0.02), b['name']
    for j in ('joint1', 'joint2', 'joint5'):
        m = summary['motors'][j]
        assert m['validation_rms_error_nm'] < 0.5 * m['nominal_rms_error_nm']
        # joint1 turns little in this held-out record (RMS torque ~0.45 N.m, mostly its
        # 0.3 N.m Coulomb friction): its relative error is not a measure of the inertias
        if m['validation_rms_torque_nm'] > 1.0:
            assert m['validation_rms_error_nm'] <= 0.05 * m['validation_rms_torque_nm']
    # identified.yaml is a robot config: its torques are the plant's, not the nominal ones
    ident = load_robot(out / 'identified.yaml')
    assert ident.dynamics.uses_generated_code
    q = np.array([[0.3, -1.2, -3.0, 0.5]])
    qd = np.array([[0.5, -0.4, 0.6, 1.0]])
    qdd = np.array([[1.0, 2.0, -1.5, 3.0]])
    err_id = np.abs(ident.motor_torques(q, qd, qdd) - plant.motor_torques(q, qd, qdd))[0, :3]
    err_nom = np.abs(robot.motor_torques(q, qd, qdd) - plant.motor_torques(q, qd, qdd))[0, :3]
    assert np.all(err_id < 0.5 * err_nom)


def _refused(records, tmp_path, capsys, bag_path, expected):
    out = tmp_path / 'out'
    code = main(['--config', str(CONFIG), '--bag', str(bag_path), '--validation-bag',
                 str(records['validation']), '--out', str(out)])
    text = capsys.readouterr().out
    errors = [line for line in text.splitlines() if 'error:' in line]
    assert code == 2
    assert len(errors) == 1 and expected in errors[0], text
    assert not out.exists() or not any(out.iterdir())      # nothing half-written
    return errors[0]


def test_bag_without_effort(records, tmp_path, capsys):
    t = np.arange(2000) * 0.004
    z = np.zeros((2000, 4))
    b = _write_bag(tmp_path / 'no_effort', t, z, z, z, effort=False)
    _refused(records, tmp_path, capsys, b, 'carries no effort')


def test_bag_without_joint_states(records, tmp_path, capsys):
    b = _write_bag(tmp_path / 'no_js', [0.0], None, None, None, topic='/note')
    _refused(records, tmp_path, capsys, b, 'no /joint_states topic (topics: /note)')


def test_bag_too_short(records, tmp_path, capsys):
    t = np.arange(300) * 0.004
    z = np.zeros((300, 4))
    b = _write_bag(tmp_path / 'short', t, z, z, z)
    _refused(records, tmp_path, capsys, b, 'too short')


def test_too_little_excitation(records, tmp_path, capsys):
    """Only the wrist turns: the arm's parameters cannot be told apart."""
    t = np.arange(3000) * 0.004
    robot = records['robot']
    q = np.tile(robot.home, (3000, 1))
    qd = np.zeros((3000, 4))
    qdd = np.zeros((3000, 4))
    q[:, 3] = np.sin(2.0 * t)
    qd[:, 3] = 2.0 * np.cos(2.0 * t)
    qdd[:, 3] = -4.0 * np.sin(2.0 * t)
    tau = robot.motor_torques(q, qd, qdd)
    b = _write_bag(tmp_path / 'wrist_only', t, q, qd, tau)
    line = _refused(records, tmp_path, capsys, b, 'too little excitation: cond(W) =')
    assert '> 1000' in line
