"""
Design data -> Khalil standard inertial parameters of each body (thesis §1.4, §4.5–4.6).

The ``design:`` section of config/parabot.yaml describes each body as simple parts (tubes,
point masses) placed in the body's own MDH frame j. They are summed into the standard
parameters of body j (thesis 3.2 notation, Khalil & Dombre):

* ``M_j``  mass (kg),
* ``MS_j`` first moment ``M_j * O_jG_j`` (kg m), in frame j,
* ``J_j``  inertia tensor about O_j (kg m^2), in frame j.

Explicit ``design.standard_parameters.body<j>`` (identified values) replace the derived ones.
Drives (``design.drives``) give the gear ratio, rotor inertia, Coulomb and viscous friction and
the peak output torque of each motor joint.

``python -m parabot_model.inertia [config.yaml]`` prints the table.
"""

from dataclasses import dataclass
import math
import sys
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from .description import check_motor_joint_keys, config_length, config_number, ConfigError, \
    default_config_path, load_description, MOTOR_JOINTS, require, RobotDescription

BODIES = (1, 2, 3, 4, 5, 6)
AXES = {'x': 0, 'y': 1, 'z': 2}
SHAPES = ('point_mass', 'square_tube', 'hollow_cylinder')


@dataclass(frozen=True)
class Material:
    name: str
    density_kg_m3: float
    youngs_modulus_pa: float
    yield_strength_pa: float


@dataclass(frozen=True)
class Part:
    """One part of a body, resolved to numbers (frame of its body)."""

    name: str
    shape: str
    mass_kg: float
    com_m: Tuple[float, float, float]            # centre of mass in the body frame
    inertia_com_kg_m2: Tuple[Tuple[float, ...], ...]   # about its centre, body-frame axes
    # tube geometry (None for point masses)
    axis: str = ''
    from_m: float = 0.0
    to_m: float = 0.0
    outer_m: float = 0.0
    inner_m: float = 0.0

    @property
    def length_m(self):
        return abs(self.to_m - self.from_m)


@dataclass(frozen=True)
class BodyParameters:
    """Khalil standard parameters of body j: about O_j, in frame j."""

    body: int
    mass_kg: float
    first_moment_kg_m: np.ndarray     # MS_j = (MX, MY, MZ)
    inertia_kg_m2: np.ndarray         # J_j (3, 3) about O_j
    source: str                       # 'design' or 'explicit'

    @property
    def com_m(self):
        if self.mass_kg == 0.0:
            return np.zeros(3)
        return self.first_moment_kg_m / self.mass_kg

    @property
    def inertia_com_kg_m2(self):
        """Inertia about the centre of mass (Huygens–Steiner back from O_j)."""
        if self.mass_kg == 0.0:
            return self.inertia_kg_m2.copy()
        c = self.com_m
        return self.inertia_kg_m2 - self.mass_kg * (c @ c * np.eye(3) - np.outer(c, c))

    def as_row(self):
        """(XX, XY, XZ, YY, YZ, ZZ, MX, MY, MZ, M) as in Khalil's tables."""
        J, ms = self.inertia_kg_m2, self.first_moment_kg_m
        return (J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], ms[0], ms[1], ms[2],
                self.mass_kg)


@dataclass(frozen=True)
class DriveParameters:
    joint: str
    gear_ratio: float
    rotor_inertia_kg_m2: float
    coulomb_friction_nm: float
    viscous_friction_nm_s_rad: float
    peak_torque_nm: float
    # None when the config gives none (no torque-rate bound); time_optimal.py uses it
    torque_rate_limit_nm_s: Optional[float] = None

    @property
    def reflected_inertia_kg_m2(self):
        """Rotor inertia seen at the joint: rotor inertia * ratio^2 (thesis Ia_j)."""
        return self.rotor_inertia_kg_m2 * self.gear_ratio ** 2


@dataclass(frozen=True)
class InertialModel:
    material: Material
    parts: Dict[int, Tuple[Part, ...]]          # derived parts per body (for the sizing)
    bodies: Dict[int, BodyParameters]           # what the dynamics uses
    drives: Dict[str, DriveParameters]          # motor joints, MOTOR_JOINTS order

    def drive_vector(self, attribute):
        """Array (4,) of one drive attribute in motor order."""
        return np.array([getattr(self.drives[j], attribute) for j in MOTOR_JOINTS])

    @property
    def reflected_inertia(self):
        return np.array([self.drives[j].reflected_inertia_kg_m2 for j in MOTOR_JOINTS])

    @property
    def total_mass_kg(self):
        return sum(b.mass_kg for b in self.bodies.values())


# ---------------------------------------------------------------------------- parsing helpers
def _vector3(value, lengths, path):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ConfigError(f'{path}: expected a list of 3 lengths, got {value!r}')
    return tuple(config_length(v, lengths, f'{path}[{i}]') for i, v in enumerate(value))


def _check_keys(raw, allowed, path):
    for key in raw:
        if key not in allowed:
            raise ConfigError(f'{path}.{key}: unknown key (expected one of '
                              f'{", ".join(allowed)})')


# ---------------------------------------------------------------------------- parts
def tube_inertia(shape, mass, outer, inner, length, axis):
    """Inertia about the centre of a thin-walled-or-thick tube of given mass, axes aligned."""
    if shape == 'square_tube':
        axial = mass * (outer ** 2 + inner ** 2) / 6.0
        transverse = mass * ((outer ** 2 + inner ** 2) / 12.0 + length ** 2 / 12.0)
    else:  # hollow cylinder, diameters
        axial = mass * (outer ** 2 + inner ** 2) / 8.0
        transverse = mass * ((outer ** 2 + inner ** 2) / 16.0 + length ** 2 / 12.0)
    diag = [transverse] * 3
    diag[AXES[axis]] = axial
    return np.diag(diag)


def _parse_part(raw, i, path, material, desc):
    path = f'{path}[{i}]'
    if not isinstance(raw, Mapping):
        raise ConfigError(f'{path}: expected a mapping, got {raw!r}')
    name = str(raw.get('name', f'part{i}'))
    shape = require(raw, 'shape', path)
    if shape not in SHAPES:
        raise ConfigError(f'{path}.shape: unknown shape {shape!r} (expected one of '
                          f'{", ".join(SHAPES)})')
    lengths = desc.lengths_m
    if shape == 'point_mass':
        _check_keys(raw, ('name', 'shape', 'mass_kg', 'position_m'), path)
        mass = config_number(require(raw, 'mass_kg', path), f'{path}.mass_kg', non_negative=True)
        pos = require(raw, 'position_m', path)
        if pos == 'tool':
            com = tuple(float(v) for v in desc.tool_xyz)
        else:
            com = _vector3(pos, lengths, f'{path}.position_m')
        return Part(name=name, shape=shape, mass_kg=mass, com_m=com,
                    inertia_com_kg_m2=tuple(map(tuple, np.zeros((3, 3)))))
    _check_keys(raw, ('name', 'shape', 'outer_m', 'inner_m', 'axis', 'from_m', 'to_m'), path)
    outer = config_number(require(raw, 'outer_m', path), f'{path}.outer_m', positive=True)
    inner = config_number(require(raw, 'inner_m', path), f'{path}.inner_m', non_negative=True)
    if inner >= outer:
        raise ConfigError(f'{path}.inner_m: must be < outer_m = {outer!r}, got {inner!r}')
    axis = require(raw, 'axis', path)
    if axis not in AXES:
        raise ConfigError(f'{path}.axis: expected x, y or z, got {axis!r}')
    start = config_length(require(raw, 'from_m', path), lengths, f'{path}.from_m')
    end = config_length(require(raw, 'to_m', path), lengths, f'{path}.to_m')
    length = abs(end - start)
    if length == 0.0:
        raise ConfigError(f'{path}.to_m: zero-length part (from_m = to_m = {end!r})')
    if shape == 'square_tube':
        area = outer ** 2 - inner ** 2
    else:
        area = 0.25 * math.pi * (outer ** 2 - inner ** 2)
    mass = material.density_kg_m3 * area * length
    com = [0.0, 0.0, 0.0]
    com[AXES[axis]] = 0.5 * (start + end)
    inertia = tube_inertia(shape, mass, outer, inner, length, axis)
    return Part(name=name, shape=shape, mass_kg=mass, com_m=tuple(com),
                inertia_com_kg_m2=tuple(map(tuple, inertia)), axis=axis, from_m=start,
                to_m=end, outer_m=outer, inner_m=inner)


def body_from_parts(body, parts):
    """Sum parts into standard parameters about O_j (parallel-axis theorem)."""
    mass = 0.0
    ms = np.zeros(3)
    J = np.zeros((3, 3))
    for p in parts:
        c = np.array(p.com_m)
        mass += p.mass_kg
        ms += p.mass_kg * c
        J += np.array(p.inertia_com_kg_m2) + p.mass_kg * (c @ c * np.eye(3) - np.outer(c, c))
    return BodyParameters(body=body, mass_kg=mass, first_moment_kg_m=ms, inertia_kg_m2=J,
                          source='design')


def _parse_explicit(raw, body, path):
    _check_keys(raw, ('mass_kg', 'first_moment_kg_m', 'inertia_kg_m2'), path)
    mass = config_number(require(raw, 'mass_kg', path), f'{path}.mass_kg', non_negative=True)
    ms_raw = require(raw, 'first_moment_kg_m', path)
    if not isinstance(ms_raw, (list, tuple)) or len(ms_raw) != 3:
        raise ConfigError(f'{path}.first_moment_kg_m: expected [MX, MY, MZ], got {ms_raw!r}')
    ms = np.array([config_number(v, f'{path}.first_moment_kg_m[{i}]')
                   for i, v in enumerate(ms_raw)])
    j_raw = require(raw, 'inertia_kg_m2', path)
    if not isinstance(j_raw, (list, tuple)) or len(j_raw) != 6:
        raise ConfigError(f'{path}.inertia_kg_m2: expected [XX, XY, XZ, YY, YZ, ZZ], '
                          f'got {j_raw!r}')
    xx, xy, xz, yy, yz, zz = (config_number(v, f'{path}.inertia_kg_m2[{i}]')
                              for i, v in enumerate(j_raw))
    J = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    bp = BodyParameters(body=body, mass_kg=mass, first_moment_kg_m=ms, inertia_kg_m2=J,
                        source='explicit')
    # physical consistency: inertia about the centre of mass positive semi-definite and
    # satisfying the triangle inequalities
    Jc = bp.inertia_com_kg_m2
    eig = np.linalg.eigvalsh(Jc)
    tol = 1e-12 * max(1.0, float(np.abs(Jc).max()))
    if eig[0] < -tol or 2.0 * eig.max() > eig.sum() + tol:
        raise ConfigError(f'{path}: not a physical rigid body (principal inertias about the '
                          f'centre of mass {eig.tolist()!r} must be >= 0 and satisfy the '
                          f'triangle inequality)')
    return bp


def _parse_drives(raw, path):
    check_motor_joint_keys(raw, path)
    fields = ('gear_ratio', 'rotor_inertia_kg_m2', 'coulomb_friction_nm',
              'viscous_friction_nm_s_rad', 'peak_torque_nm', 'torque_rate_limit_nm_s')
    drives = {}
    for joint in MOTOR_JOINTS:
        jpath = f'{path}.{joint}'
        d = require(raw, joint, path)
        _check_keys(d, fields, jpath)
        drives[joint] = DriveParameters(
            joint=joint,
            gear_ratio=config_number(require(d, 'gear_ratio', jpath), f'{jpath}.gear_ratio',
                                     positive=True),
            rotor_inertia_kg_m2=config_number(require(d, 'rotor_inertia_kg_m2', jpath),
                                              f'{jpath}.rotor_inertia_kg_m2', non_negative=True),
            coulomb_friction_nm=config_number(require(d, 'coulomb_friction_nm', jpath),
                                              f'{jpath}.coulomb_friction_nm', non_negative=True),
            viscous_friction_nm_s_rad=config_number(require(d, 'viscous_friction_nm_s_rad', jpath),
                                                    f'{jpath}.viscous_friction_nm_s_rad',
                                                    non_negative=True),
            peak_torque_nm=config_number(require(d, 'peak_torque_nm', jpath),
                                         f'{jpath}.peak_torque_nm', positive=True),
            torque_rate_limit_nm_s=None if d.get('torque_rate_limit_nm_s') is None else
            config_number(d['torque_rate_limit_nm_s'], f'{jpath}.torque_rate_limit_nm_s',
                          positive=True))
    return drives


def parse_design(desc: RobotDescription) -> InertialModel:
    """Validate ``desc.sections['design']`` and build the inertial model."""
    raw = desc.sections.get('design')
    if raw is None:
        raise ConfigError('design: missing section (material, bodies, drives)')
    if not isinstance(raw, Mapping):
        raise ConfigError(f'design: expected a mapping, got {raw!r}')
    _check_keys(raw, ('material', 'bodies', 'standard_parameters', 'drives'), 'design')
    m = require(raw, 'material', 'design')
    _check_keys(m, ('name', 'density_kg_m3', 'youngs_modulus_pa', 'yield_strength_pa'),
                'design.material')
    material = Material(
        name=str(m.get('name', '')),
        density_kg_m3=config_number(require(m, 'density_kg_m3', 'design.material'),
                                    'design.material.density_kg_m3', positive=True),
        youngs_modulus_pa=config_number(require(m, 'youngs_modulus_pa', 'design.material'),
                                        'design.material.youngs_modulus_pa', positive=True),
        yield_strength_pa=config_number(require(m, 'yield_strength_pa', 'design.material'),
                                        'design.material.yield_strength_pa', positive=True))

    raw_bodies = require(raw, 'bodies', 'design')
    if not isinstance(raw_bodies, Mapping):
        raise ConfigError(f'design.bodies: expected a mapping, got {raw_bodies!r}')
    names = {f'body{j}': j for j in BODIES}
    for key in raw_bodies:
        if key not in names:
            raise ConfigError(f'design.bodies.{key}: unknown body (expected one of '
                              f'{", ".join(names)})')
    parts = {}
    for key, j in names.items():
        b = raw_bodies.get(key) or {}
        path = f'design.bodies.{key}'
        _check_keys(b, ('parts',), path)
        raw_parts = b.get('parts', [])
        if not isinstance(raw_parts, list):
            raise ConfigError(f'{path}.parts: expected a list, got {raw_parts!r}')
        parts[j] = tuple(_parse_part(p, i, f'{path}.parts', material, desc)
                         for i, p in enumerate(raw_parts))
    bodies = {j: body_from_parts(j, parts[j]) for j in BODIES}

    explicit = raw.get('standard_parameters') or {}
    if not isinstance(explicit, Mapping):
        raise ConfigError(f'design.standard_parameters: expected a mapping, got {explicit!r}')
    for key, value in explicit.items():
        if key not in names:
            raise ConfigError(f'design.standard_parameters.{key}: unknown body (expected one '
                              f'of {", ".join(names)})')
        bodies[names[key]] = _parse_explicit(value, names[key],
                                             f'design.standard_parameters.{key}')

    drives = _parse_drives(require(raw, 'drives', 'design'), 'design.drives')
    return InertialModel(material=material, parts=parts, bodies=bodies, drives=drives)


def urdf_inertials(model: InertialModel):
    """
    Return the URDF inertial blocks of the cut tree (urdf.urdf_string's ``inertials`` hook).

    Link j = body j, mass, centre of mass (link frame) and inertia about the centre of mass
    (ixx, ixy, ixz, iyy, iyz, izz). Massless bodies get no block.
    """
    out = {}
    for j in BODIES:
        b = model.bodies[j]
        if b.mass_kg <= 0.0:
            continue
        Jc = b.inertia_com_kg_m2
        out[f'link{j}'] = {'mass': b.mass_kg, 'com': [float(x) for x in b.com_m],
                           'inertia': [float(Jc[0, 0]), float(Jc[0, 1]), float(Jc[0, 2]),
                                       float(Jc[1, 1]), float(Jc[1, 2]), float(Jc[2, 2])]}
    return out


# ---------------------------------------------------------------------------- report
def format_table(model: InertialModel) -> str:
    head = ('body', 'M kg', 'MX kg.m', 'MY kg.m', 'MZ kg.m', 'XX kg.m2', 'XY', 'XZ',
            'YY kg.m2', 'YZ', 'ZZ kg.m2', 'source')
    lines = ['Khalil standard parameters (about O_j, frame j)', ' '.join(f'{h:>10}' for h in head)]
    for j in BODIES:
        b = model.bodies[j]
        xx, xy, xz, yy, yz, zz, mx, my, mz, mass = b.as_row()
        vals = (mass, mx, my, mz, xx, xy, xz, yy, yz, zz)
        lines.append(f'{j:>10} ' + ' '.join(f'{v:10.5f}' for v in vals) + f' {b.source:>10}')
    lines.append(f'total mass {model.total_mass_kg:.4f} kg')
    lines.append('')
    lines.append('parts (mass kg, centre m in the body frame)')
    for j in BODIES:
        for p in model.parts[j]:
            c = ', '.join(f'{v:+.4f}' for v in p.com_m)
            lines.append(f'  body{j} {p.name:<16} {p.shape:<16} {p.mass_kg:8.4f}  ({c})')
    lines.append('')
    lines.append('drives (at the joint): ratio, rotor inertia, reflected Ia = rotor*ratio^2, '
                 'Coulomb, viscous, peak')
    for joint in MOTOR_JOINTS:
        d = model.drives[joint]
        lines.append(f'  {joint}: {d.gear_ratio:6.1f} {d.rotor_inertia_kg_m2:10.3e} kg.m2 '
                     f'Ia {d.reflected_inertia_kg_m2:8.5f} kg.m2  Fs {d.coulomb_friction_nm:.3f} '
                     f'N.m  Fv {d.viscous_friction_nm_s_rad:.3f} N.m.s/rad  peak '
                     f'{d.peak_torque_nm:.1f} N.m')
    return '\n'.join(lines)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    path = argv[0] if argv else default_config_path()
    try:
        model = parse_design(load_description(path))
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(f'# {path}')
    print(format_table(model))
    return 0


if __name__ == '__main__':
    sys.exit(main())
