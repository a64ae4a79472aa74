"""The sizing's view of the config: design read from design:, errors that name the key."""

import copy

from parabot_model.description import ConfigError, default_config_path, parse_description
from parabot_model.sizing.config import arm_design, candidate_config, gravity_m_s2, \
    parse_sizing
from parabot_model.sizing.sections import RoundTube, SquareTube
import pytest
import yaml


@pytest.fixture(scope='module')
def raw():
    with open(default_config_path()) as f:
        return yaml.safe_load(f)


def test_design_read_from_design_section(raw):
    desc = parse_description(raw)
    design, payload = arm_design(desc)
    parts = raw['design']['bodies']
    tube3 = next(p for p in parts['body3']['parts'] if p['shape'] == 'hollow_cylinder')
    assert design.sections['body3'] == RoundTube(tube3['outer_m'], tube3['inner_m'])
    tube5 = next(p for p in parts['body5']['parts'] if p['shape'] == 'square_tube')
    assert design.sections['body5'] == SquareTube(tube5['outer_m'], tube5['inner_m'])
    assert payload == sum(p['mass_kg'] for p in parts['body4']['parts'])
    assert design.material.youngs_modulus_pa == raw['design']['material']['youngs_modulus_pa']
    assert design.d3_m == raw['lengths_m']['d3']


def test_candidate_config_round_trip(raw):
    design, _ = arm_design(parse_description(raw))
    new = design.replace(d2_m=0.35, d4_m=0.45,
                         sections={**design.sections, 'body5': SquareTube(0.03, 0.024)})
    out = candidate_config(raw, new)
    back, _ = arm_design(parse_description(out))
    assert back.d2_m == 0.35 and back.d4_m == 0.45
    assert back.sections['body5'] == SquareTube(0.03, 0.024)
    assert raw['lengths_m']['d2'] == 0.4          # the original is untouched


@pytest.mark.parametrize('path, value, message', [
    (('sizing', 'safety_factor'), -2.0, 'sizing.safety_factor: must be > 0'),
    (('sizing', 'safety_factor'), float('nan'), 'sizing.safety_factor: must be finite'),
    (('sizing', 'load_case', 'include_wrist_motor'), 'yes',
     'sizing.load_case.include_wrist_motor'),
    (('sizing', 'buckling_k_factor'), {'body9': 1.0}, 'sizing.buckling_k_factor.body9'),
    (('sizing', 'motor', 'gear_efficiency'), 1.5, 'sizing.motor.gear_efficiency'),
    (('sizing', 'optimisation', 'lengths_m', 'd2'), [0.5, 0.3, 0.1],
     'sizing.optimisation.lengths_m.d2'),
    (('sizing', 'optimisation', 'tubes', 'body3', 'kind'), 'hexagon',
     'sizing.optimisation.tubes.body3.kind'),
])
def test_bad_sizing_config_is_named(raw, path, value, message):
    data = copy.deepcopy(raw)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(ConfigError, match=message.replace('.', r'\.')):
        parse_sizing(parse_description(data))


def test_missing_sizing_section(raw):
    data = copy.deepcopy(raw)
    del data['sizing']
    with pytest.raises(ConfigError, match='sizing: missing section'):
        parse_sizing(parse_description(data))


def test_gravity_is_the_robots_and_must_be_vertical(raw):
    data = copy.deepcopy(raw)
    data['gravity'] = [0.0, 0.0, -9.0]
    assert gravity_m_s2(parse_description(data)) == 9.0
    data['gravity'] = [0.0, 1.0, -9.81]
    with pytest.raises(ConfigError, match=r'^gravity: the sizing needs gravity along -z .*'
                                          r'\[0\.0, 1\.0, -9\.81\]$'):
        gravity_m_s2(parse_description(data))
    data['gravity'] = [0.0, 0.0, 9.81]
    with pytest.raises(ConfigError, match='gravity'):
        gravity_m_s2(parse_description(data))
