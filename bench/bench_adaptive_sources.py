"""Which parameter and which seconds make adaptive feedforward's tracking error, per seed (issue 9).

The streaming loop (plant, WheelController, Estimator as the live graph wires them), with the adaptive
model overridden over a time window by the true value of one quantity, or by the estimator's own m d at
full weight. Prints the tracking RMS (mm) per case and seed:

    .venv/bin/python bench/bench_adaptive_sources.py --period 45 --payload 10 --seeds 71,57 \
        md md@0:2 md@2:6 md@6: est_md@1: m@0:6 j@0:6

Cases: `md` (true m d), `m` (true payload), `j` (true J_t), `est_md` (the estimator's m d, unweighed),
each with an optional `@T0:T1` window in seconds (open end allowed; default the whole run).
"""

from __future__ import annotations

import argparse

import numpy as np

from evarobot_lowlevel.control import feedforward as ff
from evarobot_lowlevel.control import kernels as ck
from evarobot_lowlevel.control.controller import WheelController, initial_controller_state
from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.dynamics import steady_state_voltages
from evarobot_lowlevel.model.plant import Plant, initial_state
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.trajectory.scaling import scaled_trajectory

QUANTITIES = ('md', 'm', 'j', 'est_md')


def parse_case(text: str) -> tuple[str, float, float]:
    """'md@2:6' -> ('md', 2.0, 6.0); an open end is infinite."""
    name, _, window = text.partition('@')
    if name not in QUANTITIES:
        raise SystemExit(f'case {text!r}: quantity must be one of {", ".join(QUANTITIES)}')
    start, _, stop = (window or '0:').partition(':')
    return name, float(start or 0.0), float(stop) if stop else np.inf


def tracking_rms(overrides: dict[str, object], case: tuple[str, float, float] | None) -> float:
    """Tracking RMS (m) of one run, the adaptive model overridden by `case` inside its window."""
    sc = Scenario().with_overrides(overrides)
    pp = sc.plant()
    truth = pp.mass_properties()
    traj, _ = scaled_trajectory(sc)
    x0, y0, yaw0, v0, w0 = traj.at(0.0)
    plant = Plant(pp, initial_state(pp, x0, y0, yaw0, v0, w0))
    cp = sc.controller_params()
    ctrl = WheelController(cp, initial_controller_state(cp, v0, w0, steady_state_voltages(v0, w0, pp.body())))
    est = Estimator(sc.estimator, sc.estimator_model())
    period = sc.sim.control_period_s
    steps = int(round(sc.sim.duration_s / period))
    every = max(1, int(round(1.0 / (sc.estimator.publish_rate_hz * period))))
    diag_every = max(1, int(round(1.0 / period)))
    sumsq = 0.0
    for k in range(steps + 1):
        x_ref, y_ref, _, v_ref, w_ref = traj.at(k * period)
        m = plant.meas
        est.update(m[mk.MEAS_VEL_L], m[mk.MEAS_VEL_R], m[mk.MEAS_EFF_L], m[mk.MEAS_EFF_R], v_ref, w_ref)
        sumsq += (plant.state[0] - x_ref) ** 2 + (plant.state[1] - y_ref) ** 2
        if k < steps:
            e_r, e_l, _, _ = ctrl.step(v_ref, w_ref, m[mk.MEAS_VEL_R], m[mk.MEAS_VEL_L])
            plant.step(e_l, e_r)
        if k % every:
            continue
        e = est.estimate()
        ctrl.estimate(e.payload_kg, e.inertia_kg_m2, e.d_m, every * period if k > 0 else 0.0)
        if k % diag_every == 0:
            ctrl.estimate_health(e.mass_std_kg, e.inertia_std_kg_m2, e.d_std_m, e.excitation, e.changes,
                                 sc.estimator.mode == 'paper')
        if case is not None and case[1] <= k * period < case[2]:
            cs = ctrl.state
            if case[0] == 'md':
                cs[ck.CS_MD] = truth.mass_kg * -truth.com_x_m
            elif case[0] == 'est_md':
                cs[ck.CS_MD] = e.mass_kg * e.d_m
            elif case[0] == 'm':
                cs[ck.CS_MEFF] = truth.mass_kg + ctrl.fac[ff.FAC_EXTRA_M]
            else:
                cs[ck.CS_JEFF] = truth.inertia_p_kg_m2 + ctrl.fac[ff.FAC_EXTRA_J]
    return float(np.sqrt(sumsq / (steps + 1)))


def main() -> None:
    """One line per seed: adaptive as it is, then each case."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--period', type=float, default=60.0, help='eight period (s)')
    parser.add_argument('--payload', type=float, default=10.0, help='payload (kg), 0.1 m behind the axle')
    parser.add_argument('--seeds', default='0', help='comma-separated disturbance seeds')
    parser.add_argument('cases', nargs='*', help='QUANTITY[@T0:T1]')
    args = parser.parse_args()
    cases = [parse_case(c) for c in args.cases]
    for seed in (int(s) for s in args.seeds.split(',')):
        ov = {'controller.feedforward': 'adaptive', 'payload.mass_kg': args.payload, 'payload.com_x_m': -0.1,
              'trajectory.period_s': args.period, 'disturbance.seed': seed}
        cells = [f'none {1e3 * tracking_rms({**ov, "controller.feedforward": "none"}, None):.2f}',
                 f'adaptive {1e3 * tracking_rms(ov, None):.2f}']
        cells += [f'{text} {1e3 * tracking_rms(ov, case):.2f}' for text, case in zip(args.cases, cases)]
        print(f'seed {seed}: ' + ', '.join(cells), flush=True)


if __name__ == '__main__':
    main()
