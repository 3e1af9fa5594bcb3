"""How much the data tell of the payload (issue 8): which extra information would narrow the robust estimate.

Offline, in numpy, on the v-equation of the robust estimator (20 ms blocks, docs/model.md):
    dv/dt = c_v v + c_d (-w^2) + c_m tau_sum,   m_eff = 1 / (r c_m)
1. Steady payload, all data up to T: the reference instruments (v_ref, -w_ref^2, dv_ref/dt) against 2SLS
   with the regressors one block back as extra instruments (the closed loop's own excitation).
2. A window of W s after 30 s, as a candidate after a change sees it: free, with the payload-independent
   friction ratio c_v / c_m known from the data before 30 s, and with c_d known as well.
Prints the spread of the payload estimate over seeds (after removing the common offset of m_eff).
"""

from __future__ import annotations

import sys

import numpy as np

from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

SEEDS = 20
SEED0 = 7000
BLOCK = 20  # control periods per block
CASES = {'default': {}, 'std 0.1 N m': {'disturbance.std_nm': 0.1}, 'held 200 ms': {'disturbance.sample_time_s': 0.2}}


def blocks(sc: Scenario) -> tuple[np.ndarray, ...]:
    """Block times, y = dv/dt, regressors and reference instruments of the v-equation."""
    log = simulate(sc)
    r, sep, h = sc.robot.wheel_radius_m, sc.robot.wheel_separation_m, log.period_s
    vel, eff = log.joint_vel_rad_s, log.joint_effort_nm
    v, w = 0.5 * r * (vel[:, 1] + vel[:, 0]), r * (vel[:, 1] - vel[:, 0]) / sep
    tau, vr, wr = eff[:, 1] + eff[:, 0], log.cmd_vel[:, 0], log.cmd_vel[:, 1]
    m = (len(v) - 1) // BLOCK

    def mean(x: np.ndarray) -> np.ndarray:  # trapezoid mean over each block
        return (0.5 * (x[:-1] + x[1:]))[: m * BLOCK].reshape(m, BLOCK).mean(1)

    y = np.diff(v[:: BLOCK][: m + 1]) / (BLOCK * h)
    phi = np.stack([mean(v), -mean(w * w), mean(tau)], 1)
    z = np.stack([mean(vr), -mean(wr * wr), np.diff(vr[:: BLOCK][: m + 1]) / (BLOCK * h)], 1)
    return (np.arange(1, m + 1) * BLOCK * h, y, phi, z, r)


def gmm(y: np.ndarray, phi: np.ndarray, z: np.ndarray, constraint: np.ndarray | None = None) -> np.ndarray:
    """2SLS theta; with `constraint` T (3 x k): theta = T beta."""
    x = phi if constraint is None else phi @ constraint
    weight = np.linalg.pinv(z.T @ z)
    a = x.T @ z @ weight @ z.T
    beta = np.linalg.solve(a @ x, a @ y)
    return beta if constraint is None else constraint @ beta


def main() -> int:
    """Print the two tables."""
    print(f'== information in the v-equation, {SEEDS} seeds, payloads 0-10 kg: spread of the payload (kg) ==')
    print('| case | estimate | std | worst |')
    print('|---|---|---|---|')
    for case, overrides in CASES.items():
        rows = []
        for i in range(SEEDS):
            payload = 10.0 * (i % 11) / 10
            t, y, phi, z, r = blocks(Scenario().with_overrides(
                {**overrides, 'payload.mass_kg': payload, 'disturbance.seed': SEED0 + i}))
            old = t <= 30.0
            full = gmm(y[old], phi[old], z[old])
            friction = np.array([[full[0] / full[2], 0.0], [0.0, 1.0], [1.0, 0.0]])
            both = np.array([[full[0] / full[2]], [full[1] / full[2]], [1.0]])
            row = [payload]
            for end in (20.0, 60.0):
                k = t <= end
                row.append(gmm(y[k], phi[k], z[k])[2])
                lagged = np.hstack([z[1:], phi[:-1]])
                row.append(gmm(y[1:][k[1:]], phi[1:][k[1:]], lagged[k[1:]])[2])
            for width in (5.0, 10.0):
                k = (t > 30.0) & (t <= 30.0 + width)
                row += [gmm(y[k], phi[k], z[k])[2], gmm(y[k], phi[k], z[k], friction)[2],
                        gmm(y[k], phi[k], z[k], both)[2]]
            rows.append(row)
        a = np.array(rows)
        names = ['reference IV, 0-20 s', 'with lagged regressors, 0-20 s', 'reference IV, 0-60 s',
                 'with lagged regressors, 0-60 s', '30-35 s free', '30-35 s friction ratio known',
                 '30-35 s friction ratio and c_d known', '30-40 s free', '30-40 s friction ratio known',
                 '30-40 s friction ratio and c_d known']
        for j, name in enumerate(names):
            mass = 1.0 / (r * a[:, j + 1])
            err = mass - a[:, 0]
            err -= np.median(err)  # the common offset: robot and reflected rotor
            print(f'| {case} | {name} | {err.std():.2f} | {np.abs(err).max():.2f} |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
