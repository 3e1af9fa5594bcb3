"""Tracking error of the PI alone against adaptive feedforward, when `evarobot analyze` gets bags of both.

A bag's feedforward mode comes from the controller's /diagnostics status (`evarobot_lowlevel/controller`,
key `feedforward`: published by controller_node when feedforward is on, and written by `evarobot sim`
into every sim bag from its controller.feedforward setting); a bag without it is taken from its folder
name when that names a mode (`...adaptive...`, `...nominal...`), else as the PI alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.analysis.series import tracking

CONTROLLER_STATUS = contract.CONTROLLER_DIAGNOSTIC_NAME
TOPICS = ('/reference/pose', '/ground_truth', '/odom')
WINDOW_S = 5.0


def feedforward_mode(diagnostics_raw: Sequence[bytes], name: str) -> str:
    """none, nominal or adaptive: from the controller status, else the bag's name, else none."""
    ts = contract.typestore()
    for raw in diagnostics_raw:
        msg = ts.deserialize_cdr(bytes(raw), 'diagnostic_msgs/msg/DiagnosticArray')
        for status in msg.status:
            if contract.is_status_of(status.name, contract.CONTROLLER_NODE):
                values = {kv.key: kv.value for kv in status.values}
                if values.get('feedforward') in ('none', 'nominal', 'adaptive'):
                    return values['feedforward']
    lowered = name.lower()
    for mode in ('adaptive', 'nominal'):
        if mode in lowered:
            return mode
    return 'none'


def window_rms(t_s: np.ndarray, error_m: np.ndarray, window_s: float = WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """(window centres, RMS) over consecutive windows of `window_s`."""
    if len(t_s) == 0:
        return np.zeros(0), np.zeros(0)
    index = np.floor((t_s - t_s[0]) / window_s).astype(int)
    full = int(index.max())  # the last, partial window is left out
    centres = t_s[0] + (np.arange(full) + 0.5) * window_s
    rms = np.array([np.sqrt(np.mean(error_m[index == i] ** 2)) for i in range(full)])
    return centres, rms


def compare_tracking(bags: Sequence[str | Path], labels: Sequence[str], out: Path) -> dict[str, object] | None:
    """Figure `tracking_pi_vs_adaptive.png` and its numbers, or None without bags of both kinds."""
    runs = []
    for path, label in zip(bags, labels):
        bag = read_bag(path, topics=TOPICS, raw_topics=('/diagnostics',))
        diag = bag.topics.get('/diagnostics')
        mode = feedforward_mode(diag.raw or [] if diag is not None else [], Path(path).name)
        track, _ = tracking(bag)
        if track is not None and len(track['t_s']):
            runs.append((label, mode, track))
    modes = {mode for _, mode, _ in runs}
    if 'none' not in modes or 'adaptive' not in modes:
        return None
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_w) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    numbers: dict[str, object] = {}
    for k, (label, mode, track) in enumerate(runs):
        err = track['error_m']
        rms = float(np.sqrt(np.mean(err**2)))
        centres, win = window_rms(track['t_s'], err)
        name = 'PI alone' if mode == 'none' else f'{mode} feedforward'
        ax_t.plot(track['t_s'], 1e3 * err, lw=1.0, color=f'C{k}', label=f'{label}: {name}, RMS {1e3 * rms:.2f} mm')
        ax_w.step(centres, 1e3 * win, where='mid', color=f'C{k}', label=label)
        numbers[label] = {'feedforward': mode, 'tracking_rms_m': rms,
                          'window_rms_m': [float(v) for v in win], 'window_s': WINDOW_S}
    ax_t.set_ylabel('position error (mm)')
    ax_t.set_title('tracking error: PI alone against adaptive feedforward')
    ax_t.legend(loc='best', fontsize=8)
    ax_t.grid(alpha=0.3)
    ax_w.set_ylabel(f'RMS per {WINDOW_S:.0f} s (mm)')
    ax_w.set_xlabel('t (s)')
    ax_w.grid(alpha=0.3)
    fig.tight_layout()
    path = out / 'tracking_pi_vs_adaptive.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {'figure': path.name, 'runs': numbers}
