"""Planning scene: the YAML form, refusals naming the field, all-or-nothing operations."""

import math
from pathlib import Path

import numpy as np
from parabot_model import planning_scene as ps
from parabot_model.description import load_yaml
from parabot_model.geometry import rpy_matrix
import pytest

REPO_ROOT = Path(__file__).resolve().parents[4]

ISSUE_FORM = '''
objects:
  - {id: table, type: box, size: [0.8, 1.2, 0.05], xyz: [0.45, 0.0, -0.25], rpy: [0, 0, 0]}
  - {id: part, type: sphere, radius: 0.04, xyz: [0.5, 0.2, 0.0]}
  - {id: post, type: cylinder, radius: 0.03, height: 0.5, xyz: [0.3, -0.3, 0.0], rpy: [0, 0, 0]}
'''


def _parse(text):
    return ps.parse_scene(load_yaml(text))


def test_issue_form_parses():
    scene = _parse(ISSUE_FORM)
    assert scene.ids == ('table', 'part', 'post')
    table, part, post = scene.objects
    assert table.dimensions == (0.8, 1.2, 0.05) and table.xyz == (0.45, 0.0, -0.25)
    assert part.dimensions == (0.04,) and part.rpy == (0.0, 0.0, 0.0)
    assert post.dimensions == (0.03, 0.5)
    np.testing.assert_array_equal(post.T[:3, 3], [0.3, -0.3, 0.0])


def test_shipped_scene_loads():
    scene = ps.load_scene(REPO_ROOT / 'config' / 'scene.yaml')
    assert 'table' in scene.ids and len(scene.ids) >= 2


@pytest.mark.parametrize('line, field', [
    ('{id: cone1, type: cone, radius: 0.1, xyz: [0, 0, 0]}', 'type'),
    ('{id: b, type: box, size: [0.1, -0.2, 0.3], xyz: [0, 0, 0]}', 'size[1]'),
    ('{id: s, type: sphere, radius: -0.04, xyz: [0, 0, 0]}', 'radius'),
    ('{id: c, type: cylinder, radius: 0.03, height: 0.0, xyz: [0, 0, 0]}', 'height'),
    ('{id: s, type: sphere, radius: 0.04, xyz: [.nan, 0, 0]}', 'xyz[0]'),
    ('{id: s, type: sphere, radius: 0.04, xyz: [0, 0, 0], rpy: [0, .inf, 0]}', 'rpy[1]'),
    ('{id: s, type: sphere, radius: 0.04, xyz: [0, 0]}', 'xyz'),
    ('{id: s, type: sphere, radius: 0.04}', 'xyz'),
    ('{id: s, type: sphere, radius: 0.04, size: [1, 1, 1], xyz: [0, 0, 0]}', 'size'),
    ('{type: sphere, radius: 0.04, xyz: [0, 0, 0]}', 'id'),
])
def test_bad_object_refused_naming_the_field(line, field):
    with pytest.raises(ps.SceneError) as err:
        _parse(f'objects:\n  - {{id: ok, type: sphere, radius: 0.1, xyz: [1, 1, 1]}}\n'
               f'  - {line}\n')
    assert 'objects[1]' in str(err.value) and field in str(err.value)


def test_duplicate_id_refused():
    with pytest.raises(ps.SceneError, match="duplicate id 'a'"):
        _parse('objects:\n  - {id: a, type: sphere, radius: 0.1, xyz: [0, 0, 0]}\n'
               '  - {id: a, type: sphere, radius: 0.2, xyz: [1, 0, 0]}\n')


def test_operations_all_or_nothing():
    scene = _parse(ISSUE_FORM)
    before = scene.as_dict()
    good = ps.Operation(ps.OP_ADD, 'ball', ps.make_object('ball', 'sphere', (0.02,),
                                                          (0.1, 0.2, 0.3)))
    bad_cases = [
        [good, ps.Operation(ps.OP_REMOVE, 'nothing')],
        [good, ps.Operation(ps.OP_MOVE, 'post', xyz=(0.0, math.nan, 0.0), rpy=(0, 0, 0))],
        [good, ps.Operation(ps.OP_ADD, 'table', ps.make_object('table', 'sphere', (0.1,),
                                                               (0, 0, 0)))],
        [good, ps.Operation('explode', 'post')],
    ]
    fields = ['nothing', 'xyz[1]', 'exists', 'operation']
    for ops, field in zip(bad_cases, fields):
        with pytest.raises(ps.SceneError) as err:
            scene.apply(ops)
        assert field in str(err.value)
        assert scene.as_dict() == before         # nothing applied
    moved = scene.apply([good, ps.Operation(ps.OP_MOVE, 'post', xyz=(1.0, 2.0, 3.0),
                                            rpy=(0.0, 0.0, 0.5)),
                         ps.Operation(ps.OP_REMOVE, 'part')])
    assert moved.ids == ('table', 'post', 'ball')
    np.testing.assert_allclose(moved.get('post').T[:3, :3], rpy_matrix(0.0, 0.0, 0.5))
    assert moved.get('post').dimensions == (0.03, 0.5)
    assert scene.as_dict() == before


def test_round_trip_through_dict():
    scene = _parse(ISSUE_FORM)
    again = ps.parse_scene(scene.as_dict())
    assert again == scene
