"""
The arm as something to draw: named frames of every body and the design's shapes on them.

Owns the names of the displayed frames (those of the URDF: base_link, link1..link6, tool0,
plus the cut joint7 on both of its bodies), their parents in the tree, and the primitives of
the design section (tubes with their sections and lengths, motors as boxes) in those frames.
The poses come from the geometric model (Geometry.frames: the loop closure solved), never
from kinematics of its own. Used by the Foxglove view (viz_node) and the renderer (render).
"""

from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np

from .geometry import mdh_matrix

BASE_FRAME = 'base_link'
TOOL_FRAME = 'tool0'
# the cut joint7 seen from its two bodies: through the crank chain 1-5-6 (frame 7 of the MDH
# tree) and fixed on the forearm by the constant 3T7 (frame '7c' of Geometry.frames)
CUT_FRAME_COUPLER = 'joint7_link6'
CUT_FRAME_FOREARM = 'joint7_link3'
# Display only: the motors are drawn as boxes of a PITTMAN GM9236 (52 mm square frame,
# about 0.1 m long with its gearbox, thesis §1.4.2), long side along the axis of the joint
# they drive.
MOTOR_BOX_M = (0.052, 0.052, 0.1)
# a point mass is a motor when its name ends with this (design.bodies.*.parts[*].name):
# 'motor_<joint>' drives <joint>; another '*motor' drives the motorized joint whose
# antecedent is its body (the wrist motor on body 3 drives joint4)
MOTOR_PART_SUFFIX = 'motor'
MOTOR_PART_PREFIX = 'motor_'
AXES = {'x': 0, 'y': 1, 'z': 2}


@dataclass(frozen=True)
class DisplayFrame:
    """One displayed frame: its name, its parent's name and its key in Geometry.frames."""

    name: str
    parent: str
    key: object


@dataclass(frozen=True)
class Primitive:
    """
    A shape fixed on a frame.

    kind 'cylinder' (size = diameter, diameter, length along z) or 'box' (size = x, y, z
    extents); pose T_frame_primitive (centre, z = the long axis).
    """

    name: str
    frame: str
    kind: str
    size_m: Tuple[float, float, float]
    T_frame_primitive: np.ndarray

    def axis_ends(self, T_base_frame):
        """Return the two end points (2, 3) of the long axis in the base frame."""
        T = np.asarray(T_base_frame) @ self.T_frame_primitive
        half = 0.5 * self.size_m[2] * T[:3, 2]
        return np.stack([T[:3, 3] - half, T[:3, 3] + half])


def display_frames(desc):
    """Return the displayed frames in tree order (each parent before its children)."""
    out = [DisplayFrame(BASE_FRAME, '', 0)]
    names = {0: BASE_FRAME}
    for row in desc.mdh:
        if row.index == 7:
            break
        names[row.index] = f'link{row.index}'
    for row in sorted(desc.mdh, key=lambda r: (_depth(desc, r.index), r.index)):
        if row.index in names and row.index != 0:
            out.append(DisplayFrame(names[row.index], names[row.antecedent], row.index))
    cut = next(r for r in desc.mdh if r.index == 7)
    out.append(DisplayFrame(CUT_FRAME_COUPLER, names[cut.antecedent], 7))
    out.append(DisplayFrame(CUT_FRAME_FOREARM, 'link3', '7c'))
    out.append(DisplayFrame(TOOL_FRAME, 'link4', 'tool'))
    return tuple(out)


def _depth(desc, index):
    depth = 0
    rows = {r.index: r for r in desc.mdh}
    while index != 0:
        index = rows[index].antecedent
        depth += 1
    return depth


def _along_axis(axis, start, end):
    """T_frame_primitive of a shape centred between start and end on a body axis, its z on it."""
    T = np.eye(4)
    k = AXES[axis]
    # a rotation taking z to the body axis (a cyclic permutation of the axes keeps det = +1)
    perm = {0: (1, 2, 0), 1: (2, 0, 1), 2: (0, 1, 2)}[k]
    R = np.zeros((3, 3))
    for col, row in enumerate(perm):
        R[row, col] = 1.0
    T[:3, :3] = R
    T[k, 3] = 0.5 * (start + end)
    return T


def _driven_joint(desc, body, name):
    """Return the MDH row of the joint a motor part drives (None: the part is not a motor)."""
    rows = {r.joint: r for r in desc.mdh}
    if name.startswith(MOTOR_PART_PREFIX) and name[len(MOTOR_PART_PREFIX):] in rows:
        return rows[name[len(MOTOR_PART_PREFIX):]]
    if not name.endswith(MOTOR_PART_SUFFIX):
        return None
    children = [r for r in desc.mdh if r.antecedent == body and r.motorized]
    return children[0] if len(children) == 1 else None


def design_primitives(desc, inertial_model):
    """
    Return the tubes and the motors of design.bodies, as primitives on their bodies' frames.

    Square tubes are boxes of their outer section, round tubes cylinders of their outer
    diameter, each as long as in the design; motors are boxes of MOTOR_BOX_M at the motor's
    point mass, long side on the axis of the joint they drive.
    """
    frame_of = {0: BASE_FRAME}
    frame_of.update({r.index: f'link{r.index}' for r in desc.mdh if r.index < 7})
    out = []
    for body, parts in sorted(inertial_model.parts.items()):
        frame = frame_of.get(body)
        if frame is None:
            continue
        for p in parts:
            if p.shape == 'point_mass':
                row = _driven_joint(desc, body, p.name)
                if row is None:
                    continue
                T = np.eye(4)
                T[:3, :3] = mdh_matrix(row.alpha, row.d, row.theta_offset, row.r)[:3, :3]
                T[:3, 3] = p.com_m
                out.append(Primitive(p.name, frame, 'box', MOTOR_BOX_M, T))
                continue
            kind = 'box' if p.shape == 'square_tube' else 'cylinder'
            size = (p.outer_m, p.outer_m, p.length_m)
            out.append(Primitive(p.name, frame, kind, size,
                                 _along_axis(p.axis, p.from_m, p.to_m)))
    return tuple(out)


class Scene:
    """The fixed drawable model of a robot: frames and primitives (built once)."""

    def __init__(self, robot):
        self.robot = robot
        self.frames = display_frames(robot.description)
        self.primitives = design_primitives(robot.description, robot.inertial_model)
        self.names = tuple(f.name for f in self.frames)
        self._parent_index = np.array([self.names.index(f.parent) for f in self.frames[1:]])

    def poses(self, q) -> Dict[str, np.ndarray]:
        """Pose in base_link of every displayed frame, {name: (4, 4)}, for motor angles q."""
        f = self.robot.frames(np.asarray(q, dtype=float))
        return {d.name: np.asarray(f[d.key]) for d in self.frames}

    def transforms(self, q):
        """
        Return the transforms parent -> child of every frame but base_link, in tree order.

        [(parent, child, T_parent_child (4, 4))]: what a FrameTransforms message carries
        (composing them down the tree gives the poses).
        """
        f = self.robot.frames(np.asarray(q, dtype=float))
        P = np.stack([f[d.key] for d in self.frames])
        parent, child = P[self._parent_index], P[1:]
        Rt = np.swapaxes(parent[:, :3, :3], 1, 2)
        local = np.zeros_like(child)
        local[:, :3, :3] = Rt @ child[:, :3, :3]
        local[:, :3, 3] = np.einsum('kij,kj->ki', Rt, child[:, :3, 3] - parent[:, :3, 3])
        local[:, 3, 3] = 1.0
        return [(d.parent, d.name, local[k]) for k, d in enumerate(self.frames[1:])]
