"""How fast any detector can find a 1 kg payload change in the v-equation's 20 ms blocks (issue 8).

Offline, in numpy, on the blocks of `bench_robust_information.blocks` (the default eight, 60 s runs):
    y = dv/dt,  phi = [v, -w^2, tau_sum],  z = [v_ref, -w_ref^2, dv_ref/dt],  y = phi theta,  m_eff = 1 / (r c_m)
Statistics (windows are sets of blocks in (a, b]; cumulative sums make every window an O(1) difference):
* reference at tau: exactly identified IV on (0, tau]: theta_pre, s2 = SSR / (n - 3), V = cov(theta_pre) / s2.
* post window (tau, t]: 2SLS with theta = T beta, T = theta_pre / c_m,pre (c_v/c_m and c_d/c_m carried, only c_m free):
  g = Z'Phi T, b = g'(Z'Z)^-1 Z'y / g'(Z'Z)^-1 g.
* Wald S(t, tau) = (b - c_m,pre)^2 / (s2 (1 / g'(Z'Z)^-1 g + V_33)), no per-run Newey-West factor (for all three
  detectors; the offline study's rectL had one: on its data rect9 is the same without it, rect7 finds 69 % for 65 %).
* glr: max of S(t, tau) over tau on the 0.5 s grid with t - tau in [2, 10] s; rectL: S(t, t - L), L = 9, 7 s.
* evaluated every 0.1 s for t in [20, 60] s; an alarm needs the statistic over the threshold at every point for
  0.5 s (6 points). Threshold: the 99th percentile, over steady runs, of the run's maximum (1 false alarm per
  100 runs of 60 s). A detection is the first alarm after the change; alarms before it are counted apart.
* payload at t_c + 10 s: b on (tau_hat, t_c + 10] with T from (0, tau_hat], tau_hat the argmax tau at the alarm
  (t - L for rectL); payload = 1 / (r b) - nominal m_eff. No alarm by t_c + 10 s counts as a failure.
* oracle: the same estimate with tau_hat = t_c (the change time known).
Seeds: steady runs seed0 + i (payload 10 (i mod 11) / 10 kg); +1 kg seed0 + 1000 + i, -1 kg seed0 + 2000 + i,
base payload U(1, 9) kg from default_rng(first seed), change at 20, 25, 30, 35 s in turn.
The 99th percentile over 1000 maxima (the default) is about the 10th largest; with `--null 300` it is about the 3rd
and the thresholds are rough (a share moves by a few %, rect9's most). The defaults take about 70 s.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Iterator

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_robust_information import blocks, gmm  # noqa: E402  (the same folder)

from evarobot_lowlevel.sim.params import Scenario  # noqa: E402

CASES = {'default': {}, 'std0.1': {'disturbance.std_nm': 0.1}}
CHANGE_TIMES_S = (20.0, 25.0, 30.0, 35.0)
STEP_KG = 1.0
PER_TICK = 5  # blocks per 0.1 s tick; all times below are integer ticks of 0.1 s
T_EVAL = np.arange(200, 601)  # 20-60 s
TAU_STEP, OFF_LO, OFF_HI = 5, 20, 100  # glr: tau on the 0.5 s grid, t - tau in [2, 10] s
HOLD = 5  # 0.5 s: the current and the 5 previous points
LEVEL = 99.0  # percentile of the null maxima: 1 false alarm per 100 runs
DETECTORS = ('glr', 'rect9', 'rect7')


def sums(y: np.ndarray, phi: np.ndarray, z: np.ndarray) -> dict[str, np.ndarray]:
    """Cumulative sums over the blocks, with a zero row first (window (a, b] is C[b] - C[a])."""
    c = lambda a: np.concatenate([np.zeros((1,) + a.shape[1:]), np.cumsum(a, 0)])  # noqa: E731
    return {'ZZ': c(z[:, :, None] * z[:, None, :]), 'ZP': c(z[:, :, None] * phi[:, None, :]), 'Zy': c(z * y[:, None]),
            'PP': c(phi[:, :, None] * phi[:, None, :]), 'Py': c(phi * y[:, None]), 'yy': c(y * y),
            'n': np.arange(len(y) + 1, dtype=float)}


def reference(C: dict[str, np.ndarray], tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IV on (0, tau] (tau in ticks): theta, s2 and cov / s2, for every tau."""
    W = {k: v[tau * PER_TICK] for k, v in C.items()}
    th = np.linalg.solve(W['ZP'], W['Zy'][..., None])[..., 0]
    ssr = W['yy'] - 2 * np.einsum('...i,...i', th, W['Py']) + np.einsum('...i,...ij,...j', th, W['PP'], th)
    ai = np.linalg.inv(W['ZP'])
    return th, ssr / (W['n'] - 3), ai @ W['ZZ'] @ np.swapaxes(ai, -1, -2)


def wald(C: dict[str, np.ndarray], ref: tuple[np.ndarray, ...], tau: np.ndarray, t: np.ndarray) -> np.ndarray:
    """S(t, tau) for arrays of ticks; `ref` is reference() on every tick 0..600."""
    th, s2, V = (a[tau] for a in ref)
    W = {k: C[k][t * PER_TICK] - C[k][tau * PER_TICK] for k in ('ZZ', 'ZP', 'Zy')}
    g = np.einsum('...ij,...j', W['ZP'], th / th[..., 2:3])
    q = np.linalg.solve(W['ZZ'], g[..., None])[..., 0]
    qg = np.einsum('...i,...i', q, g)
    d = np.einsum('...i,...i', q, W['Zy']) / qg - th[..., 2]
    return d * d / (s2 * (1.0 / qg + V[..., 2, 2]))


def held(g: np.ndarray) -> np.ndarray:
    """Minimum over the current and HOLD previous points (-inf before that)."""
    m = np.lib.stride_tricks.sliding_window_view(g, HOLD + 1).min(1)
    return np.concatenate([np.full(HOLD, -np.inf), m])


def detectors(y: np.ndarray, phi: np.ndarray, z: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per detector: the held statistic at T_EVAL and the tau (ticks) it points at."""
    C = sums(y, phi, z)
    ref = reference(C, np.maximum(np.arange(T_EVAL[-1] + 1), 10))  # < 1 s clamped; taus used are >= 10 s
    top = (T_EVAL - OFF_LO) // TAU_STEP * TAU_STEP  # latest tau on the grid
    tau = top[:, None] - TAU_STEP * np.arange((OFF_HI - OFF_LO) // TAU_STEP + 1)[None, :]
    S = np.where(T_EVAL[:, None] - tau <= OFF_HI, wald(C, ref, tau, T_EVAL[:, None] + 0 * tau), -np.inf)
    j = np.argmax(S, 1)
    rows = np.arange(len(T_EVAL))
    out = {'glr': (held(S[rows, j]), tau[rows, j])}
    for L in (9, 7):
        tl = T_EVAL - 10 * L
        out[f'rect{L}'] = (held(wald(C, ref, tl, T_EVAL)), tl)
    return out


def payload_error(t: np.ndarray, y: np.ndarray, phi: np.ndarray, z: np.ndarray, r: float, nominal: float,
                  tau_s: float, end_s: float, truth: float) -> float:
    """Payload from (tau, end] with c_v/c_m, c_d/c_m carried from (0, tau], minus the truth (kg)."""
    old, new = t <= tau_s + 1e-9, (t > tau_s + 1e-9) & (t <= end_s + 1e-9)
    pre = gmm(y[old], phi[old], z[old])
    c_m = gmm(y[new], phi[new], z[new], (pre / pre[2])[:, None])[2]
    return float(1.0 / (r * c_m) - nominal - truth)


def runs(case: str, specs: list[tuple[float, float, float | None, int]]) -> Iterator[tuple]:
    """Yield (blocks, r, spec) for (payload, payload after, change time or None, seed) specs."""
    for m0, m1, tc, seed in specs:
        o = {**CASES[case], 'payload.mass_kg': m0, 'disturbance.seed': seed}
        if tc is not None:
            o['payload.changes'] = f'{tc}:{m1}'
        t, y, phi, z, r = blocks(Scenario().with_overrides(o))
        yield (t, y, phi, z), r, (m0, m1, tc, seed)


def change_specs(step: float, n: int, seed0: int) -> list[tuple[float, float, float, int]]:
    """n runs: base U(1, 9) kg from default_rng(seed0), +step at CHANGE_TIMES_S in turn, seeds seed0 + i."""
    base = np.round(np.random.default_rng(seed0).uniform(1.0, 9.0, n), 2)
    return [(float(b), float(b + step), CHANGE_TIMES_S[i % 4], seed0 + i) for i, b in enumerate(base)]


def fmt(v: float) -> str:
    """Seconds, or 'never'."""
    return f'{v:.1f}' if np.isfinite(v) else 'never'


def main(argv: list[str] | None = None) -> int:
    """Print the oracle and detector tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--null', type=int, default=1000, help='steady runs for the thresholds (default %(default)s)')
    ap.add_argument('--changes', type=int, default=200, help='change runs per direction (default %(default)s)')
    ap.add_argument('--seed0', type=int, default=7000,
                    help='first steady seed; the changes use +1000 and +2000 (default %(default)s)')
    ap.add_argument('--case', choices=tuple(CASES), default='default')
    args = ap.parse_args(argv)
    if max(args.null, args.changes) > 1000:
        ap.error('--null and --changes must be <= 1000 (the seed sets would overlap)')
    start = time.perf_counter()
    nominal = Scenario().estimator_model().nominal_mass_eff_kg

    null = {k: [] for k in DETECTORS}
    specs = [(10.0 * (i % 11) / 10, 0.0, None, args.seed0 + i) for i in range(args.null)]
    for (t, y, phi, z), r, _ in runs(args.case, specs):
        for k, (g, _) in detectors(y, phi, z).items():
            null[k].append(g.max())
    thr = {k: float(np.percentile(v, LEVEL)) for k, v in null.items()}
    t_null = time.perf_counter() - start

    rows = {k: [] for k in DETECTORS}  # step, pre-change alarm, delay (s), error at +10 s (kg)
    oracle = []  # step, error
    for step, seed in ((STEP_KG, args.seed0 + 1000), (-STEP_KG, args.seed0 + 2000)):
        for (t, y, phi, z), r, (m0, m1, tc, _) in runs(args.case, change_specs(step, args.changes, seed)):
            tc10, end = int(round(10 * tc)), tc + 10.0
            oracle.append((step, payload_error(t, y, phi, z, r, nominal, tc, end, m1)))
            for k, (g, tau) in detectors(y, phi, z).items():
                alarm = g > thr[k]
                pre = bool(np.any(alarm & (T_EVAL < tc10)))
                after = np.nonzero(alarm & (T_EVAL > tc10))[0]
                delay, err = np.inf, np.nan
                if len(after):
                    delay = (T_EVAL[after[0]] - tc10) / 10
                    if delay <= 10.0:
                        err = payload_error(t, y, phi, z, r, nominal, tau[after[0]] / 10, end, m1)
                rows[k].append((step, pre, delay, err))

    seeds = (f'steady seeds {args.seed0}-{args.seed0 + args.null - 1}; +1 kg {args.seed0 + 1000}-'
             f'{args.seed0 + 999 + args.changes}, -1 kg {args.seed0 + 2000}-{args.seed0 + 1999 + args.changes}')
    print(f'== payload change detection, v-equation, case {args.case}: {args.null} steady runs, '
          f'{args.changes} runs per direction ({seeds}) ==')
    print()
    print('Oracle: change time known, data (t_c, t_c + 10 s], c_v/c_m and c_d/c_m carried from (0, t_c]')
    print()
    print('| change | runs | payload error std (kg) | median (kg) | within ±0.5 kg at +10 s |')
    print('|---|---|---|---|---|')
    o = np.array(oracle)
    for name, sel in (('+1 kg', o[:, 0] > 0), ('-1 kg', o[:, 0] < 0), ('±1 kg', o[:, 0] != 0)):
        e = o[sel, 1]
        print(f'| {name} | {len(e)} | {e.std():.3f} | {np.median(e):+.3f} | '
              f'{np.mean(np.abs(e) <= 0.5):.3f} |')
    print()
    print(f'Detectors, ±1 kg ({2 * args.changes} runs), threshold = {LEVEL:g}th percentile of {args.null} steady '
          f'run maxima over 20-60 s (1 false alarm per 100 runs), held 0.5 s')
    print()
    print('| detector | threshold | pre-change alarms | delay median (s) | <=5 s | <=7 s | <=10 s | +1 / -1 <=10 s '
          '| within ±0.5 kg at +10 s |')
    print('|---|---|---|---|---|---|---|---|---|')
    for k in DETECTORS:
        a = np.array(rows[k], dtype=float)
        dl, up = a[:, 2], a[:, 0] > 0
        ok = np.abs(np.nan_to_num(a[:, 3], nan=np.inf)) <= 0.5
        print(f'| {k} | {thr[k]:.2f} | {a[:, 1].mean():.3f} | {fmt(np.percentile(dl, 50, method="nearest"))} | '
              f'{np.mean(dl <= 5):.2f} | {np.mean(dl <= 7):.2f} | {np.mean(dl <= 10):.2f} | '
              f'{np.mean(dl[up] <= 10):.2f} / {np.mean(dl[~up] <= 10):.2f} | {ok.mean():.2f} |')
    total = time.perf_counter() - start
    print()
    print(f'({total:.1f} s in all, {t_null:.1f} s of it for the steady runs; simulation included)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
