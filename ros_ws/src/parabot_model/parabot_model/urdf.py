"""
URDF of the cut tree, generated from the robot description.

The parallelogram loop is cut at joint7 (URDF describes trees only): links base_link,
link1..link6, tool0; revolute joints joint1..joint6 (joint3, joint6 passive) and a fixed
tool0_joint. Link j carries MDH frame j, so a JointState holding theta1..theta6
(``Robot.joint_angles(q)[:6]``) drives it the way robot_state_publisher does.

MDH row -> URDF joint: ^{a}T_j = Rx(alpha) Tx(d) Rz(theta + offset) Tz(r)
= [Rx(alpha) Tx(d) Tz(r) Rz(offset)] Rz(theta) (Rz and Tz commute), so the joint origin is
xyz = (d, -r sin(alpha), r cos(alpha)), rotation Rx(alpha) Rz(offset), axis z.

Usage: ``python -m parabot_model.urdf config/parabot.yaml -o ros_ws/src/parabot_model/urdf/
parabot.urdf``. Inertial blocks are optional (``inertials``: link name -> dict with
``mass`` (kg), ``com`` (m, link frame) and ``inertia`` (ixx, ixy, ixz, iyy, iyz, izz) in
kg m^2 about the centre of mass, link axes).

With a ``design:`` section the links carry the design's tubes and motors as <visual> and
<collision> boxes/cylinders (scene.design_primitives: the same shapes viz_node draws, centred on
the link axis they lie along), the motor joints' <limit effort> is the drive's peak_torque_nm,
and a <ros2_control> block declares the motor joints for a ros2_control hardware interface:
an effort command interface (bounded by the peak torque) and position and velocity state
interfaces (config/ros2_control.yaml: the controllers).
"""

import argparse
import math
from pathlib import Path
import sys
from xml.sax.saxutils import quoteattr

import numpy as np

from .description import ALL_JOINTS, load_description, MOTOR_JOINTS, RobotDescription
from .geometry import rpy_from_matrix
from .inertia import parse_design, urdf_inertials
from .scene import design_primitives

TREE_JOINTS = ALL_JOINTS[:6]          # the tree cut at joint7: joint1..joint6
LINKS = ('base_link', 'link1', 'link2', 'link3', 'link4', 'link5', 'link6', 'tool0')
VISUAL_RADIUS_M = 0.02      # display only
# the <ros2_control> system: the mock hardware of ros2_control for a dry run; a real arm puts
# its own hardware interface plugin here (README "On a real arm")
ROS2_CONTROL_SYSTEM = 'parabot_system'
ROS2_CONTROL_PLUGIN = 'mock_components/GenericSystem'


def _num(v):
    """Shortest round-trip decimal of a float, with -0 and tiny rounding noise cleaned."""
    v = float(v)
    if abs(v) < 1e-15:
        v = 0.0
    return repr(v)


def _vec(values):
    return ' '.join(_num(v) for v in values)


def joint_origin(alpha, d, offset, r):
    """(xyz, rpy) of the URDF joint origin for one MDH row (see module doc)."""
    xyz = (d, -r * math.sin(alpha), r * math.cos(alpha))
    ca, sa = math.cos(alpha), math.sin(alpha)
    co, so = math.cos(offset), math.sin(offset)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    Rz = np.array([[co, -so, 0.0], [so, co, 0.0], [0.0, 0.0, 1.0]])
    return xyz, rpy_from_matrix(Rx @ Rz)


def _passive_limits(desc: RobotDescription):
    """
    Return the position and velocity bounds of the passive joints from the loop closure.

    theta6 = psi = theta2 - theta5, theta3 = pi/2 - psi.
    """
    pmin, pmax = desc.parallelogram_range
    v = desc.limits['joint2'].velocity + desc.limits['joint5'].velocity
    return {'joint6': (pmin, pmax, v), 'joint3': (0.5 * math.pi - pmax, 0.5 * math.pi - pmin, v)}


def _cylinder(start, end):
    """Visual and collision cylinder between two points of the link frame."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    mid = 0.5 * (start + end)
    z = axis / length
    # rotation taking z to the axis
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rpy = rpy_from_matrix(np.column_stack([x, y, z]))
    return ''.join(f'    <{tag}>\n'
                   f'      <origin xyz="{_vec(mid)}" rpy="{_vec(rpy)}"/>\n'
                   f'      <geometry><cylinder radius="{_num(VISUAL_RADIUS_M)}" '
                   f'length="{_num(length)}"/></geometry>\n'
                   f'    </{tag}>\n' for tag in ('visual', 'collision'))


def _geometry_blocks(prim):
    """<visual> and <collision> of one scene.Primitive (a box or a cylinder on its link)."""
    xyz = prim.T_frame_primitive[:3, 3]
    rpy = rpy_from_matrix(prim.T_frame_primitive[:3, :3])
    if prim.kind == 'box':
        shape = f'<box size="{_vec(prim.size_m)}"/>'
    else:
        shape = (f'<cylinder radius="{_num(0.5 * prim.size_m[0])}" '
                 f'length="{_num(prim.size_m[2])}"/>')
    return ''.join(f'    <{tag} name="{prim.name}">\n'
                   f'      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
                   f'      <geometry>{shape}</geometry>\n'
                   f'    </{tag}>\n' for tag in ('visual', 'collision'))


def _ros2_control(desc: RobotDescription, peak_torque):
    """Return the <ros2_control> block of the motor joints (effort command; position, velocity)."""
    out = [f'  <ros2_control name="{ROS2_CONTROL_SYSTEM}" type="system">\n'
           f'    <hardware>\n'
           f'      <plugin>{ROS2_CONTROL_PLUGIN}</plugin>\n'
           f'    </hardware>\n']
    for joint, home in zip(MOTOR_JOINTS, desc.home):
        peak = peak_torque[joint]
        out.append(f'    <joint name="{joint}">\n'
                   f'      <command_interface name="effort">\n'
                   f'        <param name="min">{_num(-peak)}</param>\n'
                   f'        <param name="max">{_num(peak)}</param>\n'
                   f'      </command_interface>\n'
                   f'      <state_interface name="position">\n'
                   f'        <param name="initial_value">{_num(home)}</param>\n'
                   f'      </state_interface>\n'
                   f'      <state_interface name="velocity"/>\n'
                   f'    </joint>\n')
    out.append('  </ros2_control>\n')
    return ''.join(out)


def _visuals(desc: RobotDescription):
    """Segments of each body in its own frame (the frames of config/parabot.yaml)."""
    d2 = desc.row('joint3').d
    d3 = desc.row('joint6').d
    d4 = desc.row('joint4').r
    return {
        'base_link': [((0.0, 0.0, -0.3), (0.0, 0.0, -0.02))],
        'link1': [((0.0, 0.0, -0.02), (0.0, 0.0, 0.02))],
        'link2': [((0.0, 0.0, 0.0), (d2, 0.0, 0.0))],          # upper arm along x2
        'link3': [((0.0, -d3, 0.0), (0.0, d4, 0.0))],          # rear span + forearm along y3
        'link4': [((0.0, 0.0, 0.0), (0.0, 0.0, 0.03))],        # flange along z4
        'link5': [((0.0, 0.0, 0.0), (d3, 0.0, 0.0))],          # crank along x5
        'link6': [((0.0, 0.0, 0.0), (d2, 0.0, 0.0))],          # coupler along x6
    }


def _inertial(spec, link):
    try:
        mass = float(spec['mass'])
        com = [float(v) for v in spec['com']]
        ixx, ixy, ixz, iyy, iyz, izz = (float(v) for v in spec['inertia'])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'inertials[{link!r}]: expected mass, com (3) and inertia '
                         f'(ixx, ixy, ixz, iyy, iyz, izz), got {spec!r} ({exc})') from None
    if len(com) != 3 or not mass > 0.0 or not all(map(math.isfinite, com)):
        raise ValueError(f'inertials[{link!r}]: mass must be > 0 and com finite (3), '
                         f'got mass {mass!r}, com {com!r}')
    return (f'    <inertial>\n'
            f'      <origin xyz="{_vec(com)}" rpy="0.0 0.0 0.0"/>\n'
            f'      <mass value="{_num(mass)}"/>\n'
            f'      <inertia ixx="{_num(ixx)}" ixy="{_num(ixy)}" ixz="{_num(ixz)}" '
            f'iyy="{_num(iyy)}" iyz="{_num(iyz)}" izz="{_num(izz)}"/>\n'
            f'    </inertial>\n')


def urdf_string(desc: RobotDescription, inertials=None, visuals=True, primitives=(),
                peak_torque=None) -> str:
    """
    Return the URDF document (str).

    `inertials`: optional link name -> inertial spec (module doc); links without an entry get no
    <inertial> block. `primitives`: scene.Primitive shapes, written as <visual> and
    <collision> of their links (links without one keep a thin display cylinder).
    `peak_torque`: {motor joint: N.m}, the effort limit of the motor joints and the
    <ros2_control> block (None: effort="0.0", no block).
    """
    inertials = dict(inertials or {})
    unknown = sorted(set(inertials) - set(LINKS))
    if unknown:
        raise ValueError(f'inertials: unknown link names {unknown!r} (links: {LINKS!r})')
    vis = _visuals(desc) if visuals else {}
    passive = _passive_limits(desc)
    out = ['<?xml version="1.0"?>\n',
           f'<!-- Generated from {Path(desc.source).name or "the robot description"} by '
           f'`python -m parabot_model.urdf`; do not edit by hand.\n'
           f'     The parallelogram loop is cut at joint7 (closure theta3 = pi/2 - theta2 + '
           f'theta5,\n     theta6 = theta2 - theta5): publish all of joint1..joint6. -->\n',
           f'<robot name={quoteattr(desc.name)}>\n']
    shapes = {}
    for prim in primitives:
        shapes[prim.frame] = shapes.get(prim.frame, '') + _geometry_blocks(prim)
    for link in LINKS:
        body = shapes.get(link) or ''.join(_cylinder(a, b) for a, b in vis.get(link, ()))
        if link in inertials:
            body += _inertial(inertials[link], link)
        if body:
            out.append(f'  <link name="{link}">\n{body}  </link>\n')
        else:
            out.append(f'  <link name="{link}"/>\n')
    for joint in TREE_JOINTS:
        row = desc.row(joint)
        parent = 'base_link' if row.antecedent == 0 else f'link{row.antecedent}'
        xyz, rpy = joint_origin(row.alpha, row.d, row.theta_offset, row.r)
        effort = 0.0
        if joint in MOTOR_JOINTS:
            lim = desc.limits[joint]
            lower, upper, vel = lim.lower, lim.upper, lim.velocity
            kind = 'motor'
            if peak_torque is not None:
                effort = peak_torque[joint]
                kind = "motor: effort = the drive's peak torque"
        else:
            lower, upper, vel = passive[joint]
            kind = 'passive, from the loop closure'
        out.append(f'  <joint name="{joint}" type="revolute">  <!-- {kind} -->\n'
                   f'    <parent link="{parent}"/>\n'
                   f'    <child link="link{row.index}"/>\n'
                   f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
                   f'    <axis xyz="0.0 0.0 1.0"/>\n'
                   f'    <limit lower="{_num(lower)}" upper="{_num(upper)}" '
                   f'effort="{_num(effort)}" velocity="{_num(vel)}"/>\n'
                   f'  </joint>\n')
    out.append(f'  <joint name="tool0_joint" type="fixed">\n'
               f'    <parent link="link4"/>\n'
               f'    <child link="tool0"/>\n'
               f'    <origin xyz="{_vec(desc.tool_xyz)}" rpy="{_vec(desc.tool_rpy)}"/>\n'
               f'  </joint>\n')
    if peak_torque is not None:
        out.append(_ros2_control(desc, peak_torque))
    out.append('</robot>\n')
    return ''.join(out)


def urdf_from_description(desc: RobotDescription) -> str:
    """
    Return the URDF the command writes.

    With the inertial blocks of the dynamic model, the design's shapes, the drives' effort
    limits and the <ros2_control> block when the description has a `design:` section
    (parabot_model.inertia), without them otherwise.
    """
    if 'design' not in desc.sections:
        return urdf_string(desc)
    model = parse_design(desc)
    peak = {joint: model.drives[joint].peak_torque_nm for joint in MOTOR_JOINTS}
    return urdf_string(desc, inertials=urdf_inertials(model),
                       primitives=design_primitives(desc, model), peak_torque=peak)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog='python -m parabot_model.urdf',
        description='Write the URDF of the cut tree (base_link, link1..link6, tool0).')
    parser.add_argument('config', help='robot description, e.g. config/parabot.yaml')
    parser.add_argument('-o', '--output', help='output file (default: stdout)')
    args = parser.parse_args(argv)
    desc = load_description(args.config)
    # the header names the config file only (not a machine-specific path)
    text = urdf_from_description(desc)
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
        print(f'wrote {args.output}', file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
