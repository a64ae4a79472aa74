"""Message <-> array conversions, in one place (no computation beyond reshaping)."""

import math

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose, PoseStamped
import numpy as np
from parabot_model.description import ALL_JOINTS, MOTOR_JOINTS
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

BASE_FRAME = 'base_link'


def time_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_time(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def duration_to_ns(d) -> int:
    return int(d.sec) * 1_000_000_000 + int(d.nanosec)


def ns_to_duration(ns: int) -> Duration:
    return Duration(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def motor_vector_from_joint_state(msg: JointState, field='joint_state'):
    """
    Motor angles (joint1, joint2, joint5, joint4) from a JointState that names them.

    Returns (q, '') or (None, reason). Extra passive joints (joint3, joint6, joint7) are
    accepted and ignored; unknown names, missing motor joints, a length mismatch or a
    non-finite value give a reason naming the field and the value.
    """
    names = list(msg.name)
    positions = list(msg.position)
    if len(names) != len(positions):
        return None, (f'{field}: name has {len(names)} entries but position has '
                      f'{len(positions)}')
    index, reason = index_joint_names(names, f'{field}.name')
    if reason:
        return None, reason
    for i, (name, value) in enumerate(zip(names, positions)):
        if not math.isfinite(value):
            return None, f'{field}.position[{i}] ({name}): not finite ({value!r})'
    return np.array([float(positions[index[j]]) for j in MOTOR_JOINTS]), ''


def index_joint_names(names, field: str, require_motors: bool = True):
    """
    Check the joint names of a message and map each to its index, in one place.

    Returns ({name: index}, '') or (None, reason naming `field`[i] and the name): every name
    one of joint1..joint7, none twice and, with `require_motors`, every motor joint present.
    Used for JointState names, reference joint_names and SolveIK seeds alike.
    """
    seen = {}
    for i, name in enumerate(names):
        if name not in ALL_JOINTS:
            return None, f'{field}[{i}]: unknown joint {name!r} (expected joint1..joint7)'
        if name in seen:
            return None, f'{field}[{i}]: duplicate joint {name!r}'
        seen[name] = i
    missing = [j for j in MOTOR_JOINTS if j not in seen] if require_motors else []
    if missing:
        return None, f'{field}: missing motor joint(s) {", ".join(missing)}'
    return seen, ''


def joint_state_all(theta, stamp=None, velocity=None, effort=None) -> JointState:
    """
    Build a JointState of all seven joints from the tree angles.

    A JointState with all seven joints joint1..joint7 from the tree angles theta1..theta7.
    """
    msg = JointState()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.name = list(ALL_JOINTS)
    msg.position = [float(v) for v in theta]
    if velocity is not None:
        msg.velocity = [float(v) for v in velocity]
    if effort is not None:
        msg.effort = [float(v) for v in effort]
    return msg


def joint_state_motors(q, stamp=None, names=MOTOR_JOINTS) -> JointState:
    msg = JointState()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in q]
    return msg


def quaternion_from_matrix(T):
    """(x, y, z, w) of the rotation of a 4x4 (or 3x3) matrix, w >= 0 (Shepperd's method)."""
    R = np.asarray(T, dtype=float)[:3, :3].tolist()
    tr = R[0][0] + R[1][1] + R[2][2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (R[2][1] - R[1][2]) / s, (R[0][2] - R[2][0]) / s, \
            (R[1][0] - R[0][1]) / s
    elif R[0][0] > R[1][1] and R[0][0] > R[2][2]:
        s = 2.0 * math.sqrt(1.0 + R[0][0] - R[1][1] - R[2][2])
        w, x, y, z = (R[2][1] - R[1][2]) / s, 0.25 * s, (R[0][1] + R[1][0]) / s, \
            (R[0][2] + R[2][0]) / s
    elif R[1][1] > R[2][2]:
        s = 2.0 * math.sqrt(1.0 + R[1][1] - R[0][0] - R[2][2])
        w, x, y, z = (R[0][2] - R[2][0]) / s, (R[0][1] + R[1][0]) / s, 0.25 * s, \
            (R[1][2] + R[2][1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2][2] - R[0][0] - R[1][1])
        w, x, y, z = (R[1][0] - R[0][1]) / s, (R[0][2] + R[2][0]) / s, \
            (R[1][2] + R[2][1]) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    return float(x), float(y), float(z), float(w)


def matrix_to_pose(T) -> Pose:
    """Pose from a 4x4 homogeneous matrix (quaternion_from_matrix)."""
    x, y, z, w = quaternion_from_matrix(T)
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in np.asarray(T)[:3, 3])
    pose.orientation.w, pose.orientation.x = float(w), float(x)
    pose.orientation.y, pose.orientation.z = float(y), float(z)
    return pose


def pose_stamped(T, stamp=None, frame_id=BASE_FRAME) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.pose = matrix_to_pose(T)
    return msg


def validate_pose_stamped(msg: PoseStamped, field='pose_stamped', frame=BASE_FRAME,
                          check_orientation=True) -> str:
    """
    '' if the pose is usable, else the reason naming the field and the value.

    check_orientation=False (position-only requests) ignores the quaternion entirely, so an
    unset (all-zero) orientation is accepted.
    """
    if msg.header.frame_id == '':
        return f'{field}.header.frame_id: empty (expected {frame!r})'
    if msg.header.frame_id != frame:
        return (f'{field}.header.frame_id: {msg.header.frame_id!r} is not {frame!r} '
                f'(no TF lookup here: express the pose in {frame})')
    p, o = msg.pose.position, msg.pose.orientation
    values = [('position.x', p.x), ('position.y', p.y), ('position.z', p.z)]
    if check_orientation:
        values += [('orientation.x', o.x), ('orientation.y', o.y), ('orientation.z', o.z),
                   ('orientation.w', o.w)]
    for name, value in values:
        if not math.isfinite(value):
            return f'{field}.pose.{name}: not finite ({value!r})'
    if not check_orientation:
        return ''
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if abs(norm - 1.0) > 1e-6:
        return (f'{field}.pose.orientation: quaternion norm {norm:.9g} is not 1 '
                f'(tolerance 1e-6)')
    return ''


def pose_to_matrix(pose: Pose):
    """
    4x4 homogeneous matrix from a Pose.

    The quaternion is normalised (s = 2 / |q|^2), so a quaternion within validate_pose_stamped's
    1e-6 norm tolerance gives an exact rotation; validate first (a zero quaternion is not a
    rotation).
    """
    o = pose.orientation
    x, y, z, w = o.x, o.y, o.z, o.w
    s = 2.0 / (x * x + y * y + z * z + w * w)
    T = np.eye(4)
    T[:3, :3] = [
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]]
    T[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    return T


class MotorReferenceReader:
    """
    Reader of the motor vectors in a one-point JointTrajectory (the /parabot/reference stream).

    Motor vectors (joint1, joint2, joint5, joint4) from a one-point JointTrajectory that
    names the motor joints (the /parabot/reference stream).

    `read(msg)` returns (q, qd, qdd, '') or (None, None, None, reason naming the field and the
    value). Passive joint names are accepted and ignored; empty velocities or accelerations
    read as zeros (a position-only reference). The name -> index map is cached while the
    joint_names list stays the same (the stream's normal case), to keep the reader cheap.
    """

    def __init__(self, field='reference'):
        self.field = field
        # the message's names of the three vectors, for checks further on to name them
        self.vector_fields = tuple(f'{field}.points[0].{a}'
                                   for a in ('positions', 'velocities', 'accelerations'))
        self._names = None
        self._index = None

    def _index_of(self, names):
        seen, reason = index_joint_names(names, f'{self.field}.joint_names')
        if reason:
            return None, reason
        return np.array([seen[j] for j in MOTOR_JOINTS]), ''

    def read(self, msg):
        f = self.field
        names = msg.joint_names
        if names != self._names:
            index, reason = self._index_of(names)
            if reason:
                return None, None, None, reason
            self._names, self._index = list(names), index
        if len(msg.points) != 1:
            return None, None, None, (f'{f}.points: {len(msg.points)} points '
                                      f'(expected exactly one)')
        point = msg.points[0]
        n = len(names)
        out = []
        for attr in ('positions', 'velocities', 'accelerations'):
            values = getattr(point, attr)
            if len(values) == 0 and attr != 'positions':
                out.append(np.zeros(4))
                continue
            if len(values) != n:
                return None, None, None, (f'{f}.points[0].{attr}: {len(values)} values for '
                                          f'{n} joint_names')
            v = np.asarray(values, dtype=float)[self._index]
            if not np.isfinite(v).all():
                j = int(np.flatnonzero(~np.isfinite(v))[0])
                return None, None, None, (f'{f}.points[0].{attr}[{int(self._index[j])}] '
                                          f'({MOTOR_JOINTS[j]}): not finite ({float(v[j])!r})')
            out.append(v)
        return out[0], out[1], out[2], ''


def motor_positions_from_trajectory(msg: JointTrajectory, field='trajectory'):
    """
    Return the motor positions (K, 4) of every point of a JointTrajectory.

    The trajectory names the motor joints (the /parabot/planned_trajectory plan). Returns
    (Q, '') or (None, reason naming the field and the value), with the joint-name rules of
    index_joint_names.
    """
    index, reason = MotorReferenceReader(field)._index_of(msg.joint_names)
    if reason:
        return None, reason
    n = len(msg.joint_names)
    Q = np.empty((len(msg.points), 4))
    for k, point in enumerate(msg.points):
        if len(point.positions) != n:
            return None, (f'{field}.points[{k}].positions: {len(point.positions)} values for '
                          f'{n} joint_names')
        Q[k] = np.asarray(point.positions, dtype=float)[index]
    if not np.isfinite(Q).all():
        k, j = (int(v[0]) for v in np.nonzero(~np.isfinite(Q)))
        return None, (f'{field}.points[{k}].positions[{int(index[j])}] ({MOTOR_JOINTS[j]}): '
                      f'not finite ({float(Q[k, j])!r})')
    return Q, ''


def reference_msg(q, qd, qdd, stamp_ns: int, names=MOTOR_JOINTS) -> JointTrajectory:
    """
    Build the /parabot/reference sample: a JointTrajectory with one point.

    The /parabot/reference sample: a JointTrajectory with ONE point (positions, velocities,
    accelerations of the motor joints, time_from_start 0), header.stamp = the sample time.
    """
    msg = JointTrajectory()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.joint_names = list(names)
    point = JointTrajectoryPoint()
    point.positions = [float(v) for v in q]
    point.velocities = [float(v) for v in qd]
    point.accelerations = [float(v) for v in qdd]
    msg.points = [point]
    return msg


def joint_trajectory_msg(t_s, q, qd, qdd, effort=None, stamp_ns=None,
                         names=MOTOR_JOINTS) -> JointTrajectory:
    """
    Build the JointTrajectory of a whole planned trajectory.

    A whole planned trajectory: points at times t_s (K,) from header.stamp with q, qd, qdd
    (K, n) and optionally the feedforward effort (K, n), N.m (joint_trajectory_controller
    format).
    """
    msg = JointTrajectory()
    if stamp_ns is not None:
        msg.header.stamp = ns_to_time(stamp_ns)
    msg.joint_names = list(names)
    points = []
    for k, t in enumerate(np.asarray(t_s, dtype=float)):
        point = JointTrajectoryPoint()
        point.positions = q[k].tolist()
        point.velocities = qd[k].tolist()
        point.accelerations = qdd[k].tolist()
        if effort is not None:
            point.effort = effort[k].tolist()
        point.time_from_start = ns_to_duration(int(round(t * 1e9)))
        points.append(point)
    msg.points = points
    return msg
