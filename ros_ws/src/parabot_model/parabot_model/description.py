"""Load and validate the robot description (config/parabot.yaml) into frozen dataclasses.

Every error names the key at fault and the value found there, e.g.
``limits.joint2.position: lower -0.3 > upper -2.8``. Sections that belong to other modules
(dynamics, sizing) are kept raw in :attr:`RobotDescription.sections` and validated by those
modules; so is the kinematics: geometry.Geometry (built by every model, load_robot's Robot
first) refuses a loop that does not close or a table the closed form cannot take. This module
is the bottom floor of the package: it imports only limits.py (the named configurations'
check), and :func:`default_config_path` says where the shipped description is.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any, Dict, Mapping, Tuple

import yaml

from .limits import check_limits

MOTOR_JOINTS = ('joint1', 'joint2', 'joint5', 'joint4')
ALL_JOINTS = tuple(f'joint{i}' for i in range(1, 8))
PASSIVE_JOINTS = ('joint3', 'joint6', 'joint7')
LENGTH_NAMES = ('d2', 'd3', 'd4')
# (joint, MDH field, what it is): lengths of the table the geometric model needs > 0
MODEL_LENGTHS = (('joint3', 'd', 'the upper arm length d2'),
                 ('joint6', 'd', 'the crank length d3'),
                 ('joint7', 'd', 'the coupler length'),
                 ('joint4', 'r', 'the forearm front span d4'))


class ConfigError(ValueError):
    """A robot description that cannot be used; the message names the key and the value."""


@dataclass(frozen=True)
class MdhRow:
    """One row of the Khalil–Kleinfinger table: ^{a}T_j = Rx(alpha) Tx(d) Rz(theta) Tz(r)."""

    joint: str
    index: int             # j in joint<j>
    antecedent: int        # a(j); 0 is the base
    motorized: bool
    alpha: float           # rad
    d: float               # m
    theta_offset: float    # rad, added to the joint variable
    r: float               # m


@dataclass(frozen=True)
class JointLimits:
    lower: float           # rad
    upper: float           # rad
    velocity: float        # rad/s
    acceleration: float    # rad/s^2
    jerk: float            # rad/s^3


@dataclass(frozen=True)
class RobotDescription:
    name: str
    lengths_m: Dict[str, float]
    mdh: Tuple[MdhRow, ...]                    # rows in joint order joint1..joint7
    loop_T_7_3: Tuple[float, float, float, float]  # (alpha, d, theta, r) of the constant 7T3
    limits: Dict[str, JointLimits]             # motor joints only
    parallelogram_range: Tuple[float, float]   # (min, max) of psi = theta6 = theta2 - theta5, rad
    configurations: Dict[str, Tuple[float, ...]]  # motor order
    tool_xyz: Tuple[float, float, float]
    tool_rpy: Tuple[float, float, float]
    gravity: Tuple[float, float, float]
    source: str = ''
    sections: Dict[str, Any] = field(default_factory=dict)  # raw dynamics/sizing/... sections

    @property
    def motor_joints(self) -> Tuple[str, ...]:
        return MOTOR_JOINTS

    def row(self, joint: str) -> MdhRow:
        return self.mdh[int(joint[len('joint'):]) - 1]

    @property
    def home(self) -> Tuple[float, ...]:
        return self.configurations['home']


def require(mapping: Mapping, key: str, path: str):
    """mapping[key], or a ConfigError naming `path.key` (the YAML sections' parsers share it)."""
    if not isinstance(mapping, Mapping):
        raise ConfigError(f'{path}: expected a mapping, got {mapping!r}')
    if key not in mapping:
        raise ConfigError(f'{path + "." if path else ""}{key}: missing key')
    return mapping[key]


def check_motor_joint_keys(mapping, path: str) -> None:
    """Refuse (ConfigError naming `path`) a value that is not a mapping keyed by motor joints.

    Keys need not be complete (the caller requires each joint it needs).
    """
    if not isinstance(mapping, Mapping):
        raise ConfigError(f'{path}: expected a mapping of motor joints, got {mapping!r}')
    for key in mapping:
        if key not in MOTOR_JOINTS:
            raise ConfigError(f'{path}.{key}: unknown motor joint {key!r} '
                              f'(expected one of {", ".join(MOTOR_JOINTS)})')


def config_number(value, path: str, *, positive=False, non_negative=False) -> float:
    """A finite float (optionally > 0 or >= 0), or a ConfigError naming `path` and the value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{path}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{path}: must be finite, got {value!r}')
    if positive and value <= 0.0:
        raise ConfigError(f'{path}: must be > 0, got {value!r}')
    if non_negative and value < 0.0:
        raise ConfigError(f'{path}: must be >= 0, got {value!r}')
    return value


def config_length(value, lengths: Mapping[str, float], path: str) -> float:
    """A length in metres, or the name of one of `lengths_m`, optionally negated ('-d3')."""
    if isinstance(value, str):
        sign, name = (-1.0, value[1:]) if value.startswith('-') else (1.0, value)
        if name not in lengths:
            raise ConfigError(f'{path}: unknown length name {value!r} '
                              f'(known: {", ".join(sorted(lengths))})')
        return sign * lengths[name]
    return config_number(value, path)


def _vector(value, n: int, path: str) -> Tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f'{path}: expected a list of {n} numbers, got {value!r}')
    return tuple(config_number(v, f'{path}[{i}]') for i, v in enumerate(value))


def parse_description(data: Any, source: str = '<dict>') -> RobotDescription:
    """Validate a parsed YAML document and build the description."""
    if not isinstance(data, Mapping):
        raise ConfigError(f'{source}: top level must be a mapping, got {type(data).__name__}')
    name = require(data, 'name', '')
    if not isinstance(name, str) or not name:
        raise ConfigError(f'name: expected a non-empty string, got {name!r}')

    raw_lengths = require(data, 'lengths_m', '')
    lengths = {}
    for key in LENGTH_NAMES:
        lengths[key] = config_number(require(raw_lengths, key, 'lengths_m'), f'lengths_m.{key}',
                                     positive=True)

    raw_mdh = require(data, 'mdh', '')
    if not isinstance(raw_mdh, list):
        raise ConfigError(f'mdh: expected a list of 7 rows, got {raw_mdh!r}')
    rows = {}
    raw_rows = {}
    for i, raw in enumerate(raw_mdh):
        path = f'mdh[{i}]'
        joint = require(raw, 'joint', path)
        if joint not in ALL_JOINTS:
            raise ConfigError(f'{path}.joint: unknown joint name {joint!r} '
                              f'(expected joint1..joint7)')
        if joint in rows:
            raise ConfigError(f'{path}.joint: duplicate joint {joint!r}')
        path = f'mdh.{joint}'
        index = int(joint[len('joint'):])
        antecedent = require(raw, 'antecedent', path)
        if isinstance(antecedent, bool) or not isinstance(antecedent, int) \
                or not 0 <= antecedent < index:
            raise ConfigError(f'{path}.antecedent: expected an integer in [0, {index - 1}], '
                              f'got {antecedent!r}')
        motorized = require(raw, 'motorized', path)
        if not isinstance(motorized, bool):
            raise ConfigError(f'{path}.motorized: expected true or false, got {motorized!r}')
        if motorized != (joint in MOTOR_JOINTS):
            raise ConfigError(f'{path}.motorized: {motorized!r} contradicts the motor joints '
                              f'{", ".join(MOTOR_JOINTS)}')
        raw_rows[joint] = (i, raw)
        rows[joint] = MdhRow(
            joint=joint, index=index, antecedent=antecedent, motorized=motorized,
            alpha=config_number(require(raw, 'alpha', path), f'{path}.alpha'),
            d=config_length(require(raw, 'd', path), lengths, f'{path}.d'),
            theta_offset=config_number(require(raw, 'theta_offset', path), f'{path}.theta_offset'),
            r=config_length(require(raw, 'r', path), lengths, f'{path}.r'))
    missing = [j for j in ALL_JOINTS if j not in rows]
    if missing:
        raise ConfigError(f'mdh: missing rows for {", ".join(missing)}')
    mdh = tuple(rows[j] for j in ALL_JOINTS)
    # the lengths the geometric model reads from the table (geometry.Geometry)
    for joint, key, what in MODEL_LENGTHS:
        value = getattr(rows[joint], key)
        if not value > 0.0:
            i, raw = raw_rows[joint]
            given = raw[key]
            shown = f'{given!r} = {value!r}' if isinstance(given, str) else repr(value)
            raise ConfigError(f'mdh.{joint}.{key} (mdh[{i}].{key}): {what} must be > 0, '
                              f'got {shown}')
    expected_tree = {2: 1, 3: 2, 4: 3, 5: 1, 6: 5, 7: 6}
    for j, a in expected_tree.items():
        if mdh[j - 1].antecedent != a:
            raise ConfigError(f'mdh.joint{j}.antecedent: {mdh[j - 1].antecedent} does not '
                              f'describe the parallelogram arm (expected {a})')

    raw_loop = require(data, 'loop', '')
    cut = require(raw_loop, 'cut_joint', 'loop')
    if cut != 'joint7':
        raise ConfigError(f'loop.cut_joint: only joint7 is supported, got {cut!r}')
    body = require(raw_loop, 'closes_on_body', 'loop')
    if body != 3:
        raise ConfigError(f'loop.closes_on_body: only body 3 is supported, got {body!r}')
    raw_t73 = require(raw_loop, 'T_7_3', 'loop')
    loop_t73 = (
        config_number(require(raw_t73, 'alpha', 'loop.T_7_3'), 'loop.T_7_3.alpha'),
        config_length(require(raw_t73, 'd', 'loop.T_7_3'), lengths, 'loop.T_7_3.d'),
        config_number(require(raw_t73, 'theta', 'loop.T_7_3'), 'loop.T_7_3.theta'),
        config_length(require(raw_t73, 'r', 'loop.T_7_3'), lengths, 'loop.T_7_3.r'))

    raw_limits = require(data, 'limits', '')
    check_motor_joint_keys(raw_limits, 'limits')
    limits = {}
    for joint in MOTOR_JOINTS:
        path = f'limits.{joint}'
        raw = require(raw_limits, joint, 'limits')
        lower, upper = _vector(require(raw, 'position', path), 2, f'{path}.position')
        if lower > upper:
            raise ConfigError(f'{path}.position: lower {lower!r} > upper {upper!r}')
        limits[joint] = JointLimits(
            lower=lower, upper=upper,
            velocity=config_number(require(raw, 'velocity', path), f'{path}.velocity',
                                   positive=True),
            acceleration=config_number(require(raw, 'acceleration', path), f'{path}.acceleration',
                                       positive=True),
            jerk=config_number(require(raw, 'jerk', path), f'{path}.jerk', positive=True))

    raw_par = require(data, 'parallelogram', '')
    pmin = config_number(require(raw_par, 'min_angle', 'parallelogram'), 'parallelogram.min_angle')
    pmax = config_number(require(raw_par, 'max_angle', 'parallelogram'), 'parallelogram.max_angle')
    if not 0.0 < pmin < pmax < math.pi:
        raise ConfigError(f'parallelogram: need 0 < min_angle < max_angle < pi (a flat or '
                          f'crossed loop is not allowed), got min_angle {pmin!r}, '
                          f'max_angle {pmax!r}')

    raw_conf = require(data, 'configurations', '')
    if not isinstance(raw_conf, Mapping):
        raise ConfigError(f'configurations: expected a mapping, got {raw_conf!r}')
    configurations = {str(key): _vector(value, 4, f'configurations.{key}')
                      for key, value in raw_conf.items()}
    if 'home' not in configurations:
        raise ConfigError('configurations.home: missing key')

    raw_tool = require(data, 'tool', '')
    tool_xyz = _vector(require(raw_tool, 'xyz', 'tool'), 3, 'tool.xyz')
    tool_rpy = _vector(require(raw_tool, 'rpy', 'tool'), 3, 'tool.rpy')
    if tool_xyz[0] != 0.0 or tool_xyz[1] != 0.0:
        raise ConfigError(f'tool.xyz: the tool point must lie on the roll axis z4 '
                          f'(x = y = 0), got {list(tool_xyz)!r}')
    front = rows['joint4'].r + tool_xyz[2]
    if not front > 0.0:
        raise ConfigError(f'tool.xyz: the tool point must lie beyond the elbow along the '
                          f'forearm (mdh.joint4.r + z = {front!r} must be > 0), got '
                          f'{list(tool_xyz)!r}')
    gravity = _vector(require(data, 'gravity', ''), 3, 'gravity')

    known = {'name', 'lengths_m', 'mdh', 'loop', 'limits', 'parallelogram', 'configurations',
             'tool', 'gravity'}
    sections = {k: v for k, v in data.items() if k not in known}
    desc = RobotDescription(
        name=name, lengths_m=lengths, mdh=mdh, loop_T_7_3=loop_t73, limits=limits,
        parallelogram_range=(pmin, pmax), configurations=configurations,
        tool_xyz=tool_xyz, tool_rpy=tool_rpy, gravity=gravity, source=source,
        sections=sections)
    for key, q in configurations.items():
        found = check_limits(desc, q)
        if not found.ok:
            raise ConfigError(f'configurations.{key}: {found.message}')
    return desc


def load_description(path) -> RobotDescription:
    """Read and validate a robot YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read ({exc.strerror})') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise ConfigError(f'{path}: malformed YAML{where}: '
                          f'{getattr(exc, "problem", exc)}') from None
    return parse_description(data, str(path))


def default_config_path() -> Path:
    """Return the path of the shipped robot description.

    The installed share/parabot_model/config/parabot.yaml when the package is installed, else
    the repository's config/parabot.yaml.
    """
    here = Path(__file__).resolve()
    for parent in here.parents:
        for cand in (parent / 'share' / 'parabot_model' / 'config' / 'parabot.yaml',
                     parent / 'config' / 'parabot.yaml'):
            if cand.is_file():
                return cand
    raise FileNotFoundError('config/parabot.yaml not found; pass the path explicitly')
