"""
Workspace of the tool point: reach figures and the cross-section in the arm plane.

The tool point depends on (theta1, theta2, theta5) only. In the arm plane (rho, z) it is
``(d2 cos t2 - L cos t5, -d2 sin t2 + L sin t5)`` over the feasible set
F = {t2 in [lo2, hi2], t5 in [lo5, hi5], psi = t2 - t5 in [min_angle, max_angle]}, a convex
polygon in (t2, t5) (limits.feasible_polygon). The map is one-to-one on F (psi in (0, pi)
fixes the elbow) and regular (its Jacobian determinant d2 L sin(psi) does not vanish), so the
cross-section is the image of F and its boundary is the image of the polygon's edges; the
extremes of the reach, height and horizontal reach lie on those edges. theta1 then sweeps the
section about z0 over its window (thesis Fig. 1.4 shows the analogous side view).

``python -m parabot_model.workspace --out docs/workspace.png`` prints the figures and writes
the PNG.
"""

import argparse
import math
from pathlib import Path
import sys

import numpy as np

from .description import default_config_path, load_description, RobotDescription
from .geometry import Geometry
from .limits import feasible_polygon


def boundary_angles(desc: RobotDescription, n_per_edge=20001):
    """(t2, t5) samples along the polygon boundary, closed."""
    poly = feasible_polygon(desc)
    pts = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        s = np.linspace(0.0, 1.0, n_per_edge)[:, None]
        pts.append(p + s * (q - p))
    return np.vstack(pts)


def arm_plane(geometry: Geometry, t2, t5):
    """(rho, z) of the tool point for arrays t2, t5."""
    rho = geometry.d2 * np.cos(t2) - geometry.L * np.cos(t5)
    z = -geometry.d2 * np.sin(t2) + geometry.L * np.sin(t5)
    return rho, z


def reach_figures(desc: RobotDescription, n_per_edge=200001):
    """Reach figures (m, from the shoulder O2 = base origin) and the joint1 sweep (rad)."""
    geometry = Geometry(desc)
    ang = boundary_angles(desc, n_per_edge)
    rho, z = arm_plane(geometry, ang[:, 0], ang[:, 1])
    r = np.hypot(rho, z)
    return {
        'max_reach_m': float(r.max()),
        'min_reach_m': float(r.min()),
        'max_height_m': float(z.max()),
        'min_height_m': float(z.min()),
        'max_forward_m': float(rho.max()),
        'max_backward_m': float(-rho.min()),   # > 0: the arm reaches behind the base axis
        'joint1_sweep_rad': desc.limits['joint1'].upper - desc.limits['joint1'].lower,
        'section_area_m2': float(_polygon_area(rho, z)),
    }


def _polygon_area(x, y):
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def section_path(desc: RobotDescription, n_per_edge=2001):
    """Return the cross-section boundary as a closed (K, 2) array of (rho, z)."""
    geometry = Geometry(desc)
    ang = boundary_angles(desc, n_per_edge)
    rho, z = arm_plane(geometry, ang[:, 0], ang[:, 1])
    return np.column_stack([rho, z])


def plot(desc: RobotDescription, out_path, figures=None):
    """Write the PNG: side view (arm-plane section, home pose drawn) and top view."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figures = figures or reach_figures(desc)
    geometry = Geometry(desc)
    sec = section_path(desc)
    fig, (ax, ax_top) = plt.subplots(1, 2, figsize=(12, 5.5),
                                     gridspec_kw={'width_ratios': [1.3, 1]})
    ax.fill(sec[:, 0], sec[:, 1], color='tab:blue', alpha=0.25, label='tool point reachable')
    ax.plot(sec[:, 0], sec[:, 1], color='tab:blue', lw=1.2)
    # reach circles
    th = np.linspace(0, 2 * np.pi, 400)
    for rr, style in ((figures['max_reach_m'], '--'), (figures['min_reach_m'], ':')):
        ax.plot(rr * np.cos(th), rr * np.sin(th), 'k' + style, lw=0.7)
    ax.axvline(0.0, color='tab:red', lw=0.8, ls='-.', label='shoulder singularity (rho = 0)')
    # home configuration: O2, elbow O3, tool point; crank O5 -> O6 and coupler O6 -> O7
    f = geometry.frames(np.array(desc.home))
    pts = {k: f[k][:3, 3] for k in (2, 3, 6, 7)}
    tool = f['tool'][:3, 3]
    xs = [pts[2][0], pts[3][0], tool[0]]
    zs = [pts[2][2], pts[3][2], tool[2]]
    ax.plot(xs, zs, 'o-', color='k', lw=2.5, label='home: upper arm, forearm')
    ax.plot([pts[2][0], pts[6][0], pts[7][0], pts[3][0]],
            [pts[2][2], pts[6][2], pts[7][2], pts[3][2]], 'o-', color='tab:gray', lw=1.5,
            label='home: crank, coupler (parallelogram)')
    ax.set_xlabel('rho = horizontal distance in the arm plane (m)')
    ax.set_ylabel('z (m)')
    ax.set_aspect('equal')
    ax.grid(True, lw=0.3)
    ax.set_title('Arm-plane cross-section of the workspace')
    ax.legend(loc='lower left', fontsize=8)
    text = (f'reach {figures["min_reach_m"]:.4f} .. {figures["max_reach_m"]:.4f} m\n'
            f'height {figures["min_height_m"]:.4f} .. {figures["max_height_m"]:.4f} m\n'
            f'forward {figures["max_forward_m"]:.4f} m, behind {figures["max_backward_m"]:.4f} m'
            f'\nsection area {figures["section_area_m2"]:.4f} m^2')
    ax.text(0.98, 0.98, text, transform=ax.transAxes, ha='right', va='top', fontsize=8,
            bbox={'facecolor': 'white', 'alpha': 0.8, 'lw': 0.3})
    # top view: the section swept by joint1
    lo1, hi1 = desc.limits['joint1'].lower, desc.limits['joint1'].upper
    phi = np.linspace(lo1, hi1, 300)
    rmax, rmin_f = sec[:, 0].max(), max(sec[:, 0].min(), 0.0)
    ax_top.fill(np.r_[rmax * np.cos(phi), rmin_f * np.cos(phi[::-1])],
                np.r_[rmax * np.sin(phi), rmin_f * np.sin(phi[::-1])],
                color='tab:blue', alpha=0.25, label='joint1 sweep of rho >= 0')
    back = -sec[:, 0].min()
    if back > 0:
        ax_top.fill(np.r_[back * np.cos(phi + np.pi), np.zeros(1)],
                    np.r_[back * np.sin(phi + np.pi), np.zeros(1)], color='tab:orange',
                    alpha=0.3, label='reach behind the axis (rho < 0)')
    ax_top.plot([0, rmax * math.cos(lo1)], [0, rmax * math.sin(lo1)], 'k:', lw=0.7)
    ax_top.plot([0, rmax * math.cos(hi1)], [0, rmax * math.sin(hi1)], 'k:', lw=0.7)
    ax_top.set_aspect('equal')
    ax_top.grid(True, lw=0.3)
    ax_top.set_xlabel('x0 (m)')
    ax_top.set_ylabel('y0 (m)')
    ax_top.set_title(f'Top view: joint1 in [{math.degrees(lo1):.0f}, '
                     f'{math.degrees(hi1):.0f}] deg')
    ax_top.legend(loc='lower left', fontsize=8)
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m parabot_model.workspace',
                                     description='Reach figures and workspace cross-section.')
    parser.add_argument('--config', default=None, help='robot description (default: '
                        'config/parabot.yaml)')
    parser.add_argument('--out', default=None, help='PNG to write, e.g. docs/workspace.png')
    args = parser.parse_args(argv)
    if args.config is None:
        args.config = default_config_path()
    desc = load_description(args.config)
    print('computing reach figures (boundary of the feasible (theta2, theta5) polygon)...',
          file=sys.stderr)
    figures = reach_figures(desc)
    for key, value in figures.items():
        if key.endswith('_rad'):
            print(f'{key:18s} {value:.6f}  ({math.degrees(value):.1f} deg)')
        else:
            print(f'{key:18s} {value:.6f}')
    if args.out:
        path = plot(desc, args.out, figures)
        print(f'wrote {path}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
