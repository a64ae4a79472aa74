"""
The sizing's inputs.

``sizing:`` of config/parabot.yaml (its own choices) and the arm as ``design:`` describes it
(material, tubes, point masses, drives; read through inertia.py, not duplicated). Errors
name the key and the value (ConfigError).
"""

from dataclasses import dataclass
from typing import Dict, Mapping, Tuple

from .loads import ArmDesign, BODIES
from .sections import make_section
from ..description import config_number, ConfigError, require, RobotDescription
from ..inertia import Material, parse_design

TUBE_SHAPES = {'square_tube': 'square', 'hollow_cylinder': 'round'}
BODY_INDEX = {'body2': 2, 'body3': 3, 'body5': 5, 'body6': 6}


@dataclass(frozen=True)
class MotorRating:
    name: str
    peak_torque_nm: Dict[str, float]        # per motor joint, from design.drives
    gear_ratio: Dict[str, float]
    continuous_torque_nm: float             # at the output (ASSUMED, see source)
    motor_continuous_torque_nm: float
    gear_efficiency: float
    source: str


@dataclass(frozen=True)
class TubeCatalogue:
    kind: str
    outer_m: Tuple[float, ...]
    wall_m: Tuple[float, ...]

    def sizes(self):
        """All (outer, wall) pairs that make a tube (wall < outer / 2), lightest first."""
        out = [(o, w) for o in self.outer_m for w in self.wall_m if 2.0 * w < o]
        return sorted(out, key=lambda ow: (ow[0] ** 2 - (ow[0] - 2 * ow[1]) ** 2, ow))


@dataclass(frozen=True)
class SizingConfig:
    safety_factor: float
    include_wrist_motor: bool
    pose_grid: int
    k_factors: Dict[str, float]
    deflection_limit_m: float
    motor: MotorRating
    samples_per_move: int
    tubes: Dict[str, TubeCatalogue]
    length_grid: Dict[str, Tuple[float, float, float]]
    min_reach_m: float
    max_evaluations: int
    materials: Tuple[Material, ...] = ()      # sizing.materials, design.material first
    material_sources: Tuple[str, ...] = ()


def _int(value, path, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f'{path}: expected an integer >= {minimum}, got {value!r}')
    return value


def _list(value, path):
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f'{path}: expected a non-empty list of numbers, got {value!r}')
    return tuple(config_number(v, f'{path}[{i}]', positive=True) for i, v in enumerate(value))


def parse_sizing(desc: RobotDescription) -> SizingConfig:
    raw = desc.sections.get('sizing')
    if raw is None:
        raise ConfigError('sizing: missing section')
    p = 'sizing'
    fs = config_number(require(raw, 'safety_factor', p), f'{p}.safety_factor', positive=True)
    lc = require(raw, 'load_case', p)
    wrist = require(lc, 'include_wrist_motor', f'{p}.load_case')
    if not isinstance(wrist, bool):
        raise ConfigError(f'{p}.load_case.include_wrist_motor: expected true or false, '
                          f'got {wrist!r}')
    grid = _int(require(lc, 'pose_grid', f'{p}.load_case'), f'{p}.load_case.pose_grid', 2)
    raw_k = require(raw, 'buckling_k_factor', p)
    if not isinstance(raw_k, Mapping):
        raise ConfigError(f'{p}.buckling_k_factor: expected a mapping, got {raw_k!r}')
    k = {}
    for body, value in raw_k.items():
        if body not in BODIES:
            raise ConfigError(f'{p}.buckling_k_factor.{body}: unknown body (expected one of '
                              f'{", ".join(BODIES)})')
        k[body] = config_number(value, f'{p}.buckling_k_factor.{body}', positive=True)
    defl = config_number(require(raw, 'deflection_limit_m', p), f'{p}.deflection_limit_m',
                         positive=True)

    m = require(raw, 'motor', p)
    model = parse_design(desc)
    mct = config_number(require(m, 'motor_continuous_torque_nm', f'{p}.motor'),
                        f'{p}.motor.motor_continuous_torque_nm', positive=True)
    eff = config_number(require(m, 'gear_efficiency', f'{p}.motor'),
                        f'{p}.motor.gear_efficiency', positive=True)
    if eff > 1.0:
        raise ConfigError(f'{p}.motor.gear_efficiency: must be <= 1, got {eff!r}')
    ratios = {j: d.gear_ratio for j, d in model.drives.items()}
    ratio = ratios['joint2']
    motor = MotorRating(
        name=str(require(m, 'name', f'{p}.motor')),
        peak_torque_nm={j: d.peak_torque_nm for j, d in model.drives.items()},
        gear_ratio=ratios, continuous_torque_nm=mct * ratio * eff,
        motor_continuous_torque_nm=mct, gear_efficiency=eff,
        source=str(require(m, 'source', f'{p}.motor')))
    tr = require(raw, 'trajectories', p)
    samples = _int(require(tr, 'samples_per_move', f'{p}.trajectories'),
                   f'{p}.trajectories.samples_per_move', 5)

    opt = require(raw, 'optimisation', p)
    po = f'{p}.optimisation'
    raw_tubes = require(opt, 'tubes', po)
    tubes = {}
    for body in BODIES:
        t = require(raw_tubes, body, f'{po}.tubes')
        kind = require(t, 'kind', f'{po}.tubes.{body}')
        if kind not in ('round', 'square'):
            raise ConfigError(f'{po}.tubes.{body}.kind: expected round or square, '
                              f'got {kind!r}')
        tubes[body] = TubeCatalogue(kind, _list(require(t, 'outer_m', f'{po}.tubes.{body}'),
                                                f'{po}.tubes.{body}.outer_m'),
                                    _list(require(t, 'wall_m', f'{po}.tubes.{body}'),
                                          f'{po}.tubes.{body}.wall_m'))
        if not tubes[body].sizes():
            raise ConfigError(f'{po}.tubes.{body}: no outer/wall pair makes a tube')
    raw_len = require(opt, 'lengths_m', po)
    lengths = {}
    for name in ('d2', 'd3', 'd4'):
        v = _list(require(raw_len, name, f'{po}.lengths_m'), f'{po}.lengths_m.{name}')
        if len(v) != 3 or not v[0] <= v[1]:
            raise ConfigError(f'{po}.lengths_m.{name}: expected [min, max, step] with '
                              f'min <= max, got {list(v)!r}')
        lengths[name] = v
    materials, sources = _materials(raw, model.material)
    return SizingConfig(
        materials=materials, material_sources=sources,
        safety_factor=fs, include_wrist_motor=wrist, pose_grid=grid, k_factors=k,
        deflection_limit_m=defl, motor=motor, samples_per_move=samples, tubes=tubes,
        length_grid=lengths,
        min_reach_m=config_number(require(opt, 'min_reach_m', po), f'{po}.min_reach_m',
                                  positive=True),
        max_evaluations=_int(require(opt, 'max_evaluations', po), f'{po}.max_evaluations', 1))


def _materials(raw, configured: Material):
    """Return (Materials, sources) of sizing.materials; the first must be design.material."""
    p = 'sizing.materials'
    items = raw.get('materials')
    if items is None:
        return (configured,), ('design.material',)
    if not isinstance(items, (list, tuple)) or not items:
        raise ConfigError(f'{p}: expected a non-empty list of materials, got {items!r}')
    out, sources = [], []
    for i, m in enumerate(items):
        q = f'{p}[{i}]'
        if not isinstance(m, Mapping):
            raise ConfigError(f'{q}: expected a mapping, got {m!r}')
        out.append(Material(
            name=str(require(m, 'name', q)),
            density_kg_m3=config_number(require(m, 'density_kg_m3', q), f'{q}.density_kg_m3',
                                        positive=True),
            youngs_modulus_pa=config_number(require(m, 'youngs_modulus_pa', q),
                                            f'{q}.youngs_modulus_pa', positive=True),
            yield_strength_pa=config_number(require(m, 'yield_strength_pa', q),
                                            f'{q}.yield_strength_pa', positive=True)))
        sources.append(str(require(m, 'source', q)))
    first = out[0]
    if (first.density_kg_m3, first.youngs_modulus_pa, first.yield_strength_pa) != \
            (configured.density_kg_m3, configured.youngs_modulus_pa,
             configured.yield_strength_pa):
        raise ConfigError(f'{p}[0]: must be design.material ({configured.name}: '
                          f'{configured.density_kg_m3!r} kg/m^3, {configured.youngs_modulus_pa!r}'
                          f' Pa, {configured.yield_strength_pa!r} Pa), got {first!r}')
    return tuple(out), tuple(sources)


def gravity_m_s2(desc: RobotDescription) -> float:
    """
    Return the magnitude of the robot's gravity (``gravity:``) acting in the arm plane's -w.

    The sizing's arm plane is vertical, so the configured gravity must point along -z0
    (ConfigError naming the key and the value otherwise).
    """
    gx, gy, gz = desc.gravity
    if gx != 0.0 or gy != 0.0 or not gz < 0.0:
        raise ConfigError(f'gravity: the sizing needs gravity along -z (the arm plane is '
                          f'vertical), got {list(desc.gravity)!r}')
    return -gz


def arm_design(desc: RobotDescription) -> Tuple[ArmDesign, float]:
    """
    Return the sizing's view of ``design:``: (ArmDesign, payload_kg).

    Each sized body must hold exactly one tube; point masses of body 3 must sit at the wrist (y3 =
    d4).
    """
    model = parse_design(desc)
    d4 = desc.lengths_m['d4']
    sections = {}
    for body, j in BODY_INDEX.items():
        tubes = [pt for pt in model.parts[j] if pt.shape in TUBE_SHAPES]
        if len(tubes) != 1:
            raise ConfigError(f'design.bodies.{body}.parts: the sizing needs exactly one tube '
                              f'(square_tube or hollow_cylinder), found {len(tubes)}')
        t = tubes[0]
        sections[body] = make_section(TUBE_SHAPES[t.shape], t.outer_m, t.inner_m)
    wrist = 0.0
    for pt in model.parts[3]:
        if pt.shape == 'point_mass':
            if abs(pt.com_m[1] - d4) > 1e-9 or abs(pt.com_m[0]) > 1e-9 \
                    or abs(pt.com_m[2]) > 1e-9:
                raise ConfigError(f'design.bodies.body3.parts.{pt.name}.position_m: the sizing '
                                  f'supports point masses at the wrist [0, d4, 0] only, got '
                                  f'{list(pt.com_m)!r}')
            wrist += pt.mass_kg
    payload = sum(pt.mass_kg for pt in model.parts[4] if pt.shape == 'point_mass')
    design = ArmDesign(
        d2_m=desc.lengths_m['d2'], d3_m=desc.lengths_m['d3'], d4_m=d4, sections=sections,
        material=model.material,
        wrist_mass_kg=wrist, tool_z_m=float(desc.tool_xyz[2]))
    return design, payload


def candidate_config(raw: dict, design: ArmDesign) -> dict:
    """
    Return a copy of the raw YAML document with the lengths, tubes and material of `design`.

    Used to build the candidate's robot and dynamics in the optimiser.
    """
    import copy
    out = copy.deepcopy(raw)
    out['lengths_m'].update({'d2': design.d2_m, 'd3': design.d3_m, 'd4': design.d4_m})
    m = design.material
    out['design']['material'] = {'name': m.name, 'density_kg_m3': float(m.density_kg_m3),
                                 'youngs_modulus_pa': float(m.youngs_modulus_pa),
                                 'yield_strength_pa': float(m.yield_strength_pa)}
    for body in BODIES:
        sec = design.sections[body]
        for part in out['design']['bodies'][body]['parts']:
            if part.get('shape') in TUBE_SHAPES:
                if TUBE_SHAPES[part['shape']] != sec.kind:
                    part['shape'] = 'square_tube' if sec.kind == 'square' else 'hollow_cylinder'
                part['outer_m'] = float(sec.outer_m)
                part['inner_m'] = float(sec.inner_m)
    return out
