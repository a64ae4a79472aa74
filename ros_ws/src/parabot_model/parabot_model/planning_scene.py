"""
The planning scene: primitives (box, sphere, cylinder) in base_link, and their changes.

Read from config/scene.yaml (parameter ``scene_config`` of the nodes that plan)::

    objects:
      - {id: table, type: box, size: [0.8, 1.2, 0.05], xyz: [0.45, 0.0, -0.25], rpy: [0, 0, 0]}
      - {id: part, type: sphere, radius: 0.04, xyz: [0.5, 0.2, 0.0]}
      - {id: post, type: cylinder, radius: 0.03, height: 0.5, xyz: [0.3, -0.3, 0.0]}

box ``size`` = x, y, z extents, cylinder along its z axis, ``rpy`` optional (URDF fixed-axis
roll-pitch-yaw, rad), metres. A scene is immutable: :meth:`PlanningScene.apply` returns a new
scene for a list of operations (ADD, REMOVE, MOVE, as moveit_msgs/CollisionObject), or raises
:class:`SceneError` naming the object and the field; then nothing changes (all or nothing).
"""

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np
import yaml

from .description import config_number, ConfigError, LENGTH_BOUND_M, load_yaml
from .geometry import rpy_matrix

TYPES = ('box', 'sphere', 'cylinder')
# the dimension fields of each primitive, as in the YAML (shape_msgs/SolidPrimitive order)
DIMENSIONS = {'box': ('size',), 'sphere': ('radius',), 'cylinder': ('radius', 'height')}
OP_ADD, OP_REMOVE, OP_MOVE = 'add', 'remove', 'move'
OPERATIONS = (OP_ADD, OP_REMOVE, OP_MOVE)
POSITION_BOUND_M = 100.0      # an object farther than this from the base is a typo


class SceneError(ConfigError):
    """A scene object or operation refused; the message names the object and the field."""


@dataclass(frozen=True)
class SceneObject:
    """One primitive: dimensions (box: x, y, z; sphere: r; cylinder: r, h), pose in base_link."""

    name: str              # the id of the YAML and of the service
    kind: str              # the type: box, sphere, cylinder
    dimensions: Tuple[float, ...]
    xyz: Tuple[float, float, float]
    rpy: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def T(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(*self.rpy)
        T[:3, 3] = self.xyz
        return T

    def as_dict(self) -> dict:
        out = {'id': self.name, 'type': self.kind}
        if self.kind == 'box':
            out['size'] = list(self.dimensions)
        else:
            out['radius'] = self.dimensions[0]
            if self.kind == 'cylinder':
                out['height'] = self.dimensions[1]
        out['xyz'] = list(self.xyz)
        out['rpy'] = list(self.rpy)
        return out


def _number_list(value, n, path, **bounds):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SceneError(f'{path}: expected a list of {n} numbers, got {value!r}')
    return tuple(_number(v, f'{path}[{i}]', **bounds) for i, v in enumerate(value))


def _number(value, path, **bounds):
    try:
        return config_number(value, path, **bounds)
    except ConfigError as exc:
        raise SceneError(str(exc)) from None


def make_object(id_, type_, dimensions, xyz, rpy=(0.0, 0.0, 0.0), path='object'):
    """
    Return a checked SceneObject, or raise SceneError naming `path` and the field.

    dimensions in shape_msgs/SolidPrimitive order: box (x, y, z), sphere (r,), cylinder
    (r, h) (SolidPrimitive lists a cylinder as height, radius: the service converts).
    """
    if not isinstance(id_, str) or not id_:
        raise SceneError(f'{path}.id: expected a non-empty string, got {id_!r}')
    where = f'{path} {id_!r}'
    if type_ not in TYPES:
        raise SceneError(f'{where}: type: unknown primitive type {type_!r} (expected '
                         f'{", ".join(TYPES)})')
    n = {'box': 3, 'sphere': 1, 'cylinder': 2}[type_]
    names = {'box': ('size[0]', 'size[1]', 'size[2]'), 'sphere': ('radius',),
             'cylinder': ('radius', 'height')}[type_]
    dims = tuple(dimensions)
    if len(dims) != n:
        raise SceneError(f'{where}: a {type_} has {n} dimensions ({", ".join(names)}), got '
                         f'{list(dims)!r}')
    dims = tuple(_number(v, f'{where}: {name}', positive=True, bound=LENGTH_BOUND_M, unit='m')
                 for v, name in zip(dims, names))
    xyz = _number_list(xyz, 3, f'{where}: xyz', bound=POSITION_BOUND_M, unit='m')
    rpy = _number_list(rpy, 3, f'{where}: rpy', bound=4.0 * math.pi, unit='rad')
    return SceneObject(id_, type_, dims, xyz, rpy)


def object_from_dict(raw: Mapping, path: str) -> SceneObject:
    """Return the SceneObject of a YAML mapping (module docstring), checked."""
    if not isinstance(raw, Mapping):
        raise SceneError(f'{path}: expected a mapping, got {raw!r}')
    type_ = raw.get('type')
    id_ = raw.get('id')
    if type_ in TYPES:
        allowed = {'id', 'type', 'xyz', 'rpy'} | set(DIMENSIONS[type_])
        extra = sorted(set(raw) - allowed)
        if extra:
            raise SceneError(f'{path} {id_!r}: unknown field {extra[0]!r} for a {type_} '
                             f'(fields: {", ".join(sorted(allowed))})')
        for key in DIMENSIONS[type_] + ('xyz',):
            if key not in raw:
                raise SceneError(f'{path} {id_!r}: {key}: missing')
        if type_ == 'box':
            size = raw['size']
            if not isinstance(size, (list, tuple)) or len(size) != 3:
                raise SceneError(f'{path} {id_!r}: size: expected a list of 3 numbers, got '
                                 f'{size!r}')
            dims = tuple(size)
        else:
            dims = tuple(raw[k] for k in DIMENSIONS[type_])
    else:
        dims = ()
    return make_object(id_, type_, dims, raw.get('xyz'), raw.get('rpy', (0.0, 0.0, 0.0)),
                       path)


@dataclass(frozen=True)
class Operation:
    """One change: ADD an object, REMOVE one by id, MOVE one to a new pose."""

    op: str
    object_id: str
    obj: Optional[SceneObject] = None                    # ADD
    xyz: Optional[Tuple[float, float, float]] = None     # MOVE
    rpy: Optional[Tuple[float, float, float]] = None


@dataclass(frozen=True)
class PlanningScene:
    """An immutable set of objects (ids unique), in base_link."""

    objects: Tuple[SceneObject, ...] = ()

    def __post_init__(self):
        ids = [o.name for o in self.objects]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise SceneError(f'objects: duplicate id {dup[0]!r}')

    @property
    def ids(self) -> Tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    def get(self, object_id: str) -> Optional[SceneObject]:
        return next((o for o in self.objects if o.name == object_id), None)

    def apply(self, operations: Iterable[Operation]) -> 'PlanningScene':
        """Return the scene after all operations, or raise SceneError (nothing applied)."""
        objects = list(self.objects)
        for k, op in enumerate(operations):
            ids = [o.name for o in objects]
            where = f'objects[{k}] {op.object_id!r}'
            if op.op == OP_ADD:
                if op.object_id in ids:
                    raise SceneError(f'{where}: ADD: an object with this id exists (MOVE it, '
                                     f'or REMOVE it first)')
                objects.append(op.obj)
            elif op.op in (OP_REMOVE, OP_MOVE):
                if op.object_id not in ids:
                    raise SceneError(f'{where}: {op.op.upper()}: no object with this id '
                                     f'(known: {", ".join(ids) or "none"})')
                i = ids.index(op.object_id)
                if op.op == OP_REMOVE:
                    objects.pop(i)
                else:
                    old = objects[i]
                    objects[i] = make_object(old.name, old.kind, old.dimensions, op.xyz,
                                             op.rpy, f'objects[{k}]')
            else:
                raise SceneError(f'{where}: operation: unknown {op.op!r} (expected '
                                 f'{", ".join(o.upper() for o in OPERATIONS)})')
        return PlanningScene(tuple(objects))

    def as_dict(self) -> dict:
        return {'objects': [o.as_dict() for o in self.objects]}


def parse_scene(data: Any, source: str = '<scene>') -> PlanningScene:
    """Return the PlanningScene of a parsed scene YAML document (SceneError names the field)."""
    if data is None:
        return PlanningScene()
    if not isinstance(data, Mapping) or set(data) - {'objects'}:
        raise SceneError(f'{source}: expected a mapping with the key objects, got '
                         f'{data!r:.80}')
    raw = data.get('objects') or []
    if not isinstance(raw, list):
        raise SceneError(f'{source}: objects: expected a list, got {raw!r:.80}')
    objects = tuple(object_from_dict(o, f'objects[{i}]') for i, o in enumerate(raw))
    return PlanningScene(objects)


def load_scene(path) -> PlanningScene:
    """Read config/scene.yaml (or `path`); SceneError names the file and the field."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SceneError(f'{path}: cannot read ({exc.strerror})') from None
    try:
        data = load_yaml(text)
    except yaml.YAMLError as exc:
        raise SceneError(f'{path}: malformed YAML: {exc}') from None
    try:
        return parse_scene(data, str(path))
    except SceneError as exc:
        raise SceneError(f'{path}: {exc}') from None


def default_scene_path() -> Path:
    """config/scene.yaml beside the shipped robot description."""
    from .description import default_config_path
    return default_config_path().with_name('scene.yaml')


def scene_clearance_summary(model, scene: PlanningScene, q: Sequence) -> Tuple[float, tuple]:
    """Return the smallest distance over configurations q (K, 4) and its pair (demo)."""
    c = model.clearance(np.asarray(q, dtype=float), scene)
    k = int(np.argmin(c.distance_m))
    return float(c.distance_m[k]), c.pair[k]
