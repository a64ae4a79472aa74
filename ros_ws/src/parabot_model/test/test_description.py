"""Loader validation: every bad description gives a ConfigError naming the key and the value."""

import copy
import dataclasses
import math
from pathlib import Path
import warnings

import numpy as np
from parabot_model.description import ConfigError, load_description, parse_description
import pytest
import yaml

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
BASE = yaml.safe_load(CONFIG_PATH.read_text())


def mutated(fn):
    data = copy.deepcopy(BASE)
    fn(data)
    return data


def error_of(data):
    with pytest.raises(ConfigError) as info:
        parse_description(data)
    return str(info.value)


def test_the_shipped_config_loads():
    desc = load_description(CONFIG_PATH)
    assert desc.row('joint3').d == 0.4 and desc.row('joint6').d == 0.2
    assert desc.row('joint4').r == 0.4
    assert desc.limits['joint2'].lower < desc.limits['joint2'].upper


@pytest.mark.parametrize('path', [
    ('lengths_m', 'd3'),
    ('limits', 'joint5', 'velocity'),
    ('parallelogram', 'max_angle'),
    ('tool', 'rpy'),
    ('gravity',),
])
def test_missing_key_named(path):
    def drop(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    msg = error_of(mutated(drop))
    assert '.'.join(path) in msg and 'missing' in msg


def test_negative_length_named():
    msg = error_of(mutated(lambda d: d['lengths_m'].__setitem__('d2', -0.4)))
    assert 'lengths_m.d2' in msg and '-0.4' in msg


def test_nan_named():
    msg = error_of(mutated(lambda d: d['limits']['joint1'].__setitem__('velocity', math.nan)))
    assert 'limits.joint1.velocity' in msg and 'nan' in msg
    msg = error_of(mutated(lambda d: d['mdh'][1].__setitem__('alpha', float('nan'))))
    assert 'mdh.joint2.alpha' in msg and 'nan' in msg


def test_lower_above_upper_named():
    msg = error_of(mutated(lambda d: d['limits']['joint2'].__setitem__('position',
                                                                       [-0.3, -2.8])))
    assert 'limits.joint2.position' in msg and '-0.3' in msg and '-2.8' in msg


def test_parallelogram_range_must_stay_open():
    msg = error_of(mutated(lambda d: d['parallelogram'].__setitem__('max_angle', 3.2)))
    assert 'parallelogram' in msg and '3.2' in msg


def test_home_outside_limits_named():
    msg = error_of(mutated(lambda d: d['configurations'].__setitem__('home',
                                                                     [0.0, 0.0, -3.0, 0.0])))
    assert 'configurations.home' in msg and 'joint2' in msg


def test_unknown_joint_name():
    msg = error_of(mutated(lambda d: d['limits'].__setitem__('joint9', d['limits']['joint1'])))
    assert 'joint9' in msg


def test_malformed_yaml(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: parabot\nlengths_m: {d2: 0.4\n')
    with pytest.raises(ConfigError, match='malformed YAML'):
        load_description(bad)


# ----------------------------------------------------------------- kinematic consistency
CONFIG_TEXT = CONFIG_PATH.read_text()


def edited_config(tmp_path, *edits):
    """config/parabot.yaml with text replacements (each `old` must occur exactly once)."""
    text = CONFIG_TEXT
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / 'parabot.yaml'
    path.write_text(text)
    return path


def load_error(path):
    from parabot_model import load_robot
    with pytest.raises(ConfigError) as info:
        load_robot(path)
    return str(info.value)


def row_line(joint):
    return next(line for line in CONFIG_TEXT.splitlines() if f'joint: {joint},' in line)


def edit_row(joint, key, value):
    """Replace `key: old` by `key: value` in the mdh row of `joint`."""
    line = row_line(joint)
    fields = line.split(', ')
    i = next(k for k, f in enumerate(fields) if f.strip().startswith(f'{key}:'))
    fields[i] = f'{fields[i].split(":")[0]}: {value}'
    return line, ', '.join(fields) + ('}' if not fields[-1].endswith('}') else '')


def test_the_shipped_config_passes_the_kinematic_checks(tmp_path):
    path = edited_config(tmp_path)          # the text unchanged, through the same route
    assert load_description(path).row('joint6').d == 0.2


@pytest.mark.parametrize('joint, key, index, what', [
    ('joint3', 'd', 2, 'upper arm'), ('joint6', 'd', 5, 'crank'),
    ('joint7', 'd', 6, 'coupler'), ('joint4', 'r', 3, 'front span')])
@pytest.mark.parametrize('value', ['-0.4', '0.0'])
def test_mdh_lengths_must_be_positive(tmp_path, joint, key, index, what, value):
    msg = load_error(edited_config(tmp_path, edit_row(joint, key, value)))
    assert msg.startswith(f'mdh.{joint}.{key} (mdh[{index}].{key}): ') and what in msg
    assert msg.endswith(f'must be > 0, got {float(value)!r}')


def test_mdh_length_by_name_negated(tmp_path):
    msg = load_error(edited_config(tmp_path, edit_row('joint3', 'd', '-d2')))
    assert msg.startswith('mdh.joint3.d (mdh[2].d): ') and "got '-d2' = -0.4" in msg


def test_crank_number_disagreeing_with_lengths_is_refused(tmp_path):
    # one owner per length: a literal 0.3 for the crank beside lengths_m.d3 = 0.2
    msg = load_error(edited_config(tmp_path, edit_row('joint6', 'd', '0.3')))
    assert msg.startswith('mdh.joint6.d = 0.3 disagrees with lengths_m.d3 = 0.2 ')
    # a number equal to the length is accepted (the table may hold the number)
    path = edited_config(tmp_path, edit_row('joint6', 'd', '0.2'))
    assert load_description(path).row('joint6').d == 0.2


def test_rear_span_number_disagreeing_with_lengths_is_refused(tmp_path):
    msg = load_error(edited_config(
        tmp_path, ('T_7_3: {alpha: 0.0, d: d3,', 'T_7_3: {alpha: 0.0, d: 0.25,')))
    assert msg.startswith('loop.T_7_3.d = 0.25 disagrees with lengths_m.d3 = 0.2 ')


def test_length_named_wrongly_is_refused(tmp_path):
    # the upper arm row naming the crank length: both keys and values named
    msg = load_error(edited_config(tmp_path, edit_row('joint3', 'd', 'd3')))
    assert msg.startswith("mdh.joint3.d = 'd3' = 0.2 disagrees with lengths_m.d2 = 0.4 ")


def test_crank_not_equal_to_rear_span_diagnosed_by_the_geometry():
    # the loader cannot produce this table any more (one owner per length); the geometry's
    # own closure diagnosis still names the keys for a description built in code.
    # crank 0.3, rear span of body 3 (loop.T_7_3.d) 0.2: the corner O7 reached through the
    # crank is 0.3 - 0.2 = 0.1 m from the rear end of body 3, along the forearm (whose
    # direction does not change), at every configuration
    from parabot_model.geometry import Geometry
    desc = load_description(CONFIG_PATH)
    rows = list(desc.mdh)
    rows[5] = dataclasses.replace(rows[5], d=0.3)
    with pytest.raises(ConfigError) as info:
        Geometry(dataclasses.replace(desc, mdh=tuple(rows)))
    msg = str(info.value)
    assert msg.startswith('loop.T_7_3 does not close the parallelogram (closure residual 0.1 m')
    assert 'loop.T_7_3.d = 0.2' in msg and 'mdh.joint6.d' in msg and 'imply 0.3' in msg


def test_wrong_loop_theta(tmp_path):
    # frame 7 on body 3 is Rz(-theta) Tx(-d3) away from O3: rotating it by
    # delta = theta - (-pi/2) moves O7 on a circle of radius d3 by the chord 2 d3 sin(delta / 2)
    # and turns it by delta, at every configuration
    theta = -1.2
    delta = theta + math.pi / 2
    msg = load_error(edited_config(
        tmp_path, ('T_7_3: {alpha: 0.0, d: d3, theta: -1.5707963267948966, r: 0.0}',
                   f'T_7_3: {{alpha: 0.0, d: d3, theta: {theta}, r: 0.0}}')))
    chord = 2 * 0.2 * math.sin(delta / 2)
    assert f'closure residual {chord:.3g} m / {delta:.3g} rad' in msg
    assert 'loop.T_7_3.theta = -1.2' in msg and f'imply {-math.pi / 2:.12g}' in msg


def test_coupler_not_equal_to_upper_arm(tmp_path):
    msg = load_error(edited_config(tmp_path, edit_row('joint7', 'd', '0.3')))
    assert msg.startswith('mdh.joint7.d = 0.3 disagrees with lengths_m.d2 = 0.4 ')
    # built in code, the geometry's diagnosis names both rows
    from parabot_model.geometry import Geometry
    desc = load_description(CONFIG_PATH)
    rows = list(desc.mdh)
    rows[6] = dataclasses.replace(rows[6], d=0.3)
    with pytest.raises(ConfigError) as info:
        Geometry(dataclasses.replace(desc, mdh=tuple(rows)))
    msg = str(info.value)
    assert msg.startswith('mdh: the rows of the loop do not form the parallelogram')
    assert 'mdh.joint7.d = 0.3 differs from mdh.joint3.d = 0.4' in msg


@pytest.mark.parametrize('joint, value, expected', [
    ('joint2', '-1.2', 'mdh.joint2.alpha = -1.2 and mdh.joint5.alpha'),   # the loop opens
    ('joint6', '0.3', 'mdh.joint6.alpha = 0.3'),                           # the loop opens
    ('joint4', '1.5707963267948966', 'mdh.joint4.alpha = 1.5707963267948966 (the closed '
     'form needs -1.5707963267948966)'),                                   # the loop closes
])
def test_changed_alpha_is_a_config_error(tmp_path, joint, value, expected):
    # at load, naming the key: not a NotImplementedError at the first ik call
    msg = load_error(edited_config(tmp_path, edit_row(joint, 'alpha', value)))
    assert expected in msg


def test_base_height_not_supported_by_the_closed_form(tmp_path):
    # a shoulder 0.1 m above the base moves every pose by 0.1 m: the closed form assumes 0
    msg = load_error(edited_config(tmp_path, edit_row('joint1', 'r', '0.1')))
    assert 'differs from the MDH chain product by 0.1 ' in msg
    assert 'mdh.joint1.r = 0.1 (the closed form needs 0.0)' in msg


def test_tool_behind_the_elbow(tmp_path):
    msg = load_error(edited_config(tmp_path, ('xyz: [0.0, 0.0, 0.0]', 'xyz: [0.0, 0.0, -0.5]')))
    assert msg.startswith('tool.xyz: ') and '-0.5' in msg


# ----------------------------------------------------------------- YAML keys and number ranges
def test_duplicate_key_names_the_key_and_both_lines(tmp_path):
    lines = CONFIG_TEXT.splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if line.startswith('  d2: 0.4'))
    lines.insert(first + 1, '  d2: 0.5\n')          # the second d2 of lengths_m
    path = tmp_path / 'parabot.yaml'
    path.write_text(''.join(lines))
    with pytest.raises(ConfigError) as info:
        load_description(path)
    # lines are 1-based: the first d2 at index `first`, the second right below it
    assert str(info.value) == (f"{path}: duplicate key 'd2' at line {first + 2} "
                               f'(first at line {first + 1})')


def test_duplicate_key_in_a_flow_mapping_on_one_line(tmp_path):
    path = edited_config(tmp_path, ('T_7_3: {alpha: 0.0, d: d3,',
                                    'T_7_3: {alpha: 0.0, d: d3, d: d2,'))
    line = 1 + next(i for i, t in enumerate(path.read_text().splitlines()) if 'T_7_3:' in t)
    with pytest.raises(ConfigError, match=rf"duplicate key 'd' at line {line} \(first at "
                                          rf'line {line}\)$'):
        load_description(path)


def test_yaml_merge_keys_are_not_duplicates_and_exponents_are_numbers():
    from parabot_model.description import load_yaml
    assert load_yaml('a: &x {k: 1}\nb:\n  <<: *x\n  k: 2\n') == {'a': {'k': 1}, 'b': {'k': 2}}
    assert load_yaml('[1e3, -2E-2, 1.5e3, 1e, e3, 0.4]') == [1000.0, -0.02, 1500.0, '1e', 'e3',
                                                             0.4]


@pytest.mark.parametrize('text', ['1e308', '1.0e+308'])
def test_overflowing_length_is_refused_at_its_key(tmp_path, text):
    # 1e308 (YAML 1.2 float, a string for PyYAML's YAML 1.1) is read as the number as well
    path = edited_config(tmp_path, ('  d2: 0.4 ', f'  d2: {text} '))
    with warnings.catch_warnings():
        warnings.simplefilter('error')                  # no numpy overflow warning on the way
        with pytest.raises(ConfigError) as info:
            load_description(path)
    assert str(info.value) == 'lengths_m.d2: 1e+308 outside the range (0, 1000] m'


@pytest.mark.parametrize('path, value, expected', [
    (('limits', 'joint4', 'position'), [-1e308, 1e308],
     'limits.joint4.position[0]: -1e+308 outside the range [-1e+06, 1e+06] rad'),
    (('limits', 'joint1', 'position'), [-7.0, 7.0],
     'limits.joint1.position: the range [-7.0, 7.0] spans 14.0 rad, more than two turns '
     f'({4 * math.pi!r} rad)'),
    (('limits', 'joint2', 'velocity'), 1e300,
     'limits.joint2.velocity: 1e+300 outside the range (0, 1e+06] rad/s'),
    (('gravity',), [0.0, 0.0, -1e9], 'gravity[2]: -1000000000.0 outside the range '
     '[-1e+06, 1e+06] m/s^2'),
    (('tool', 'xyz'), [0.0, 0.0, 2e3], 'tool.xyz[2]: 2000.0 outside the range [-1000, 1000] m'),
    (('mdh', 1, 'alpha'), 1e7, 'mdh.joint2.alpha: 10000000.0 outside the range [-1e+06, 1e+06] '
     'rad'),
])
def test_absurd_numbers_refused_at_their_key(path, value, expected):
    def put(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    assert error_of(mutated(put)) == expected


def test_limits_of_two_turns_load_and_ik_answers():
    # the widest range accepted: joint4 over [-2 pi, 2 pi]; a roll r has the 2 pi k windows
    # r - 2 pi, r, r + 2 pi inside (r in (0, 2 pi)): 3 solutions per branch, fast
    from parabot_model.robot import Robot
    data = mutated(lambda d: d['limits']['joint4'].__setitem__('position',
                                                               [-2 * math.pi, 2 * math.pi]))
    robot = Robot(parse_description(data))
    q = [0.0, -1.2, -2.9, 1.0]
    res = robot.ik(robot.fk(q))
    rolls = sorted(float(s[3]) for s in res.solutions if abs(s[0]) < 1e-9)
    assert res.success
    assert rolls == pytest.approx([1.0 - 2 * math.pi, 1.0], abs=1e-9)


# ----------------------------------------------------------------- one owner per length
def test_changing_d2_changes_reach_masses_and_sizing_together(tmp_path):
    from parabot_model import load_robot
    from parabot_model.sizing.config import arm_design
    robot = load_robot(edited_config(tmp_path, ('  d2: 0.4 ', '  d2: 0.35 ')))
    d2, d4 = 0.35, 0.4
    # reach: at home the upper arm is vertical (up d2) and the forearm horizontal (d4 ahead,
    # the tool point on the flange): tool at (d4, 0, d2); farthest reach d2 + d4
    np.testing.assert_allclose(robot.fk(robot.home)[:3, 3], [d4, 0.0, d2], atol=1e-12)
    assert robot.ik_solver.r_max == pytest.approx(d2 + d4, abs=1e-12)
    far = robot.ik([d2 + d4 + 0.01, 0.0, 0.0], position_only=True)
    assert far.reason == 'out_of_reach' and '0.75 m with the arm stretched' in far.message
    # masses: tube mass = density * area * length; square tube 74/70 mm (body 2) and 26/20 mm
    # (body 6), both d2 long; aluminium 2700 kg/m^3
    area2 = 0.074 ** 2 - 0.070 ** 2                     # 5.76e-4 m^2
    area6 = 0.026 ** 2 - 0.020 ** 2                     # 2.76e-4 m^2
    body2 = robot.inertial_model.bodies[2]
    assert body2.mass_kg == pytest.approx(2700.0 * area2 * d2, rel=1e-12)     # 0.54432 kg
    # the tube's centroid at mid-length along x2: MX = m d2 / 2
    assert body2.first_moment_kg_m[0] == pytest.approx(2700.0 * area2 * d2 * d2 / 2, rel=1e-12)
    # the sizing reads the same length
    design, _ = arm_design(robot.description)
    assert design.d2_m == d2
    assert design.tube_mass_kg('body2') == pytest.approx(2700.0 * area2 * d2, rel=1e-12)
    assert design.tube_mass_kg('body6') == pytest.approx(2700.0 * area6 * d2, rel=1e-12)
