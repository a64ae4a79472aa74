"""
The plots of a demo run: torques, velocities, tracking error over time (cf. Fig. 4.8).

One PNG per quantity, the moves shaded by profile, the limits dashed; matplotlib with the Agg
backend (no display needed).
"""

from pathlib import Path

from .demo_analysis import Run, Series


def plot(series: Series, motors, run: Run, out_dir):
    """Write torques.png, velocities.png, tracking_error.png into out_dir; return the paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    colors = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red')
    shade = {'quintic': '#f2f2f2', 'jerk_limited': '#e3ecf7', 'time_optimal': '#f7ece3'}
    err = (series.q_ref - series.q) * 1e3
    panels = [
        ('torques.png', series.tau, 'motor torque (N.m)', 'torque_limit_nm',
         'Motor torques, pick-and-place cycle (dynamic simulation)'),
        ('velocities.png', series.qd, 'joint velocity (rad/s)', 'velocity_limit_rad_s',
         'Motor joint velocities'),
        ('tracking_error.png', err, 'reference - state (mrad)', None,
         'Tracking error (reference minus simulated state)'),
    ]
    written = []
    for name, data, ylabel, limit_attr, title in panels:
        fig, ax = plt.subplots(figsize=(10, 4.2), dpi=100)
        for m in run.moves:
            a = (m.start_ns - series.t0_ns) / 1e9
            b = (m.end_ns - series.t0_ns) / 1e9
            ax.axvspan(a, b, color=shade[m.profile], lw=0)
        for j, m in enumerate(motors):
            ax.plot(series.t_s, data[:, j], color=colors[j], lw=1.0, label=m.joint)
            if limit_attr:
                lim = getattr(m, limit_attr)
                for sign in (1, -1):
                    ax.axhline(sign * lim, color=colors[j], lw=0.8, ls='--', alpha=0.6)
        ax.set_xlabel('time (s)')
        ax.set_ylabel(ylabel)
        ax.set_title(title + ' — grey: quintic, blue: jerk-limited')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', ncol=4, fontsize=8)
        fig.tight_layout()
        path = Path(out_dir) / name
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written
