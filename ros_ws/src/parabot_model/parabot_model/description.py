"""
Load and validate the robot description (config/parabot.yaml) into frozen dataclasses.

Every error names the key at fault and the value found there, e.g.
``limits.joint2.position: lower -0.3 > upper -2.8``. Sections that belong to other modules
(dynamics, sizing) are kept raw in :attr:`RobotDescription.sections` and validated by those
modules. Also owned here: the ranges of the numbers the model takes (ANGLE_BOUND_RAD,
MAGNITUDE_BOUND, LENGTH_BOUND_M, ...; geometry.check_values applies them at run time), the
YAML loader (duplicate keys refused) and the one owner of each length (lengths_m). The
kinematics: geometry.Geometry (built by every model, load_robot's Robot first) refuses a loop
that does not close or a table the closed form cannot take. This module is the bottom floor of
the package: it imports only limits.py (the named configurations' check), and
:func:`default_config_path` says where the shipped description is.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import re
from typing import Any, Dict, Mapping, Tuple

import yaml

from .limits import check_limits

MOTOR_JOINTS = ('joint1', 'joint2', 'joint5', 'joint4')
ALL_JOINTS = tuple(f'joint{i}' for i in range(1, 8))
PASSIVE_JOINTS = ('joint3', 'joint6', 'joint7')
LENGTH_NAMES = ('d2', 'd3', 'd4')
# (joint, MDH field, the length of lengths_m it is, what it is): the lengths of the table the
# geometric model needs. Each has one owner, lengths_m: the table names it ('d2') or holds a
# number equal to it (to LENGTH_AGREEMENT_TOL_M), else a ConfigError naming both keys.
MODEL_LENGTHS = (('joint3', 'd', 'd2', 'the upper arm length d2'),
                 ('joint6', 'd', 'd3', 'the crank length d3'),
                 ('joint7', 'd', 'd2', 'the coupler length'),
                 ('joint4', 'r', 'd4', 'the forearm front span d4'))
LENGTH_AGREEMENT_TOL_M = 1e-12

# --- ranges of the numbers the model takes (SI units; README "Input ranges").
# ANGLE_BOUND_RAD: every angle (a joint angle, a seed, a limit, an MDH angle). Doubles near
# 1e6 are spaced 2^-33 = 1.2e-10 rad apart, so an angle up to it still resolves below the
# 1e-9 rad to which fk and ik round trips agree; 1e7 (spacing 1.9e-9 rad) would not. Beyond,
# the 2 pi window arithmetic loses the angle (at 1e15 the spacing is 0.125 rad). No joint gets
# near: the widest limit window here is +-4.7 rad, and a joint at 4 rad/s needs 69 h to turn
# 1e6 rad.
ANGLE_BOUND_RAD = 1e6
# MAGNITUDE_BOUND: every other joint-space or task-space quantity (rad/s, rad/s^2, rad/s^3,
# N.m, N, m/s): 1e5 times what the drives reach (8.9 rad/s no-load, 9 N.m peak), and small
# enough that the products of the dynamics stay finite (qd^2 <= 1e12; the sum of squares of
# twelve state values <= 1.2e13, one comparison on the hot paths).
MAGNITUDE_BOUND = 1e6
# LENGTH_BOUND_M: a length of the description (lengths_m, MDH d / r, the tool offset, design
# parts): 1 km, 1e3 times this arm. The load-time checks compare chain products to 1e-9 m
# (geometry.CLOSURE_TOL); round-off there is a few eps x length = 2e-13 m at 1 km.
LENGTH_BOUND_M = 1e3
# POSITION_SPAN_MAX_RAD: upper - lower of a joint's position limits, at most two turns. The ik
# lists every 2 pi k solution: at most 3 per joint (81 in all), a bounded answer.
POSITION_SPAN_MAX_RAD = 4.0 * math.pi
# CONFIG_NUMBER_BOUND: any other number of the config (Pa, kg/m^3, ...): 1e3 times the
# stiffest material's Young's modulus (diamond, 1.2e12 Pa), and a product of 20 such numbers
# stays finite.
CONFIG_NUMBER_BOUND = 1e15
# torque_margin: the share of each drive's peak torque a plan may ask (torque_check.py); the
# rest is the feedback's (PD on the tracking error) and the model's error. Used when a config
# has no torque_margin key; config/parabot.yaml states it and says why 0.9.
DEFAULT_TORQUE_MARGIN = 0.9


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
    torque_margin: float = DEFAULT_TORQUE_MARGIN   # plans may ask peak_torque_nm x this, (0, 1]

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
    """
    Refuse (ConfigError naming `path`) a value that is not a mapping keyed by motor joints.

    Keys need not be complete (the caller requires each joint it needs).
    """
    if not isinstance(mapping, Mapping):
        raise ConfigError(f'{path}: expected a mapping of motor joints, got {mapping!r}')
    for key in mapping:
        if key not in MOTOR_JOINTS:
            raise ConfigError(f'{path}.{key}: unknown motor joint {key!r} '
                              f'(expected one of {", ".join(MOTOR_JOINTS)})')


def config_number(value, path: str, *, positive=False, non_negative=False,
                  bound=CONFIG_NUMBER_BOUND, unit='') -> float:
    """
    Return a finite float with |value| <= bound (optionally > 0 or >= 0).

    Otherwise a ConfigError naming `path`, the value and the range (with `unit`).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{path}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{path}: must be finite, got {value!r}')
    if positive and value <= 0.0:
        raise ConfigError(f'{path}: must be > 0, got {value!r}')
    if non_negative and value < 0.0:
        raise ConfigError(f'{path}: must be >= 0, got {value!r}')
    if not -bound <= value <= bound:
        low = '(0' if positive else '[0' if non_negative else f'[{-bound:g}'
        unit = f' {unit}' if unit else ''
        raise ConfigError(f'{path}: {value!r} outside the range {low}, {bound:g}]{unit}')
    return value


def config_length(value, lengths: Mapping[str, float], path: str) -> float:
    """
    Return the length in metres that `value` gives.

    `value`: a length in metres, or the name of one of `lengths_m`, optionally negated ('-d3').
    """
    if isinstance(value, str):
        sign, name = (-1.0, value[1:]) if value.startswith('-') else (1.0, value)
        if name not in lengths:
            raise ConfigError(f'{path}: unknown length name {value!r} '
                              f'(known: {", ".join(sorted(lengths))})')
        return sign * lengths[name]
    return config_number(value, path, bound=LENGTH_BOUND_M, unit='m')


def config_angle(value, path: str) -> float:
    """Return an angle in radians within ANGLE_BOUND_RAD, or raise a ConfigError naming path."""
    return config_number(value, path, bound=ANGLE_BOUND_RAD, unit='rad')


def _vector(value, n: int, path: str, **bounds) -> Tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f'{path}: expected a list of {n} numbers, got {value!r}')
    return tuple(config_number(v, f'{path}[{i}]', **bounds) for i, v in enumerate(value))


def _check_length_owner(path, given, value, owner, lengths, what):
    """
    Refuse a table entry that is not the length lengths_m.<owner> it stands for.

    One owner per length: the entry at `path` (`given` in the YAML, `value` resolved) names
    the length or is a number equal to it; otherwise a ConfigError naming both keys and values.
    """
    want = lengths[owner]
    if abs(value - want) <= LENGTH_AGREEMENT_TOL_M:
        return
    shown = f'{given!r} = {value!r}' if isinstance(given, str) else repr(value)
    raise ConfigError(f'{path} = {shown} disagrees with lengths_m.{owner} = {want!r} ({what} '
                      f'has one owner: write {path.rsplit(".", 1)[1]}: {owner} in the table, or '
                      f'change lengths_m.{owner})')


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
                                     positive=True, bound=LENGTH_BOUND_M, unit='m')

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
            alpha=config_angle(require(raw, 'alpha', path), f'{path}.alpha'),
            d=config_length(require(raw, 'd', path), lengths, f'{path}.d'),
            theta_offset=config_angle(require(raw, 'theta_offset', path), f'{path}.theta_offset'),
            r=config_length(require(raw, 'r', path), lengths, f'{path}.r'))
    missing = [j for j in ALL_JOINTS if j not in rows]
    if missing:
        raise ConfigError(f'mdh: missing rows for {", ".join(missing)}')
    mdh = tuple(rows[j] for j in ALL_JOINTS)
    # the lengths the geometric model reads from the table (geometry.Geometry)
    for joint, key, owner, what in MODEL_LENGTHS:
        value = getattr(rows[joint], key)
        i, raw = raw_rows[joint]
        given = raw[key]
        if not value > 0.0:
            shown = f'{given!r} = {value!r}' if isinstance(given, str) else repr(value)
            raise ConfigError(f'mdh.{joint}.{key} (mdh[{i}].{key}): {what} must be > 0, '
                              f'got {shown}')
        _check_length_owner(f'mdh.{joint}.{key}', given, value, owner, lengths, what)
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
        config_angle(require(raw_t73, 'alpha', 'loop.T_7_3'), 'loop.T_7_3.alpha'),
        config_length(require(raw_t73, 'd', 'loop.T_7_3'), lengths, 'loop.T_7_3.d'),
        config_angle(require(raw_t73, 'theta', 'loop.T_7_3'), 'loop.T_7_3.theta'),
        config_length(require(raw_t73, 'r', 'loop.T_7_3'), lengths, 'loop.T_7_3.r'))
    # the rear span of body 3 (frame 7 to O3) is the crank length: the parallelogram
    _check_length_owner('loop.T_7_3.d', raw_t73['d'], loop_t73[1], 'd3', lengths,
                        'the rear span of body 3 (= the crank length d3)')

    raw_limits = require(data, 'limits', '')
    check_motor_joint_keys(raw_limits, 'limits')
    limits = {}
    for joint in MOTOR_JOINTS:
        path = f'limits.{joint}'
        raw = require(raw_limits, joint, 'limits')
        lower, upper = _vector(require(raw, 'position', path), 2, f'{path}.position',
                               bound=ANGLE_BOUND_RAD, unit='rad')
        if lower > upper:
            raise ConfigError(f'{path}.position: lower {lower!r} > upper {upper!r}')
        if upper - lower > POSITION_SPAN_MAX_RAD:
            raise ConfigError(f'{path}.position: the range [{lower!r}, {upper!r}] spans '
                              f'{upper - lower!r} rad, more than two turns '
                              f'({POSITION_SPAN_MAX_RAD!r} rad)')
        limits[joint] = JointLimits(
            lower=lower, upper=upper,
            velocity=config_number(require(raw, 'velocity', path), f'{path}.velocity',
                                   positive=True, bound=MAGNITUDE_BOUND, unit='rad/s'),
            acceleration=config_number(require(raw, 'acceleration', path), f'{path}.acceleration',
                                       positive=True, bound=MAGNITUDE_BOUND, unit='rad/s^2'),
            jerk=config_number(require(raw, 'jerk', path), f'{path}.jerk', positive=True,
                               bound=MAGNITUDE_BOUND, unit='rad/s^3'))

    raw_par = require(data, 'parallelogram', '')
    pmin = config_angle(require(raw_par, 'min_angle', 'parallelogram'), 'parallelogram.min_angle')
    pmax = config_angle(require(raw_par, 'max_angle', 'parallelogram'), 'parallelogram.max_angle')
    if not 0.0 < pmin < pmax < math.pi:
        raise ConfigError(f'parallelogram: need 0 < min_angle < max_angle < pi (a flat or '
                          f'crossed loop is not allowed), got min_angle {pmin!r}, '
                          f'max_angle {pmax!r}')

    raw_conf = require(data, 'configurations', '')
    if not isinstance(raw_conf, Mapping):
        raise ConfigError(f'configurations: expected a mapping, got {raw_conf!r}')
    configurations = {str(key): _vector(value, 4, f'configurations.{key}',
                                        bound=ANGLE_BOUND_RAD, unit='rad')
                      for key, value in raw_conf.items()}
    if 'home' not in configurations:
        raise ConfigError('configurations.home: missing key')

    raw_tool = require(data, 'tool', '')
    tool_xyz = _vector(require(raw_tool, 'xyz', 'tool'), 3, 'tool.xyz', bound=LENGTH_BOUND_M,
                       unit='m')
    tool_rpy = _vector(require(raw_tool, 'rpy', 'tool'), 3, 'tool.rpy', bound=ANGLE_BOUND_RAD,
                       unit='rad')
    if tool_xyz[0] != 0.0 or tool_xyz[1] != 0.0:
        raise ConfigError(f'tool.xyz: the tool point must lie on the roll axis z4 '
                          f'(x = y = 0), got {list(tool_xyz)!r}')
    front = rows['joint4'].r + tool_xyz[2]
    if not front > 0.0:
        raise ConfigError(f'tool.xyz: the tool point must lie beyond the elbow along the '
                          f'forearm (mdh.joint4.r + z = {front!r} must be > 0), got '
                          f'{list(tool_xyz)!r}')
    gravity = _vector(require(data, 'gravity', ''), 3, 'gravity', bound=MAGNITUDE_BOUND,
                      unit='m/s^2')

    torque_margin = DEFAULT_TORQUE_MARGIN
    if 'torque_margin' in data:
        torque_margin = config_number(data['torque_margin'], 'torque_margin', positive=True,
                                      bound=1.0)

    known = {'name', 'lengths_m', 'mdh', 'loop', 'limits', 'parallelogram', 'configurations',
             'tool', 'gravity', 'torque_margin'}
    sections = {k: v for k, v in data.items() if k not in known}
    desc = RobotDescription(
        name=name, lengths_m=lengths, mdh=mdh, loop_T_7_3=loop_t73, limits=limits,
        parallelogram_range=(pmin, pmax), configurations=configurations,
        tool_xyz=tool_xyz, tool_rpy=tool_rpy, gravity=gravity, source=source,
        sections=sections, torque_margin=torque_margin)
    for key, q in configurations.items():
        found = check_limits(desc, q)
        if not found.ok:
            raise ConfigError(f'configurations.{key}: {found.message}')
    return desc


class DuplicateKeyError(yaml.YAMLError):
    """A YAML mapping holding the same key twice (the message names the key and both lines)."""


class UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a duplicate mapping key instead of keeping the last one."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first = {}
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue            # '<<: *anchor' merges are overridden by design
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                try:
                    if key in first:
                        raise DuplicateKeyError(f'duplicate key {key!r} at line {line} '
                                                f'(first at line {first[key]})')
                except TypeError:
                    continue            # unhashable: the base constructor says so
                first[key] = line
        return super().construct_mapping(node, deep=deep)


# YAML 1.2 reads 1e308 and 1.5e3 as floats, PyYAML's YAML 1.1 as strings (it wants a dot and
# a signed exponent): read them as the numbers they are meant to be (then bounded as any other)
UniqueKeyLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$'),
    list('-+.0123456789'))


def load_yaml(text):
    """Parse YAML text with UniqueKeyLoader (safe tags only, duplicate keys refused)."""
    return yaml.load(text, Loader=UniqueKeyLoader)


def load_description(path) -> RobotDescription:
    """Read and validate a robot YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read ({exc.strerror})') from None
    try:
        data = load_yaml(text)
    except DuplicateKeyError as exc:
        raise ConfigError(f'{path}: {exc}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise ConfigError(f'{path}: malformed YAML{where}: '
                          f'{getattr(exc, "problem", exc)}') from None
    return parse_description(data, str(path))


def default_config_path() -> Path:
    """
    Return the path of the shipped robot description.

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
