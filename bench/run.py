"""Benchmarks of the core (issue: speed targets). Prints figures and ratios measured in this run.

- the 60 s paper scenario with estimator, warm (numba compiled once before timing);
- the same closed loop in python-control 0.10 (nlsys + input_output_response), timed beside it;
- batch mode robot-steps/s for Monte Carlo studies;
- robust vs paper estimator on payloads 0, 5, 10 kg x 5 seeds under the default disturbance.
Then the bag and graph benchmarks, where present.
"""

from __future__ import annotations

import json
import os
import runpy
import subprocess
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from evarobot_lowlevel.model.dynamics import derivatives, steady_state_voltages
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.trajectory import Trajectory

HERE = Path(__file__).resolve().parent


def timed(func, repeats: int = 5) -> float:
    """Median wall time of `repeats` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def python_control_time(duration_s: float) -> float:
    """Same plant + PI (continuous integrator) + eight reference as a python-control nlsys."""
    import control

    scenario = Scenario().with_overrides({'disturbance.std_nm': 0.0})
    body = scenario.plant().body()
    traj = Trajectory(scenario.trajectory)
    r, sep = body.r, body.sep
    kp, ki = scenario.controller.kp_right_v_s_per_rad, scenario.controller.ki_right_v_per_rad
    supply = scenario.motor.supply_voltage_v

    def update(t, x, u, params):
        _, _, _, v_ref, w_ref = traj.at(t)
        ref_r, ref_l = (v_ref + sep * w_ref / 2) / r, (v_ref - sep * w_ref / 2) / r
        w_r, w_l = (x[3] + sep * x[4] / 2) / r, (x[3] - sep * x[4] / 2) / r
        e_r, e_l = ref_r - w_r, ref_l - w_l
        volts = (np.clip(kp * e_r + ki * x[9], -supply, supply), np.clip(kp * e_l + ki * x[10], -supply, supply))
        return np.concatenate([derivatives(x[:9], volts, (0.0, 0.0), body), [e_r, e_l]])

    x0, y0, yaw0, v0, w0 = traj.initial()
    e0 = steady_state_voltages(v0, w0, body)
    from evarobot_lowlevel.model.dynamics import steady_state_currents
    i_r, i_l = steady_state_currents(v0, w0, body)
    state0 = [x0, y0, yaw0, v0, w0, i_r, i_l, 0.0, 0.0, e0[0] / ki, e0[1] / ki]
    system = control.nlsys(update, None, states=11, inputs=0, outputs=11, name='evarobot')
    times = np.arange(0.0, duration_s + 1e-9, 1e-3)
    start = time.perf_counter()
    control.input_output_response(system, times, 0, state0, solve_ivp_method='RK45')
    return time.perf_counter() - start


def batch_inlining(robots: int = 16, pairs: int = 4) -> None:
    """Batch mode's prange body three ways, alternated, CPU time of one thread (robust to the machine's
    load): calling `simulate_robot` per robot (the loop inlined there with its logs empty: now), calling
    `simulate` per robot with empty logs passed in, and the loop inlined into the prange body itself (until
    its parallel compile was cut). The two local variants are compiled here (not cached, a minute or two)."""
    from evarobot_lowlevel import _jit
    from evarobot_lowlevel.sim import batch as sb
    from evarobot_lowlevel.sim import kernel as sk

    if not _jit.ENABLED:
        return
    import numba

    @numba.njit(parallel=True, fastmath=_jit.FASTMATH, nogil=True)  # as simulate_batch, not cached (local)
    def called(n_steps, pcs, change_steps, cc, lc, tc, dist, dist_sample_s, state, meas, ds, cs, jc, jitter, mode,
               gamma, ps, bs, esv, esw, rc, est_every, est_log, summary, fa, fac, em):  # noqa: ANN001
        empty, empty_js = np.zeros((0, sk.L_SIZE)), np.zeros((0, sk.J_SIZE))
        for i in numba.prange(state.shape[0]):
            loop = np.zeros(sk.LP_SIZE)
            sk.init_loop(loop, n_steps, change_steps[i], state[i], meas[i], dist_sample_s, jc)
            sk.simulate(n_steps, 0, n_steps + 1, pcs[i], change_steps[i], cc, lc, tc, dist[i], dist_sample_s,
                        state[i], meas[i], ds[i], cs[i], jc, jitter[i], mode, gamma, ps[i], bs[i], esv[i], esw[i], rc,
                        est_every, est_log[i], empty, empty_js, summary[i], fa[i], fac, em, loop)

    @numba.njit(parallel=True, fastmath=_jit.FASTMATH, nogil=True)
    def inlined(n_steps, pcs, change_steps, cc, lc, tc, dist, dist_sample_s, state, meas, ds, cs, jc, jitter, mode,
                gamma, ps, bs, esv, esw, rc, est_every, est_log, summary, fa, fac, em):  # noqa: ANN001
        empty, empty_js = np.zeros((0, sk.L_SIZE)), np.zeros((0, sk.J_SIZE))
        for i in numba.prange(state.shape[0]):
            loop = np.zeros(sk.LP_SIZE)
            sk.init_loop(loop, n_steps, change_steps[i], state[i], meas[i], dist_sample_s, jc)
            sk.simulate_steps((n_steps, 0, n_steps + 1), pcs[i], change_steps[i], cc, lc, tc, dist[i], dist_sample_s,
                              state[i], meas[i], ds[i], cs[i], jc, jitter[i], mode, gamma, ps[i], bs[i], esv[i],
                              esw[i], rc, est_every, est_log[i], empty, empty_js, summary[i], fa[i], fac, em, loop)

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    variants = {'simulate_robot': sk.simulate_batch, 'simulate called': called, 'loop inlined': inlined}
    try:
        for mode in ('robust', 'paper'):
            scenarios = [Scenario().with_overrides({'payload.mass_kg': p, 'disturbance.seed': s, 'estimator.mode': mode})
                         for p, s in zip(np.linspace(0, 10, robots), range(robots))]
            times: dict[str, list[float]] = {name: [] for name in variants}
            results = {}
            for i in range(pairs + 1):
                for name in (list(variants) if i % 2 == 0 else list(variants)[::-1]):
                    sk.simulate_batch = variants[name]
                    try:
                        start = time.process_time()
                        batch = sb.simulate_batch(scenarios)
                        if i >= 1:  # the first round compiles / loads
                            times[name].append(time.process_time() - start)
                    finally:
                        sk.simulate_batch = variants['simulate_robot']
                    results[name] = np.concatenate([e.payload_kg for e in batch.estimates] + [batch.tracking_rms_m])
            now = min(times['simulate_robot'])
            cells = ', '.join(f'{name} {min(t):.3f} s (ratio {now / min(t):.3f}, same bits: '
                              f'{results[name].tobytes() == results["simulate_robot"].tobytes()})'
                              for name, t in times.items() if name != 'simulate_robot')
            print(f'  {mode:6s}: {robots} robots x 60 s, CPU s of one thread, best of {pairs} alternated: '
                  f'simulate_robot {now:.3f} s; {cells}', flush=True)
    finally:
        numba.set_num_threads(threads)


def main() -> int:
    """Run every benchmark and print the figures."""
    print('== core: 60 s paper scenario (10 kg, default disturbance), warm ==')
    results = {}
    for mode in ('robust', 'paper'):
        scenario = Scenario().with_overrides({'payload.mass_kg': 10.0, 'estimator.mode': mode})
        simulate(scenario)  # compile
        results[mode] = timed(lambda: simulate(scenario))
        results[mode + '_nolog'] = timed(lambda: simulate(scenario, log_steps=False))
        print(f'  {mode:6s}: {results[mode]:.4f} s with step log, {results[mode + "_nolog"]:.4f} s without '
              f'(target <= 0.25 s)')
    plain = subprocess.run([sys.executable, '-m', 'evarobot_lowlevel', 'sim', '--duration', '5', '--json'],
                           capture_output=True, text=True, env={**os.environ, 'EVAROBOT_NO_NUMBA': '1'}, check=True)
    plain_60 = 12 * json.loads(plain.stdout)['wall_time_s']
    print(f'  same kernels as plain Python (no numba): {plain_60:.2f} s per 60 s (from a 5 s run); numba is '
          f'{plain_60 / results["robust"]:.0f}x faster')
    pc_duration = 10.0
    pc_time = python_control_time(pc_duration)
    per_s = pc_time / pc_duration
    print(f'  python-control 0.10 (plant + PI only, RK45): {pc_time:.2f} s for {pc_duration:.0f} s simulated '
          f'-> {60 * per_s:.1f} s per 60 s; ours with estimator is {60 * per_s / results["robust"]:.0f}x faster')

    print('== batch mode (Monte Carlo) ==')
    for mode in ('robust', 'paper'):
        scenarios = [Scenario().with_overrides({'payload.mass_kg': p, 'disturbance.seed': s,
                                                'estimator.mode': mode})
                     for p in np.linspace(0, 10, 8) for s in range(8)]
        simulate_batch(scenarios[:2])
        elapsed = timed(lambda: simulate_batch(scenarios), repeats=3)
        steps = len(scenarios) * 60_000
        print(f'  {mode:6s}: {len(scenarios)} robots x 60 s in {elapsed:.3f} s -> '
              f'{steps / elapsed / 1e6:.1f} M robot-steps/s (target >= 10)')
    batch_inlining()

    print('== estimators under the default disturbance: payloads 0, 5, 10 kg x seeds 0-4 ==')
    for mode in ('robust', 'paper'):
        scenarios = [Scenario().with_overrides({'payload.mass_kg': p, 'disturbance.seed': s, 'estimator.mode': mode})
                     for p in (0.0, 5.0, 10.0) for s in range(5)]
        batch = simulate_batch(scenarios)
        worst, j_worst, inside, j_inside = 0.0, 0.0, 0, 0
        for sc, est in zip(scenarios, batch.estimates):
            props = sc.plant().mass_properties()
            late = est.time_s >= 20.0
            worst = max(worst, float(np.max(np.abs(est.payload_kg[late] - sc.payload.mass_kg))))
            j_err = est.inertia_kg_m2[-1] / props.inertia_p_kg_m2 - 1.0
            j_worst = max(j_worst, abs(j_err))
            inside += abs(est.payload_kg[-1] - sc.payload.mass_kg) <= 1.96 * est.mass_std_kg[-1]
            j_inside += abs(est.inertia_kg_m2[-1] - props.inertia_p_kg_m2) <= 1.96 * est.inertia_std_kg_m2[-1]
        print(f'  {mode:6s}: worst |payload err| 20-60 s {worst:.3f} kg (target 0.5); worst |J_t err| at 60 s '
              f'{100 * j_worst:.1f} % (target 20); 95 % interval holds payload {inside}/15, J_t {j_inside}/15')

    print('== robust estimator, 100 seeds per payload (calibration of its standard deviations) ==')
    for payload in (0.0, 10.0):
        scenarios = [Scenario().with_overrides({'payload.mass_kg': payload, 'disturbance.seed': s})
                     for s in range(100)]
        start = time.perf_counter()
        batch = simulate_batch(scenarios)
        elapsed = time.perf_counter() - start
        props = scenarios[0].plant().mass_properties()
        z_m = np.array([(e.payload_kg[-1] - payload) / e.mass_std_kg[-1] for e in batch.estimates])
        z_j = np.array([(e.inertia_kg_m2[-1] - props.inertia_p_kg_m2) / e.inertia_std_kg_m2[-1]
                        for e in batch.estimates])
        worst = max(float(np.max(np.abs(e.payload_kg[e.time_s >= 20.0] - payload))) for e in batch.estimates)
        print(f'  {payload:4.1f} kg: worst |payload err| 20-60 s {worst:.3f} kg; 95 % interval holds payload '
              f'{np.mean(np.abs(z_m) < 1.96):.0%}, J_t {np.mean(np.abs(z_j) < 1.96):.0%}; std of z: payload '
              f'{z_m.std():.2f}, J_t {z_j.std():.2f} (1 = calibrated); {elapsed:.2f} s for 100 runs')

    for extra in ('bench_sensors.py', 'bench_robust.py', 'bench_robust_information.py', 'bench_robust_detection.py',
                  'bench_robust_bound.py', 'bench_interval_tradeoff.py', 'bench_prior_share.py',
                  'bench_adaptive.py', 'bench_bag.py', 'bench_crash.py', 'bench_graph.py'):
        path = HERE / extra
        if path.exists():
            print(f'== {extra} ==', flush=True)
            runpy.run_path(str(path), run_name='__main__')
    return 0


if __name__ == '__main__':
    sys.exit(main())
