"""The residuals before and after calibration as one PNG (the style of analysis/figures.py)."""

from __future__ import annotations

from pathlib import Path

from evarobot_lowlevel.calibration.fit import Calibration

SOFTWARE = 'evarobot calibrate'  # the PNG's Software text: how --overwrite knows a figure of ours


def residual_figure(cal: Calibration, path: str | Path) -> Path:
    """Armature voltage, wheel torque and odometry residuals before and after; the panels the fits allow."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from evarobot_lowlevel.analysis.figures import DPI, envelope

    panels = []
    if cal.armature:
        panels.append(('armature voltage residual (V)', [(f.wheel, f.time_s, f.residual_before_v, f.residual_after_v)
                                                         for f in cal.armature]))
    if cal.torque:
        unit = 'wheel torque residual (N m)'
        panels.append((unit, [(f.wheel, f.time_s, f.residual_before_nm, f.residual_after_nm) for f in cal.torque]))
    if cal.geometry:
        g = cal.geometry
        panels.append(('odometry position error (m)', [('both', g.time_s, g.error_before_m, g.error_after_m)]))
    fig, axes = plt.subplots(max(len(panels), 1), 1, figsize=(9, 2.8 * max(len(panels), 1)), squeeze=False)
    for ax, (label, series) in zip(axes[:, 0], panels):
        for wheel, t, before, after in series:
            tb, yb = envelope(t, before)
            ta, ya = envelope(t, after)
            ax.plot(tb, yb, lw=0.6, alpha=0.6, label=f'{wheel}: model (before)')
            ax.plot(ta, ya, lw=0.6, label=f'{wheel}: calibrated (after)')
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel('time (s)')
    fig.suptitle(f'evarobot calibrate: residuals before and after ({len(cal.bags)} bag(s))')
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=DPI, pil_kwargs={'compress_level': 1}, metadata={'Software': SOFTWARE})
    plt.close(fig)
    return path
