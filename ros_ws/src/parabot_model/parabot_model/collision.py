"""
Collision geometry of the arm, self-collision, distances to a planning scene, path checks.

The robot is a set of capsules (a segment and a radius), one per shape of ``design.bodies``
(scene.design_primitives: the upper arm, forearm, crank and coupler tubes, the three motor
boxes) plus the payload as a sphere (a capsule of zero length) of configurable radius at the
payload's point mass. Each capsule contains its shape: a square tube or a motor box of
section a x b and length L is the capsule of radius hypot(a, b) / 2 on the same axis and
length L (conservative: at most (sqrt(2) - 1) a / 2 and one radius at the ends too much).

Placement: the closed-loop kinematics (geometry.Geometry.frames, all seven joints) is affine
in a small set of features of the motor angles, for any point fixed on a body:
``p_frame1 = W f(q2, q5, q4)`` with f = (1, c2, s2, c5, s5, c4, s4, c5 c4, c5 s4, s5 c4, s5 s4)
and ``p_base = Rz(q1) p_frame1``. W is fitted once on random configurations and checked on
others to 1e-10 m (ValueError otherwise): a capsule's end points cost one small product per
configuration, batch or not. The same W bounds how fast a point moves:
``|dp/dq_j| <= sum_k |W[:, k]|`` over the features k that depend on q_j (|df_k/dq_j| <= 1),
and for q1 the distance from the z axis, ``<= sum_k |W[:2, k]|``. These Lipschitz bounds make
the continuous path check rigorous (below).

Distances (own vectorised numpy, measured against coal in benchmarks/bench_collision.py):
capsule-capsule = segment-segment distance minus the radii (closest points of two clamped
segments); capsule-box = segment-box distance minus the radius, exact: in the box frame the
squared distance of p(t) = p0 + t d to the box is a convex piecewise quadratic of t whose
pieces end where a coordinate crosses a face plane; each piece's minimum is closed-form.
Scene spheres are capsules of zero length; scene cylinders are checked as the capsule that
contains them (same axis, same radius, same length: conservative by at most one radius past
each end face). A negative distance is an overlap (for capsule-capsule pairs, the
penetration depth; for capsule-box pairs it is -radius once the axis enters the box).

Broad phase: each capsule and each object has a bounding sphere; a pair whose spheres are
farther apart than the query's horizon is not computed exactly (its sphere gap is a lower
bound of its distance).

Self-collision: the pairs of robot capsules that can touch, found by sampling the joint-limit
box (:func:`self_collision_matrix`, kept within the parallelogram range): a pair in
collision in none of the samples or in all of them is disabled, as MoveIt's setup assistant
does; the result and the sample count are written to config/collision.yaml
(``python -m parabot_model.collision --write``) and read by :func:`load_collision_model`.

Continuous check of a joint-space path (:meth:`CollisionModel.check_joint_path`): the path is
taken piecewise linear between its samples and advanced conservatively: at a configuration
with clearance c (smallest distance minus the margin, scene pairs) and c_self (self pairs),
every point of the robot moves at most sum_j L_j |dq_j| for a joint step dq, so a step with
sum_j L_j |dq_j| <= min(c, c_self / 2) cannot reach a contact. Where the clearance drops below
:data:`CONTACT_TOL_M` the configuration counts as colliding. No fixed step.
"""

from dataclasses import dataclass
import math
from pathlib import Path
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from numba import njit
import numpy as np

from .description import config_number, ConfigError, load_yaml, MOTOR_JOINTS
from .limits import within_limits
from .scene import BASE_FRAME, design_primitives

COLLISION_CONFIG_NAME = 'collision.yaml'   # beside the robot description
DEFAULT_PAYLOAD_RADIUS_M = 0.04
DEFAULT_MARGIN_M = 0.0
DEFAULT_SELF_SAMPLES = 20000
CONTACT_TOL_M = 1e-4      # a clearance below this is a contact (continuous check)
MAX_ADVANCE_STEPS = 200000  # bound of the conservative advancement of one path
FIT_TOL_M = 1e-10         # the feature map must reproduce Geometry.frames to this
FEATURES = ('1', 'c2', 's2', 'c5', 's5', 'c4', 's4', 'c5c4', 'c5s4', 's5c4', 's5s4')
# features that depend on each motor joint (index in MOTOR_JOINTS order: q1, q2, q5, q4)
_DEPENDS = {1: (1, 2), 2: (3, 4, 7, 8, 9, 10), 3: (5, 6, 7, 8, 9, 10)}
_EPS = 1e-300


# ----------------------------------------------------------------------------- distances
# Scalar kernels compiled by numba (cache=True: compiled once per machine, then loaded); the
# batch loops call them per pair. Measured in benchmarks/bench_collision.py against coal and
# python-fcl: one Python call per configuration, no per-pair Python.
@njit(cache=True, inline='always')
def _clamp01(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit(cache=True)
def _seg_seg(p1x, p1y, p1z, q1x, q1y, q1z, p2x, p2y, p2z, q2x, q2y, q2z):
    """Distance between segments [p1, q1] and [p2, q2] (closest points, clamped)."""
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    b = d1x * d2x + d1y * d2y + d1z * d2z
    c = d1x * rx + d1y * ry + d1z * rz
    f = d2x * rx + d2y * ry + d2z * rz
    s = 0.0
    t = 0.0
    if a <= 1e-30 and e <= 1e-30:
        s = 0.0
        t = 0.0
    elif a <= 1e-30:
        s = 0.0
        t = _clamp01(f / e)
    elif e <= 1e-30:
        t = 0.0
        s = _clamp01(-c / a)
    else:
        denom = a * e - b * b
        # the lines' closest point on the first, clamped (parallel: any, take 0)
        s = _clamp01((b * f - c * e) / denom) if denom > 1e-14 * a * e else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            t = 0.0
            s = _clamp01(-c / a)
        elif t > 1.0:
            t = 1.0
            s = _clamp01((b - c) / a)
    dx = p1x + s * d1x - p2x - t * d2x
    dy = p1y + s * d1y - p2y - t * d2y
    dz = p1z + s * d1z - p2z - t * d2z
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _seg_box(px, py, pz, qx, qy, qz, Cb, Rb, Hb, m, br):
    """
    Distance from segment [p, q] to the solid box m (centre Cb[m], axes Rb[m], half Hb[m]).

    In the box frame the squared distance of p0 + t d is a convex piecewise quadratic of t
    whose pieces end where a coordinate crosses a face plane (+-h); each piece's quadratic,
    from the faces active on it, is minimised in closed form and clamped to the piece.
    br: a work array of 8.
    """
    ux, uy, uz = px - Cb[m, 0], py - Cb[m, 1], pz - Cb[m, 2]
    vx, vy, vz = qx - px, qy - py, qz - pz
    p0 = (Rb[m, 0, 0] * ux + Rb[m, 1, 0] * uy + Rb[m, 2, 0] * uz,
          Rb[m, 0, 1] * ux + Rb[m, 1, 1] * uy + Rb[m, 2, 1] * uz,
          Rb[m, 0, 2] * ux + Rb[m, 1, 2] * uy + Rb[m, 2, 2] * uz)
    d = (Rb[m, 0, 0] * vx + Rb[m, 1, 0] * vy + Rb[m, 2, 0] * vz,
         Rb[m, 0, 1] * vx + Rb[m, 1, 1] * vy + Rb[m, 2, 1] * vz,
         Rb[m, 0, 2] * vx + Rb[m, 1, 2] * vy + Rb[m, 2, 2] * vz)
    h = (Hb[m, 0], Hb[m, 1], Hb[m, 2])
    br[0] = 0.0
    n = 1
    for i in range(3):
        if d[i] != 0.0:
            br[n] = _clamp01((h[i] - p0[i]) / d[i])
            br[n + 1] = _clamp01((-h[i] - p0[i]) / d[i])
        else:
            br[n] = 0.0
            br[n + 1] = 0.0
        n += 2
    br[7] = 1.0
    for i in range(2, 7):          # insertion sort of br[1:7]
        x = br[i]
        j = i - 1
        while j >= 1 and br[j] > x:
            br[j + 1] = br[j]
            j -= 1
        br[j + 1] = x
    best = math.inf
    for k in range(7):
        lo, hi = br[k], br[k + 1]
        if k > 0 and hi <= lo:
            continue
        mid = 0.5 * (lo + hi)
        A = 0.0
        B = 0.0
        for i in range(3):
            x = p0[i] + mid * d[i]
            if x > h[i]:
                A += d[i] * d[i]
                B += (p0[i] - h[i]) * d[i]
            elif x < -h[i]:
                A += d[i] * d[i]
                B += (p0[i] + h[i]) * d[i]
        t = -B / A if A > 0.0 else lo
        t = lo if t < lo else (hi if t > hi else t)
        s2 = 0.0
        for i in range(3):
            x = abs(p0[i] + t * d[i]) - h[i]
            if x > 0.0:
                s2 += x * x
        if s2 < best:
            best = s2
    return math.sqrt(best)


@njit(cache=True)
def _segment_distances(P1, Q1, P2, Q2, out):
    for k in range(P1.shape[0]):
        out[k] = _seg_seg(P1[k, 0], P1[k, 1], P1[k, 2], Q1[k, 0], Q1[k, 1], Q1[k, 2],
                          P2[k, 0], P2[k, 1], P2[k, 2], Q2[k, 0], Q2[k, 1], Q2[k, 2])


@njit(cache=True)
def _box_distances(P, Q, C, R, H, out):
    br = np.empty(8)
    for k in range(P.shape[0]):
        out[k] = _seg_box(P[k, 0], P[k, 1], P[k, 2], Q[k, 0], Q[k, 1], Q[k, 2], C, R, H, k, br)


def _rows(x, n):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, 3)))


def segment_segment_distance(p1, q1, p2, q2):
    """Distance between segments [p1, q1] and [p2, q2]: arrays (..., 3) -> (...)."""
    shape = np.broadcast_shapes(*(np.shape(x) for x in (p1, q1, p2, q2)))[:-1]
    n = int(np.prod(shape))
    out = np.empty(n)
    _segment_distances(*(_rows(np.broadcast_to(x, shape + (3,)).reshape(n, 3), n)
                         for x in (p1, q1, p2, q2)), out)
    return out.reshape(shape)


def segment_box_distance(p, q, center, R, half):
    """
    Return the distance from segments [p, q] (..., 3) to solid boxes, exact: -> (...).

    Boxes: centre (..., 3), axes as the columns of R (..., 3, 3), half extents (..., 3).
    """
    shape = np.broadcast_shapes(np.shape(p), np.shape(q), np.shape(center),
                                np.shape(half), np.shape(R)[:-1])[:-1]
    n = int(np.prod(shape))
    pts = [_rows(np.broadcast_to(x, shape + (3,)).reshape(n, 3), n) for x in (p, q, center,
                                                                              half)]
    Rs = np.ascontiguousarray(np.broadcast_to(np.asarray(R, dtype=float),
                                              shape + (3, 3)).reshape(n, 3, 3))
    out = np.empty(n)
    _box_distances(pts[0], pts[1], pts[2], Rs, pts[3], out)
    return out.reshape(shape)


def point_segment_distance(x, p, q):
    """Distance from points x to segments [p, q] (arrays (..., 3))."""
    return segment_segment_distance(x, x, p, q)


@njit(cache=True)
def _place(q, W, out):
    """Capsule end points (2C, 3) in base_link for one q (4,): p1 = W f, p0 = Rz(q1) p1."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c5, s5 = math.cos(q[2]), math.sin(q[2])
    c4, s4 = math.cos(q[3]), math.sin(q[3])
    f = (1.0, c2, s2, c5, s5, c4, s4, c5 * c4, c5 * s4, s5 * c4, s5 * s4)
    for p in range(W.shape[0]):
        x = 0.0
        y = 0.0
        z = 0.0
        for k in range(11):
            x += W[p, 0, k] * f[k]
            y += W[p, 1, k] * f[k]
            z += W[p, 2, k] * f[k]
        out[p, 0] = c1 * x - s1 * y
        out[p, 1] = s1 * x + c1 * y
        out[p, 2] = z


@njit(cache=True)
def _clear_one(q, W, radius, pairs, n_self, cap_a, cap_b, cap_r, box_c, box_R, box_h,
               box_bound, horizon, stop_below, P, cen, ext, br):
    """
    Smallest distance (lower bound above `horizon`) and its pair index, one configuration.

    Pair indices: 0..n_self-1 the self pairs, then (object m, capsule i) = n_self + m C + i for
    the capsule-like objects, then the boxes likewise. Stops at the first pair closer than
    stop_below (in_collision). P, cen, ext, br: work arrays.
    """
    C = radius.shape[0]
    M = cap_r.shape[0]
    K = box_h.shape[0]
    _place(q, W, P)
    for i in range(C):
        ax, ay, az = P[2 * i, 0], P[2 * i, 1], P[2 * i, 2]
        bx, by, bz = P[2 * i + 1, 0], P[2 * i + 1, 1], P[2 * i + 1, 2]
        cen[i, 0] = 0.5 * (ax + bx)
        cen[i, 1] = 0.5 * (ay + by)
        cen[i, 2] = 0.5 * (az + bz)
        ext[i] = 0.5 * math.sqrt((bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2) \
            + radius[i]
    best = math.inf
    best_k = -1
    done = False
    for s in range(n_self):
        i, j = pairs[s, 0], pairs[s, 1]
        gap = math.sqrt((cen[i, 0] - cen[j, 0]) ** 2 + (cen[i, 1] - cen[j, 1]) ** 2
                        + (cen[i, 2] - cen[j, 2]) ** 2) - ext[i] - ext[j]
        if gap < horizon:
            gap = _seg_seg(P[2 * i, 0], P[2 * i, 1], P[2 * i, 2], P[2 * i + 1, 0],
                           P[2 * i + 1, 1], P[2 * i + 1, 2], P[2 * j, 0], P[2 * j, 1],
                           P[2 * j, 2], P[2 * j + 1, 0], P[2 * j + 1, 1],
                           P[2 * j + 1, 2]) - radius[i] - radius[j]
        if gap < best:
            best = gap
            best_k = s
            if best < stop_below:
                done = True
                break
    if not done:
        for m in range(M):
            mx = 0.5 * (cap_a[m, 0] + cap_b[m, 0])
            my = 0.5 * (cap_a[m, 1] + cap_b[m, 1])
            mz = 0.5 * (cap_a[m, 2] + cap_b[m, 2])
            me = 0.5 * math.sqrt((cap_b[m, 0] - cap_a[m, 0]) ** 2
                                 + (cap_b[m, 1] - cap_a[m, 1]) ** 2
                                 + (cap_b[m, 2] - cap_a[m, 2]) ** 2) + cap_r[m]
            for i in range(C):
                gap = math.sqrt((cen[i, 0] - mx) ** 2 + (cen[i, 1] - my) ** 2
                                + (cen[i, 2] - mz) ** 2) - ext[i] - me
                if gap < horizon:
                    gap = _seg_seg(P[2 * i, 0], P[2 * i, 1], P[2 * i, 2],
                                   P[2 * i + 1, 0], P[2 * i + 1, 1], P[2 * i + 1, 2],
                                   cap_a[m, 0], cap_a[m, 1], cap_a[m, 2], cap_b[m, 0],
                                   cap_b[m, 1], cap_b[m, 2]) - radius[i] - cap_r[m]
                if gap < best:
                    best = gap
                    best_k = n_self + m * C + i
                    if best < stop_below:
                        done = True
                        break
            if done:
                break
    if not done:
        for m in range(K):
            for i in range(C):
                # broad phase: the bounding sphere's centre to the box (box frame), a lower
                # bound of the capsule's distance once the sphere's radius is taken off
                ux = cen[i, 0] - box_c[m, 0]
                uy = cen[i, 1] - box_c[m, 1]
                uz = cen[i, 2] - box_c[m, 2]
                g2 = 0.0
                for a in range(3):
                    x = abs(box_R[m, 0, a] * ux + box_R[m, 1, a] * uy + box_R[m, 2, a] * uz) \
                        - box_h[m, a]
                    if x > 0.0:
                        g2 += x * x
                gap = math.sqrt(g2) - ext[i]
                if gap < horizon:
                    gap = _seg_box(P[2 * i, 0], P[2 * i, 1], P[2 * i, 2],
                                   P[2 * i + 1, 0], P[2 * i + 1, 1], P[2 * i + 1, 2],
                                   box_c, box_R, box_h, m, br) - radius[i]
                if gap < best:
                    best = gap
                    best_k = n_self + M * C + m * C + i
                    if best < stop_below:
                        done = True
                        break
            if done:
                break
    return best, best_k


@njit(cache=True)
def _clearance_kernel(Q, W, radius, pairs, n_self, cap_a, cap_b, cap_r, box_c, box_R, box_h,
                      box_bound, horizon, stop_below, out_d, out_k):
    """_clear_one for each configuration of Q (N, 4)."""
    C = radius.shape[0]
    P = np.empty((2 * C, 3))
    cen = np.empty((C, 3))
    ext = np.empty(C)
    br = np.empty(8)
    for n in range(Q.shape[0]):
        out_d[n], out_k[n] = _clear_one(Q[n], W, radius, pairs, n_self, cap_a, cap_b, cap_r,
                                        box_c, box_R, box_h, box_bound, horizon, stop_below,
                                        P, cen, ext, br)


@njit(cache=True)
def _path_kernel(Q, W, radius, pairs, n_self, cap_a, cap_b, cap_r, box_c, box_R, box_h,
                 box_bound, lipschitz, margin, contact_tol, max_steps, out):
    """
    Advance conservatively along the polyline Q (K, 4).

    out = (index, u, distance, pair, evaluations) of the first contact (index -1: none).

    From a configuration of clearance c = distance - margin at pair k, every end point moves
    at most sum_j L_j |dq_j| per unit of the segment parameter; a move of c (scene pair) or
    c / 2 (self pair: both capsules move) cannot reach a contact.
    """
    C = radius.shape[0]
    P = np.empty((2 * C, 3))
    cen = np.empty((C, 3))
    ext = np.empty(C)
    br = np.empty(8)
    q = np.empty(4)
    evals = 0
    smallest = math.inf
    for i in range(Q.shape[0]):
        d, k = _clear_one(Q[i], W, radius, pairs, n_self, cap_a, cap_b, cap_r, box_c, box_R,
                          box_h, box_bound, math.inf, -math.inf, P, cen, ext, br)
        evals += 1
        smallest = min(smallest, d)
        if d - margin < contact_tol:
            out[0], out[1], out[2], out[3], out[4] = i, 0.0, d, k, evals
            return
        if i + 1 == Q.shape[0]:
            break
        speed = 0.0
        for j in range(4):
            speed += lipschitz[j] * abs(Q[i + 1, j] - Q[i, j])
        u = 0.0
        steps = 0
        while True:
            c = d - margin
            step = 0.5 * c if k < n_self else c
            if speed * (1.0 - u) <= step:
                break
            u += step / speed
            for j in range(4):
                q[j] = Q[i, j] + u * (Q[i + 1, j] - Q[i, j])
            d, k = _clear_one(q, W, radius, pairs, n_self, cap_a, cap_b, cap_r, box_c, box_R,
                              box_h, box_bound, math.inf, -math.inf, P, cen, ext, br)
            evals += 1
            steps += 1
            smallest = min(smallest, d)
            if d - margin < contact_tol or steps >= max_steps:
                out[0], out[1], out[2], out[3], out[4] = i, u, d, k, evals
                return
    out[0], out[1], out[2], out[3], out[4] = -1.0, 0.0, smallest, -1.0, evals


# ----------------------------------------------------------------------------- robot model
@dataclass(frozen=True)
class Capsule:
    """A robot capsule: a segment a-b fixed on body `body` (its MDH frame) and a radius."""

    name: str
    body: int
    a_local: Tuple[float, float, float]
    b_local: Tuple[float, float, float]
    radius_m: float


@dataclass(frozen=True)
class SelfCollisionMatrix:
    """Which capsule pairs are checked, how found: the counts of sampled contacts."""

    samples: int
    seed: int
    enabled: Tuple[Tuple[str, str], ...]
    never: Tuple[Tuple[str, str], ...]     # in contact in none of the samples: disabled
    always: Tuple[Tuple[str, str], ...]    # in contact in every sample (adjacent): disabled


@dataclass(frozen=True)
class Clearance:
    """Per configuration: a lower bound of the smallest distance (exact below the horizon)."""

    distance_m: np.ndarray      # (N,)
    pair: List[Tuple[str, str]]  # the pair of each minimum


@dataclass(frozen=True)
class PathCheck:
    """The answer of a path check: ok, or the first colliding sample/point and the pair."""

    ok: bool
    index: int                  # first sample index at or after which the path collides; -1
    q: Optional[np.ndarray]     # the colliding configuration
    pair: Tuple[str, str]
    distance_m: float           # the clearance found there
    message: str
    evaluations: int            # configurations checked


def robot_capsules(robot, payload_radius_m: float = DEFAULT_PAYLOAD_RADIUS_M):
    """
    Return the robot's capsules from design.bodies (scene.design_primitives) and the payload.

    Tubes and motors: the capsule containing the box or cylinder (same axis and length,
    radius = half the diagonal of the section). The payload: a sphere of payload_radius_m at
    each point mass on the tool's body (design.bodies.body4), when the radius is > 0.
    """
    desc = robot.description
    model = robot.inertial_model
    body_of = {BASE_FRAME: 0}
    body_of.update({f'link{r.index}': r.index for r in desc.mdh if r.index < 7})
    out = []
    for prim in design_primitives(desc, model):
        half = 0.5 * prim.size_m[2]
        T = prim.T_frame_primitive
        a = T[:3, 3] - half * T[:3, 2]
        b = T[:3, 3] + half * T[:3, 2]
        radius = 0.5 * math.hypot(prim.size_m[0], prim.size_m[1]) if prim.kind == 'box' \
            else 0.5 * prim.size_m[0]
        out.append(Capsule(prim.name, body_of[prim.frame], tuple(a.tolist()),
                           tuple(b.tolist()), float(radius)))
    tool_body = desc.row('joint4').index
    if payload_radius_m > 0.0:
        for p in model.parts.get(tool_body, ()):
            if p.shape == 'point_mass' and not p.name.endswith('motor'):
                c = tuple(float(v) for v in p.com_m)
                out.append(Capsule(p.name, tool_body, c, c, float(payload_radius_m)))
    return tuple(out)


def feature_vector(q):
    """Return the features f(q2, q5, q4) (..., 11) of FEATURES for motor angles q (..., 4)."""
    return _features(q)[0]


def _features(q):
    """Return f(q2, q5, q4) (..., 11) and (c1, s1) for motor angles q (..., 4)."""
    q = np.asarray(q, dtype=float)
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    c5, s5 = np.cos(q[..., 2]), np.sin(q[..., 2])
    c4, s4 = np.cos(q[..., 3]), np.sin(q[..., 3])
    f = np.stack([np.ones_like(c2), c2, s2, c5, s5, c4, s4, c5 * c4, c5 * s4, s5 * c4,
                  s5 * s4], axis=-1)
    return f, c1, s1


def _pair_key(a, b):
    return (a, b) if a <= b else (b, a)


class CollisionModel:
    """The robot's capsules placed by the kinematics, and the enabled self-collision pairs."""

    def __init__(self, robot, payload_radius_m: float = DEFAULT_PAYLOAD_RADIUS_M,
                 matrix: Optional[SelfCollisionMatrix] = None,
                 margin_m: float = DEFAULT_MARGIN_M) -> None:
        self.robot = robot
        self.payload_radius_m = float(payload_radius_m)
        self.margin_m = float(margin_m)
        self.capsules = robot_capsules(robot, self.payload_radius_m)
        self.names = tuple(c.name for c in self.capsules)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f'collision: capsule names must be unique, got {self.names}')
        self.radius = np.array([c.radius_m for c in self.capsules])
        self._fit_features()
        self.matrix = matrix
        self.set_matrix(matrix)

    # --- placement ------------------------------------------------------------------
    def _local_points(self):
        pts = []
        for c in self.capsules:
            pts.append((c.body, c.a_local))
            pts.append((c.body, c.b_local))
        return pts

    def _true_points(self, q):
        """End points (N, 2C, 3) in base_link from Geometry.frames (the reference)."""
        f = self.robot.frames(q)
        out = np.empty((q.shape[0], 2 * len(self.capsules), 3))
        for k, (body, p) in enumerate(self._local_points()):
            T = f[body]
            out[:, k] = T[..., :3, :3] @ np.asarray(p) + T[..., :3, 3]
        return out

    def _fit_features(self):
        rng = np.random.default_rng(12345)
        q = rng.uniform(-math.pi, math.pi, size=(96, 4))
        P = self._true_points(q)
        feat, c1, s1 = _features(q)
        # back to frame 1: p1 = Rz(-q1) p0
        P1 = np.stack([c1[:, None] * P[..., 0] + s1[:, None] * P[..., 1],
                       -s1[:, None] * P[..., 0] + c1[:, None] * P[..., 1], P[..., 2]], axis=-1)
        fit, cal = slice(0, 64), slice(64, 96)
        Y = P1[fit].reshape(64, -1)
        W, *_ = np.linalg.lstsq(feat[fit], Y, rcond=None)
        self._W = np.ascontiguousarray(W.T.reshape(-1, 3, len(FEATURES)))  # (2C, 3, 11)
        self._Wflat = W                                      # (11, 2C * 3)
        err = np.abs(self.points(q[cal]) - P[cal]).max()
        if not err <= FIT_TOL_M:
            raise ValueError(f'collision: the capsule placement does not follow the frames of '
                             f'the geometric model (residual {err:.3g} m > {FIT_TOL_M:g} m); '
                             f'is joint1 a rotation about z0 through the origin?')
        norms = np.linalg.norm(self._W, axis=1)              # (2C, 11)
        L = np.zeros((self._W.shape[0], 4))
        L[:, 0] = np.abs(self._W[:, :2, :]).sum(axis=(1, 2))
        for j, ks in _DEPENDS.items():
            L[:, j] = norms[:, list(ks)].sum(axis=1)
        self.lipschitz = L                                   # (2C, 4) m/rad per end point
        self.lipschitz_max = L.max(axis=0)                   # (4,) any point, any config

    def points(self, q):
        """Capsule end points in base_link: q (4,) -> (2C, 3), (N, 4) -> (N, 2C, 3)."""
        q = np.asarray(q, dtype=float)
        f, c1, s1 = _features(q)
        p1 = (f @ self._Wflat).reshape(q.shape[:-1] + (-1, 3))
        c1, s1 = np.asarray(c1)[..., None], np.asarray(s1)[..., None]
        out = np.empty_like(p1)
        out[..., 0] = c1 * p1[..., 0] - s1 * p1[..., 1]
        out[..., 1] = s1 * p1[..., 0] + c1 * p1[..., 1]
        out[..., 2] = p1[..., 2]
        return out

    # --- self-collision pairs ---------------------------------------------------------
    def all_pairs(self):
        n = len(self.capsules)
        return [(i, j) for i in range(n) for j in range(i + 1, n)]

    def set_matrix(self, matrix: Optional[SelfCollisionMatrix]):
        """Enable the pairs of `matrix` (None: every pair enabled)."""
        self.matrix = matrix
        index = {n: i for i, n in enumerate(self.names)}
        if matrix is None:
            pairs = self.all_pairs()
        else:
            listed = set(matrix.enabled) | set(matrix.never) | set(matrix.always)
            known = {_pair_key(self.names[i], self.names[j]) for i, j in self.all_pairs()}
            unknown = sorted({_pair_key(*p) for p in listed} - known)
            missing = sorted(known - {_pair_key(*p) for p in listed})
            if unknown or missing:
                raise ConfigError(f'collision.self_collision: the matrix does not match the '
                                  f'robot capsules {list(self.names)} (unknown pairs '
                                  f'{unknown}, pairs not listed {missing}): regenerate it '
                                  f'with python -m parabot_model.collision --write')
            pairs = sorted((min(index[a], index[b]), max(index[a], index[b]))
                           for a, b in matrix.enabled)
        self.self_pairs = np.ascontiguousarray(np.array(pairs, dtype=np.int64).reshape(-1, 2))

    def self_distances(self, q, pairs=None):
        """Distances (N, S) of capsule pairs (default: the enabled ones) for q (N, 4)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        pairs = self.self_pairs if pairs is None else np.asarray(pairs, dtype=int)
        P = self.points(q)
        i, j = pairs[:, 0], pairs[:, 1]
        d = segment_segment_distance(P[:, 2 * i], P[:, 2 * i + 1], P[:, 2 * j],
                                     P[:, 2 * j + 1])
        return d - self.radius[i] - self.radius[j]

    # --- queries ------------------------------------------------------------------------
    def clearance(self, q, scene=None, horizon_m: float = math.inf,
                  include_self: bool = True) -> Clearance:
        """
        Return, per configuration, the smallest distance over the checked pairs.

        Exact below horizon_m; a pair whose bounding spheres are farther apart than horizon_m
        counts with that gap (a lower bound). q (4,) or (N, 4).
        """
        d, pair_index = self._clearance(q, scene, horizon_m, include_self)
        labels = self._pair_labels(scene)
        return Clearance(d, [labels[k] if k >= 0 else ('', '') for k in pair_index])

    def _pair_labels(self, scene):
        labels = [(self.names[i], self.names[j]) for i, j in self.self_pairs]
        geo = scene_geometry(scene)
        if geo is not None:
            labels += [(n, o) for o in geo.capsule_ids for n in self.names]
            labels += [(n, o) for o in geo.box_ids for n in self.names]
        return labels

    def _clearance(self, q, scene, horizon_m, include_self, stop_below=-math.inf):
        q = np.ascontiguousarray(np.atleast_2d(np.asarray(q, dtype=float)))
        if q.ndim != 2 or q.shape[1] != 4:
            raise ValueError(f'q: expected shape (4,) or (N, 4) in motor order {MOTOR_JOINTS}, '
                             f'got {np.shape(q)}')
        geo = scene_geometry(scene) or _EMPTY_SCENE
        n_self = self.self_pairs.shape[0] if include_self else 0
        d = np.empty(q.shape[0])
        k = np.empty(q.shape[0], dtype=np.int64)
        _clearance_kernel(q, self._W, self.radius, self.self_pairs, n_self, geo.cap_a,
                          geo.cap_b, geo.cap_r, geo.box_c, geo.box_R, geo.box_h, geo.box_bound,
                          float(horizon_m), float(stop_below), d, k)
        if not include_self:
            # indices of the scene pairs stay those of _pair_labels (self pairs first)
            k = np.where(k >= 0, k + self.self_pairs.shape[0], k)
        return d, k

    def in_collision(self, q, scene=None, margin_m: Optional[float] = None):
        """
        Return whether q collides (self or with the scene), within margin_m (default margin_m).

        q (4,) -> bool, (N, 4) -> (N,) bool.
        """
        margin = self.margin_m if margin_m is None else float(margin_m)
        d, _ = self._clearance(q, scene, margin, True, stop_below=margin)
        hit = d < margin
        return bool(hit[0]) if np.ndim(q) == 1 else hit

    def distance(self, q, scene=None) -> Tuple[float, Tuple[str, str]]:
        """Return (smallest distance m, (capsule, capsule or object id)) for q (4,)."""
        c = self.clearance(q, scene)
        return float(c.distance_m[0]), c.pair[0]

    def distances(self, q, scene=None) -> Clearance:
        """Batch distance: q (N, 4) -> Clearance (distance_m (N,), pair per row)."""
        return self.clearance(q, scene)

    # --- paths ------------------------------------------------------------------------------
    def check_joint_path(self, q_samples, scene=None, margin_m: Optional[float] = None,
                         include_self: bool = True) -> PathCheck:
        """
        Check a joint-space path continuously, piecewise linear between its samples.

        Conservative advancement (module docstring): from each configuration the next one
        checked is as far as the clearance allows given the Lipschitz bounds of the capsule
        end points; a clearance below CONTACT_TOL_M is a contact. Returns the first sample
        index i such that sample i, or the segment from it to sample i + 1, collides, with the
        configuration and the pair (PathCheck.ok False), or ok True and the smallest distance
        at the configurations it evaluated (not a bound of the minimum in between: that one
        is only known to be above the margin).
        """
        margin = self.margin_m if margin_m is None else float(margin_m)
        Q = np.ascontiguousarray(np.asarray(q_samples, dtype=float))
        if Q.ndim != 2 or Q.shape[1] != 4 or Q.shape[0] < 1:
            raise ValueError(f'q_samples: expected shape (K, 4) in motor order {MOTOR_JOINTS}, '
                             f'got {Q.shape}')
        if not np.all(np.isfinite(Q)):
            raise ValueError('q_samples: non-finite value')
        geo = scene_geometry(scene) or _EMPTY_SCENE
        n_self = self.self_pairs.shape[0] if include_self else 0
        out = np.zeros(5)
        _path_kernel(Q, self._W, self.radius, self.self_pairs, n_self, geo.cap_a, geo.cap_b,
                     geo.cap_r, geo.box_c, geo.box_R, geo.box_h, geo.box_bound,
                     self.lipschitz_max, margin, CONTACT_TOL_M, MAX_ADVANCE_STEPS, out)
        index, u, dist, k, evals = int(out[0]), float(out[1]), float(out[2]), int(out[3]), \
            int(out[4])
        if index < 0:
            return PathCheck(True, -1, None, ('', ''), dist, '', evals)
        if not include_self:
            k += self.self_pairs.shape[0]
        labels = self._pair_labels(scene)
        pair = labels[k] if k >= 0 else ('', '')
        q = Q[index] if index + 1 == Q.shape[0] else Q[index] + u * (Q[index + 1] - Q[index])
        where = f'sample {index}' if u == 0.0 else \
            f'between samples {index} and {index + 1} (u = {u:.4f})'
        return PathCheck(False, index, q.copy(), pair, dist,
                         f'path: collision at {where}: {pair[0]} - {pair[1]} at {dist:.4g} m '
                         f'(margin {margin:g} m), q = {np.round(q, 4).tolist()}', evals)

    def check_plan(self, plan, scene=None, margin_m: Optional[float] = None, rate_hz=1000.0):
        """Check a timed plan (trajectory.SampledPlan, ...) continuously through its samples."""
        from .trajectory import sample
        return self.check_joint_path(sample(plan, rate_hz).q, scene, margin_m)


# ----------------------------------------------------------------------------- scene arrays
@dataclass(frozen=True)
class SceneGeometry:
    """A planning scene as arrays: capsule-like objects (spheres, cylinders) and boxes."""

    capsule_ids: Tuple[str, ...]
    cap_a: np.ndarray
    cap_b: np.ndarray
    cap_r: np.ndarray
    box_ids: Tuple[str, ...]
    box_c: np.ndarray
    box_R: np.ndarray
    box_h: np.ndarray
    box_bound: np.ndarray      # bounding-sphere radius of each box


def build_scene_geometry(objects) -> SceneGeometry:
    """
    Return the arrays of objects with .name, .kind, .dimensions, .T (4, 4).

    kind 'box', 'sphere' or 'cylinder'.

    box dimensions (x, y, z) extents; sphere (radius,); cylinder (radius, height) along z.
    """
    caps, boxes = [], []
    for o in objects:
        T = np.asarray(o.T, dtype=float)
        c, z = T[:3, 3], T[:3, 2]
        if o.kind == 'sphere':
            caps.append((o.name, c, c, o.dimensions[0]))
        elif o.kind == 'cylinder':
            half = 0.5 * o.dimensions[1]
            caps.append((o.name, c - half * z, c + half * z, o.dimensions[0]))
        elif o.kind == 'box':
            h = 0.5 * np.asarray(o.dimensions, dtype=float)
            boxes.append((o.name, c, T[:3, :3], h))
        else:
            raise ValueError(f'scene object {o.name!r}: unknown type {o.kind!r}')
    return SceneGeometry(
        tuple(x[0] for x in caps), np.array([x[1] for x in caps]).reshape(-1, 3),
        np.array([x[2] for x in caps]).reshape(-1, 3), np.array([x[3] for x in caps]),
        tuple(x[0] for x in boxes), np.array([x[1] for x in boxes]).reshape(-1, 3),
        np.array([x[2] for x in boxes]).reshape(-1, 3, 3),
        np.array([x[3] for x in boxes]).reshape(-1, 3),
        np.array([np.linalg.norm(x[3]) for x in boxes]))


_EMPTY_SCENE = build_scene_geometry(())


def scene_geometry(scene) -> Optional[SceneGeometry]:
    """Return the arrays of a scene (planning_scene.PlanningScene; built once, kept) or None."""
    if scene is None:
        return None
    if isinstance(scene, SceneGeometry):
        return scene
    geo = getattr(scene, '_geometry', None)
    if geo is None:
        geo = build_scene_geometry(scene.objects)
        object.__setattr__(scene, '_geometry', geo)
    return geo


# ----------------------------------------------------------------------------- matrix
def self_collision_matrix(model: CollisionModel, samples: int = DEFAULT_SELF_SAMPLES,
                          seed: int = 0, chunk: int = 5000) -> SelfCollisionMatrix:
    """
    Sample the joint-limit box (kept within the parallelogram range) for each capsule pair.

    A pair in contact (distance <= 0) in none of the samples, or in all of them, is
    disabled; the others are enabled.
    """
    desc = model.robot.description
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    rng = np.random.default_rng(seed)
    pairs = np.array(model.all_pairs(), dtype=int)
    hits = np.zeros(pairs.shape[0], dtype=int)
    n = 0
    while n < samples:
        q = rng.uniform(lo, hi, size=(chunk, 4))
        q = q[within_limits(desc, q)][:samples - n]
        hits += (model.self_distances(q, pairs) <= 0.0).sum(axis=0)
        n += q.shape[0]
    names = model.names
    key = [_pair_key(names[i], names[j]) for i, j in pairs]
    return SelfCollisionMatrix(
        samples=n, seed=seed,
        enabled=tuple(k for k, h in zip(key, hits) if 0 < h < n),
        never=tuple(k for k, h in zip(key, hits) if h == 0),
        always=tuple(k for k, h in zip(key, hits) if h == n))


def collision_config_path(robot) -> Path:
    """config/collision.yaml beside the robot description the robot was loaded from."""
    return Path(robot.description.source).with_name(COLLISION_CONFIG_NAME)


def _pairs(value, path):
    if not isinstance(value, list):
        raise ConfigError(f'{path}: expected a list of [capsule, capsule] pairs, got {value!r}')
    out = []
    for i, p in enumerate(value):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) for x in p)):
            raise ConfigError(f'{path}[{i}]: expected [capsule, capsule], got {p!r}')
        out.append(_pair_key(*p))
    return tuple(out)


def load_collision_model(robot, path=None, payload_radius_m: Optional[float] = None,
                         margin_m: Optional[float] = None) -> CollisionModel:
    """
    Build the collision model with the settings and the matrix of config/collision.yaml.

    The file's ``collision:`` section: payload_radius_m, margin_m and self_collision
    (samples, seed, enabled, disabled_never, disabled_always). Arguments override the file.
    """
    path = Path(path) if path is not None else collision_config_path(robot)
    try:
        data = load_yaml(path.read_text())
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read ({exc.strerror})') from None
    sec = data.get('collision') if isinstance(data, dict) else None
    if not isinstance(sec, dict):
        raise ConfigError(f'{path}: collision: missing section')
    radius = config_number(sec.get('payload_radius_m', DEFAULT_PAYLOAD_RADIUS_M),
                           'collision.payload_radius_m', non_negative=True, bound=10.0, unit='m')
    margin = config_number(sec.get('margin_m', DEFAULT_MARGIN_M), 'collision.margin_m',
                           non_negative=True, bound=1.0, unit='m')
    raw = sec.get('self_collision')
    matrix = None
    if raw is not None:
        if not isinstance(raw, dict):
            raise ConfigError(f'collision.self_collision: expected a mapping, got {raw!r}')
        matrix = SelfCollisionMatrix(
            samples=int(config_number(raw.get('samples'), 'collision.self_collision.samples',
                                      positive=True)),
            seed=int(config_number(raw.get('seed', 0), 'collision.self_collision.seed',
                                   non_negative=True)),
            enabled=_pairs(raw.get('enabled', []), 'collision.self_collision.enabled'),
            never=_pairs(raw.get('disabled_never', []),
                         'collision.self_collision.disabled_never'),
            always=_pairs(raw.get('disabled_always', []),
                          'collision.self_collision.disabled_always'))
    model = CollisionModel(robot, radius if payload_radius_m is None else payload_radius_m,
                           None, margin if margin_m is None else margin_m)
    if matrix is not None and payload_radius_m is not None \
            and payload_radius_m != radius:
        # another payload: its pairs are not in the stored matrix; sample again
        matrix = self_collision_matrix(model, matrix.samples, matrix.seed)
    model.set_matrix(matrix)
    return model


def matrix_yaml(model: CollisionModel, matrix: SelfCollisionMatrix) -> str:
    """Return the text of config/collision.yaml for a model and its matrix."""
    def block(pairs):
        return ''.join(f'      - [{a}, {b}]\n' for a, b in pairs) if pairs else '      []\n'
    return (
        '# Collision model of parabot (parabot_model/collision.py). The robot is capsules\n'
        '# sized from design.bodies of parabot.yaml; the payload a sphere of\n'
        '# payload_radius_m at the payload point mass; margin_m pads every distance.\n'
        '# self_collision: written by `python -m parabot_model.collision --write`, which\n'
        '# samples the joint-limit box (within the parallelogram range): a pair of capsules\n'
        '# in contact in none of the samples (disabled_never) or in all of them\n'
        '# (disabled_always, adjacent bodies) is not checked; the enabled pairs are.\n'
        'collision:\n'
        f'  payload_radius_m: {model.payload_radius_m!r}\n'
        f'  margin_m: {model.margin_m!r}\n'
        '  self_collision:\n'
        f'    samples: {matrix.samples}\n'
        f'    seed: {matrix.seed}\n'
        '    enabled:\n' + block(matrix.enabled).replace('      ', '      ', 1)
        + '    disabled_never:\n' + block(matrix.never)
        + '    disabled_always:\n' + block(matrix.always))


def main(argv: Sequence[str] = None) -> int:
    """Print the self-collision matrix; --write stores it in config/collision.yaml."""
    import argparse
    from .robot import load_robot
    parser = argparse.ArgumentParser(prog='python -m parabot_model.collision',
                                     description=main.__doc__)
    parser.add_argument('--config', default=None, help='robot description (parabot.yaml)')
    parser.add_argument('--samples', type=int, default=DEFAULT_SELF_SAMPLES)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--payload-radius', type=float, default=None)
    parser.add_argument('--write', action='store_true')
    args = parser.parse_args(argv)
    robot = load_robot(args.config)
    path = collision_config_path(robot)
    settings: Dict[str, float] = {}
    if path.is_file():
        sec = (load_yaml(path.read_text()) or {}).get('collision', {})
        settings = {k: sec[k] for k in ('payload_radius_m', 'margin_m') if k in sec}
    radius = args.payload_radius if args.payload_radius is not None else \
        settings.get('payload_radius_m', DEFAULT_PAYLOAD_RADIUS_M)
    model = CollisionModel(robot, radius, None, settings.get('margin_m', DEFAULT_MARGIN_M))
    matrix = self_collision_matrix(model, args.samples, args.seed)
    text = matrix_yaml(model, matrix)
    if args.write:
        path.write_text(text)
        print(f'wrote {path}: {len(matrix.enabled)} enabled pairs, {len(matrix.never)} never '
              f'and {len(matrix.always)} always in contact, {matrix.samples} samples')
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
