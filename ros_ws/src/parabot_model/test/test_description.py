"""Loader validation: every bad description gives a ConfigError naming the key and the value."""

import copy
import math
from pathlib import Path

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


def test_crank_not_equal_to_rear_span(tmp_path):
    # crank 0.3, rear span of body 3 (loop.T_7_3.d = d3) 0.2: the corner O7 reached through
    # the crank is 0.3 - 0.2 = 0.1 m from the rear end of body 3, along the forearm (whose
    # direction does not change), at every configuration
    msg = load_error(edited_config(tmp_path, edit_row('joint6', 'd', '0.3')))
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
