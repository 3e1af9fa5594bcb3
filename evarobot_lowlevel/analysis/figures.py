"""PNG figures in the paper's spirit (Figs. 3-7) for one bag, and comparisons over several."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from evarobot_lowlevel.analysis.series import Estimate, spans  # noqa: E402

DPI = 110
MAX_POINTS = 4000  # a line with more samples is drawn through its min/max envelope (same picture, faster)


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """t, y thinned to at most max_points: the minimum and the maximum of each of max_points/2 buckets."""
    n = len(y)
    if n <= max_points:
        return t, y
    buckets = max_points // 2
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    starts, width = edges[:-1], np.diff(edges)
    pad = np.full((buckets, int(width.max())), np.nan)
    cols = np.arange(pad.shape[1])
    mask = cols[None, :] < width[:, None]
    pad[mask] = y[(starts[:, None] + cols[None, :])[mask]]
    i_min = starts + np.nanargmin(np.where(np.isnan(pad), np.inf, pad), axis=1)
    i_max = starts + np.nanargmax(np.where(np.isnan(pad), -np.inf, pad), axis=1)
    idx = np.sort(np.concatenate([i_min, i_max]))
    return t[idx], y[idx]


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, pil_kwargs={'compress_level': 1})  # fast zlib level: PNG encoding was a third
    plt.close(fig)
    return path


def _estimate(ax: plt.Axes, est: Estimate, label: str = 'estimate', color: str | None = None) -> None:
    line, = ax.plot(est.t_s, est.value, lw=1.0, label=label, color=color)
    if est.half_width is not None:
        ax.fill_between(est.t_s, est.value - est.half_width, est.value + est.half_width, alpha=0.2,
                        color=line.get_color(), label='95 % interval' if label == 'estimate' else None)
    if est.truth is not None:
        ax.plot(est.t_s, est.truth, 'k--', lw=1.0, label='truth' if label == 'estimate' else None)
    ax.set_ylabel(f'{est.name} ({est.unit})')
    ax.grid(alpha=0.3)


def _excitation_figure(wish: dict[str, np.ndarray], path: Path) -> Path:
    """The payload std against time, the spans the estimator asked for the excitation shaded."""
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(wish['t_s'], wish['payload_std_kg'], lw=1.0, label='payload std (estimator /diagnostics)')
    for i, (start, end) in enumerate(spans(wish['t_s'], wish['asked'])):
        ax.axvspan(start, end, color='C1', alpha=0.2, lw=0, label='excitation asked (wants_excitation)' if i == 0 else None)
    ax.set_xlabel('t (s)')
    ax.set_ylabel('payload std (kg)')
    finite = wish['payload_std_kg'][np.isfinite(wish['payload_std_kg'])]
    if finite.size and finite.min() > 0.0:
        ax.set_yscale('log')
    ax.grid(alpha=0.3)
    ax.legend(loc='best')
    ax.set_title('Payload standard deviation and the excitation')
    return _save(fig, path)


def bag_figures(series: dict[str, object], out: Path, prefix: str = '') -> list[Path]:
    """Write the figures the series allow into `out`; returns their paths."""
    paths: list[Path] = []
    ests: dict[str, Estimate] = series['estimates']  # type: ignore[assignment]
    pred = series['prediction_error']
    if pred is not None:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
        t = pred.t_ns / 1e9
        axes[0].plot(*envelope(t, pred.cols['v']), lw=0.8)
        axes[0].set_ylabel('e_v (m/s)')
        axes[1].plot(*envelope(t, pred.cols['w']), lw=0.8)
        axes[1].set_ylabel('e_w (rad/s)')
        axes[1].set_xlabel('t (s)')
        for ax in axes:
            ax.grid(alpha=0.3)
        axes[0].set_title('Prediction errors')
        paths.append(_save(fig, out / f'{prefix}prediction_error.png'))
    if 'payload_kg' in ests:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        _estimate(ax, ests['payload_kg'])
        ax.set_xlabel('t (s)')
        ax.set_title('Payload estimate')
        ax.legend(loc='best')
        paths.append(_save(fig, out / f'{prefix}payload.png'))
    wish = series.get('excitation')
    if wish is not None and wish['asked'] is not None:
        paths.append(_excitation_figure(wish, out / f'{prefix}payload_std.png'))
    inertia = [ests[k] for k in ('inertia_kg_m2', 'inertia_with_d_kg_m2') if k in ests]
    if inertia or 'd_m' in ests:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        for est, color in zip(inertia, ('C0', 'C1')):
            _estimate(axes[0], est, est.name, color)
        if inertia and inertia[0].truth is not None:
            axes[0].plot(inertia[0].t_s, inertia[0].truth, 'k--', lw=1.0, label='truth')
        axes[0].set_ylabel('J_t (kg m^2)')
        axes[0].legend(loc='best')
        axes[0].set_title('Inertia about the axle centre, and d')
        if 'd_m' in ests:
            _estimate(axes[1], ests['d_m'])
            axes[1].legend(loc='best')
        axes[1].set_xlabel('t (s)')
        paths.append(_save(fig, out / f'{prefix}inertia.png'))
    track = series['tracking']
    if track is not None:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.plot(track['ref_x'], track['ref_y'], 'k--', lw=1.0, label='reference')
        ax.plot(track['x'], track['y'], lw=1.0, label='robot')
        ax.set_aspect('equal', adjustable='datalim')
        ax.set_xlabel('x (m)')
        ax.set_ylabel('y (m)')
        ax.legend(loc='best')
        ax.grid(alpha=0.3)
        ax.set_title('Path')
        paths.append(_save(fig, out / f'{prefix}path.png'))
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(track['t_s'], 1e3 * track['error_m'], lw=1.0)
        ax.set_xlabel('t (s)')
        ax.set_ylabel('position error (mm)')
        ax.grid(alpha=0.3)
        ax.set_title('Tracking error')
        paths.append(_save(fig, out / f'{prefix}tracking_error.png'))
    volt = series['voltage']
    if volt is not None:
        fig, ax = plt.subplots(figsize=(7, 3))
        data = volt.cols['data']
        t = volt.t_ns / 1e9
        for k in range(data.shape[1]):
            ax.plot(*envelope(t, data[:, k]), lw=0.6, label=('left', 'right')[k] if k < 2 else f'wheel {k}')
        ax.set_xlabel('t (s)')
        ax.set_ylabel('voltage (V)')
        ax.legend(loc='best')
        ax.grid(alpha=0.3)
        ax.set_title('Wheel voltages')
        paths.append(_save(fig, out / f'{prefix}voltage.png'))
    return paths


def comparison_figures(labels: list[str], all_series: list[dict[str, object]], out: Path) -> list[Path]:
    """Overlay payload, J_t, tracking error and prediction error of several bags."""
    paths: list[Path] = []
    panels = [('payload', lambda s: s['estimates'].get('payload_kg')),
              ('inertia', lambda s: s['estimates'].get('inertia_kg_m2'))]
    for name, pick in panels:
        chosen = [(lab, pick(s)) for lab, s in zip(labels, all_series) if pick(s) is not None]
        if not chosen:
            continue
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for k, (lab, est) in enumerate(chosen):
            _estimate(ax, est, lab, f'C{k}')
            if est.truth is not None:
                ax.plot(est.t_s, est.truth, '--', color=f'C{k}', lw=0.8)
        ax.set_xlabel('t (s)')
        ax.legend(loc='best')
        ax.set_title(f'{chosen[0][1].name}: comparison (dashed: truth)')
        paths.append(_save(fig, out / f'compare_{name}.png'))
    tracks = [(lab, s['tracking']) for lab, s in zip(labels, all_series) if s['tracking'] is not None]
    if tracks:
        fig, ax = plt.subplots(figsize=(7, 3))
        for lab, tr in tracks:
            ax.plot(tr['t_s'], 1e3 * tr['error_m'], lw=1.0, label=lab)
        ax.set_xlabel('t (s)')
        ax.set_ylabel('position error (mm)')
        ax.legend(loc='best')
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / 'compare_tracking_error.png'))
    preds = [(lab, s['prediction_error']) for lab, s in zip(labels, all_series) if s['prediction_error'] is not None]
    if preds:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
        for lab, p in preds:
            axes[0].plot(*envelope(p.t_ns / 1e9, np.abs(p.cols['v'])), lw=0.7, label=lab)
            axes[1].plot(*envelope(p.t_ns / 1e9, np.abs(p.cols['w'])), lw=0.7, label=lab)
        axes[0].set_ylabel('|e_v| (m/s)')
        axes[1].set_ylabel('|e_w| (rad/s)')
        axes[1].set_xlabel('t (s)')
        axes[0].legend(loc='best')
        paths.append(_save(fig, out / 'compare_prediction_error.png'))
    return paths
