"""
render: an animation of a bag without any viewer (GIF with Pillow, MP4 with imageio-ffmpeg).

Usage: python -m parabot_control.render BAG --out FILE.gif|FILE.mp4 [--fps N] [--speed S]
       [--start S] [--end S] [--robot-config PATH]

Each frame: the side view of the arm plane (horizontal axis: the distance from the base axis
in the plane that joint1 turns, vertical: z) and the top view (x, y), the bodies drawn where
the loop closure puts them (parabot_model.scene: the design's tubes and motors on the frames
of the closed-loop model), the tool point, a bar per motor of |torque| against its peak torque
(design.drives), and a time cursor. Frame k shows the bag at start + k * speed / fps (s from
the first /joint_states; the state interpolated linearly): round((end - start) / speed * fps)
frames. MP4: H.264 through the ffmpeg binary that the imageio-ffmpeg wheel carries (nothing to
install; Debian's ffmpeg is not needed). A bag without /joint_states, or a window without any:
one line, exit status 2, no output file.
"""

import argparse
from dataclasses import dataclass
import math
import os
from pathlib import Path
import sys

import numpy as np
from parabot_model import ConfigError, load_robot
from parabot_model.description import MOTOR_JOINTS
from parabot_model.scene import Scene
from PIL import Image, ImageDraw

from . import bag
from .node_util import installed_robot_config

FORMATS = ('.gif', '.mp4')
BACKGROUND = (255, 255, 255)
INK = (60, 60, 60)
GRID = (225, 228, 232)
TOOL_COLOR = (230, 30, 30)          # the tool point, drawn last; no other shape uses it
SHAPE_COLORS = {'cylinder': (120, 130, 145), 'box': (40, 45, 55)}
LOOP_COLOR = (30, 110, 200)         # the parallelogram outline O2-O3-O7-O6
BAR_COLOR = (70, 150, 90)
BAR_OVER_COLOR = (220, 120, 0)
TOOL_RADIUS_PX = 4
# `make demo`'s arm.gif: 12 fps keeps a 15 s run near 0.3 MB (the README's figure: <= 2 MB)
GIF_FPS = 12.0


@dataclass(frozen=True)
class View:
    """A view rectangle: pixel (cx, cy) is the world origin, `scale` px per metre, v up."""

    name: str
    left: int
    top: int
    width: int
    height: int
    cx: float
    cy: float
    scale: float

    def to_pixel(self, u, v):
        return self.cx + self.scale * np.asarray(u), self.cy - self.scale * np.asarray(v)


@dataclass(frozen=True)
class Layout:
    width: int
    height: int
    side: View
    top: View
    bars: tuple            # (left, top, width, height) of the torque bars
    cursor: tuple          # (left, top, width, height) of the time cursor


def layout_for(robot, width=640, height=352) -> Layout:
    """Size the views so that the whole reach d2 + L (upper arm + forearm to the tool) fits."""
    g = robot.geometry
    reach = g.d2 + abs(g.L) + 0.05
    pane = min(width // 2, height - 40)
    scale = 0.5 * (pane - 10) / reach
    side = View('side', 0, 0, pane, pane, pane / 2, pane / 2, scale)
    top_pane = min(width - pane, height - 120)
    top_scale = 0.5 * (top_pane - 10) / reach
    top = View('top', pane, 0, top_pane, top_pane, pane + top_pane / 2, top_pane / 2,
               top_scale)
    bars = (pane + top_pane + 10, 20, width - pane - top_pane - 20, top_pane - 40)
    if bars[2] < 60:                       # no room beside the top view: below it
        bars = (pane + 10, top_pane + 5, width - pane - 20, height - top_pane - 50)
    cursor = (10, height - 30, width - 20, 20)
    return Layout(width, height, side, top, bars, cursor)


def side_uv(robot, q, P):
    """Side-view coordinates (distance from the base axis in the arm plane, z) of points P."""
    c, s = math.cos(q[0]), math.sin(q[0])
    P = np.asarray(P)
    return P[..., 0] * c + P[..., 1] * s, P[..., 2]


@dataclass
class Track:
    """The /joint_states of a bag: times (s from the first), motor angles and torques."""

    t_s: np.ndarray
    q: np.ndarray
    tau: np.ndarray

    def at(self, t):
        """State at t (s): linear interpolation of every motor, held at the ends."""
        q = np.array([np.interp(t, self.t_s, self.q[:, j]) for j in range(4)])
        tau = np.array([np.interp(t, self.t_s, self.tau[:, j]) for j in range(4)])
        return q, tau


def read_track(path) -> Track:
    """/joint_states of a bag, by stamp; ValueError naming the bag when it holds none."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from .conversions import motor_vector_from_joint_state, time_to_ns
    reader = bag.BagReader(path)
    t, q, tau = [], [], []
    for m in reader.messages(topics=['/joint_states']):
        js = deserialize_message(m.data, JointState)
        qm, reason = motor_vector_from_joint_state(js)
        if reason:
            continue
        effort = dict(zip(js.name, js.effort)) if len(js.effort) == len(js.name) else {}
        t.append(time_to_ns(js.header.stamp))
        q.append(qm)
        tau.append([effort.get(j, 0.0) for j in MOTOR_JOINTS])
    if not t:
        raise ValueError(f'{path}: no /joint_states messages (nothing to draw)')
    t = np.array(t, dtype=np.int64)
    order = np.argsort(t, kind='stable')
    return Track((t[order] - t[order][0]) / 1e9, np.array(q)[order], np.array(tau)[order])


def frame_times(duration_s, fps, speed, start_s=0.0, end_s=None):
    """Bag times (s) of the frames: start + k * speed / fps, round((end-start)/speed*fps)."""
    end = duration_s if end_s is None else min(end_s, duration_s)
    n = int(round((end - start_s) / speed * fps))
    return start_s + np.arange(n) * speed / fps


class Renderer:
    """Draws frames of one robot (the scene and the layout are built once)."""

    def __init__(self, robot, width=640, height=352):
        self.robot = robot
        self.scene = Scene(robot)
        self.layout = layout_for(robot, width, height)
        self.limits = np.asarray(robot.inertial_model.drive_vector('peak_torque_nm'))

    def _views(self, q):
        return ((self.layout.side, lambda P: side_uv(self.robot, q, P)),
                (self.layout.top, lambda P: (np.asarray(P)[..., 0], np.asarray(P)[..., 1])))

    def draw(self, q, tau, t_s, t_end_s):
        L = self.layout
        img = Image.new('RGB', (L.width, L.height), BACKGROUND)
        d = ImageDraw.Draw(img)
        poses = self.scene.poses(q)
        for view, project in self._views(q):
            d.rectangle([view.left, view.top, view.left + view.width - 1,
                         view.top + view.height - 1], outline=GRID)
            d.text((view.left + 4, view.top + 2), view.name, fill=INK)
            x0, y0 = view.to_pixel(0.0, 0.0)
            d.line([x0 - 6, y0, x0 + 6, y0], fill=INK)
            for prim in self.scene.primitives:
                ends = prim.axis_ends(poses[prim.frame])
                u, v = project(ends)
                px, py = view.to_pixel(u, v)
                width = max(2, int(round(prim.size_m[0] * view.scale)))
                d.line([(float(px[0]), float(py[0])), (float(px[1]), float(py[1]))],
                       fill=SHAPE_COLORS[prim.kind], width=width)
            loop = np.stack([poses[n][:3, 3] for n in
                             ('link2', 'link3', 'joint7_link3', 'link6', 'link2')])
            px, py = view.to_pixel(*project(loop))
            d.line(list(zip(px.tolist(), py.tolist())), fill=LOOP_COLOR, width=1)
            tx, ty = view.to_pixel(*project(poses['tool0'][:3, 3]))
            r = TOOL_RADIUS_PX
            d.ellipse([float(tx) - r, float(ty) - r, float(tx) + r, float(ty) + r],
                      fill=TOOL_COLOR)
        self._bars(d, tau)
        left, top, width, height = L.cursor
        d.rectangle([left, top, left + width, top + height], outline=GRID)
        x = left + width * (t_s / t_end_s if t_end_s > 0 else 0.0)
        d.line([x, top, x, top + height], fill=INK, width=2)
        d.text((left + 4, top + 4), f't = {t_s:6.2f} s', fill=INK)
        return img

    def _bars(self, d, tau):
        left, top, width, height = self.layout.bars
        n = len(MOTOR_JOINTS)
        slot = width / n
        for k, (joint, value, limit) in enumerate(zip(MOTOR_JOINTS, tau, self.limits)):
            x0 = left + k * slot + 0.2 * slot
            x1 = left + (k + 1) * slot - 0.2 * slot
            frac = min(abs(float(value)) / float(limit), 1.2)
            y_limit = top + height - height / 1.2
            d.rectangle([x0, top + height - frac * height / 1.2, x1, top + height],
                        fill=BAR_OVER_COLOR if frac > 1.0 else BAR_COLOR)
            d.line([x0 - 3, y_limit, x1 + 3, y_limit], fill=INK)
            d.text((x0, top + height + 2), joint[len('joint'):], fill=INK)
        d.text((left, top - 14), f'|torque|, line: {self.limits.max():g} N.m', fill=INK)


def render(track: Track, robot, out, fps=GIF_FPS, speed=1.0, start_s=0.0, end_s=None):
    """
    Write the animation to `out` (.gif or .mp4); returns the number of frames.

    Written to a temporary file renamed at the end: a failure leaves no half-written file.
    """
    out = Path(out)
    times = frame_times(float(track.t_s[-1]), fps, speed, start_s, end_s)
    if len(times) == 0:
        raise ValueError(f'--start {start_s} / --end {end_s}: no frame in the '
                         f'0..{track.t_s[-1]:.3f} s of /joint_states of the bag')
    renderer = Renderer(robot)
    tmp = out.with_name(f'.{out.stem}.tmp{out.suffix}')
    t_end = float(times[-1]) if end_s is None else float(end_s)
    frames = (renderer.draw(*track.at(t), t, t_end) for t in times)
    try:
        if out.suffix == '.gif':
            _write_gif(frames, tmp, fps)
        else:
            _write_mp4(frames, tmp, fps, renderer.layout)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return len(times)


def _write_gif(frames, path, fps):
    frames = iter(frames)
    first = next(frames).quantize(colors=32, method=Image.Quantize.MEDIANCUT)
    palette_image = first
    rest = [f.quantize(palette=palette_image, dither=Image.Dither.NONE) for f in frames]
    first.save(path, save_all=True, append_images=rest, duration=1000.0 / fps, loop=0,
               optimize=True, disposal=1)


def _write_mp4(frames, path, fps, layout):
    import imageio_ffmpeg
    writer = imageio_ffmpeg.write_frames(str(path), (layout.width, layout.height), fps=fps,
                                         codec='libx264', pix_fmt_out='yuv420p', quality=6,
                                         macro_block_size=16)
    writer.send(None)
    try:
        for img in frames:
            writer.send(np.asarray(img, dtype=np.uint8).tobytes())
    finally:
        writer.close()


def parse_args(argv):
    p = argparse.ArgumentParser(prog='python -m parabot_control.render',
                                description=__doc__.strip().split('\n')[0])
    p.add_argument('bag', help='bag directory (metadata.yaml + .mcap) or a bare .mcap')
    p.add_argument('--out', required=True, help='output file, .gif or .mp4')
    p.add_argument('--fps', type=float, default=GIF_FPS, help='frames per second (1..60)')
    p.add_argument('--speed', type=float, default=1.0,
                   help='bag seconds per video second (default: %(default)s)')
    p.add_argument('--start', type=float, default=0.0,
                   help='bag time (s from the first /joint_states) of the first frame')
    p.add_argument('--end', type=float, default=None, help='bag time (s) of the end')
    p.add_argument('--robot-config', default='',
                   help="robot description YAML ('' = the installed config/parabot.yaml)")
    args = p.parse_args(argv)
    if Path(args.out).suffix not in FORMATS:
        p.error(f'--out {args.out!r}: the file name must end in .gif or .mp4')
    if not 1.0 <= args.fps <= 60.0:
        p.error(f'--fps {args.fps!r}: allowed [1, 60]')
    if not 0.01 <= args.speed <= 100.0:
        p.error(f'--speed {args.speed!r}: allowed [0.01, 100]')
    if not args.start >= 0.0:
        p.error(f'--start {args.start!r}: allowed >= 0')
    if args.end is not None and not args.end > args.start:
        p.error(f'--end {args.end!r}: must be > --start {args.start!r}')
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        robot = load_robot(args.robot_config or installed_robot_config())
        track = read_track(args.bag)
        n = render(track, robot, args.out, args.fps, args.speed, args.start, args.end)
    except (ValueError, OSError, ConfigError) as exc:
        print(f'render: {exc}', file=sys.stderr)
        return 2
    print(f'render: wrote {args.out} ({n} frames at {args.fps:g} fps)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
