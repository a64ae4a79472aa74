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
