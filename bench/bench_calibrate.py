"""`evarobot calibrate` against a plant made different by `plant.*` parameters (issue 29, item 4).

For each mismatch row, seeds FIRST_SEED.. (never tuned on): one 60 s bag of the empty robot from
`evarobot sim --bag` (the calibration eight CALIBRATION_EIGHT: four 15 s eights of 1.5 m amplitude, inside
3 m x 3 m; --paper-eight: the paper's one 60 s eight of 6 m), default disturbance, ideal encoders, 1 kHz
joint_states with effort,
calibrated with /ground_truth as the pose reference. Prints per row and parameter the plant's true value,
the mean calibrated value, the mean and worst |error| in % over the seeds, and how many seeds are within
the issue's target; and the time to calibrate one 60 s bag (read + fit).

    .venv/bin/python bench/bench_calibrate.py [--seeds 10] [--duration 60] [--paper-eight] [--markdown] [--row TEXT]
        [--first-seed N]

--after: the estimator before and after calibration instead. Per row and seed a calibration bag as above,
calibrated; then the paper's run (payload 5 kg, figure eight, 60 s, seed + 1000) of the same plant (every
plant.* value set to the truth) with the model of config/evarobot.yaml (before) and with the calibrated
params file (after), with and without effort: mean payload error from 20 s and the 95 % interval's
time-coverage, over the seeds.

--targets C [--runs-per R]: issue 29's after-calibration targets. Per row C calibration bags as above, each
calibrated model estimating R runs of the same plant (payloads 0 / 5 / 10 kg in turn, held-out seeds), with
and without effort: runs whose payload stays within +-0.5 kg from 20 s, J_t within 20 % at 60 s, the 95 %
interval's time-coverage pooled over the runs, and tracking RMS against the nominal robot's on the same seed.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

from evarobot_lowlevel.sim.output.stream import write_sim_bag_streaming
from evarobot_lowlevel.calibration.fit import calibrate_bags
from evarobot_lowlevel.commands.common import CALIBRATION_EIGHT  # --trajectory calibrate
from evarobot_lowlevel.sim.params import Scenario

NOMINAL = Scenario()
M, RB = NOMINAL.motor, NOMINAL.robot
FIRST_SEED = 4100
ROWS: list[tuple[str, dict[str, float]]] = [
    ('nominal', {}),
    ('R_a +25 %', {'plant.motor.resistance_ohm': 1.25 * M.resistance_ohm}),
    ('K_t -10 %', {'plant.motor.torque_constant_nm_per_a': 0.9 * M.torque_constant_nm_per_a}),
    ('radius left +2 %, right -1 %', {'plant.left.wheel_radius_m': 1.02 * RB.wheel_radius_m,
                                      'plant.right.wheel_radius_m': 0.99 * RB.wheel_radius_m}),
    ('separation +3 %', {'plant.robot.wheel_separation_m': 1.03 * RB.wheel_separation_m}),
    ('friction x2', {'plant.motor.viscous_friction_nm_s_per_rad': 2.0 * M.viscous_friction_nm_s_per_rad}),
]
ROWS.append(('all at once', {k: v for _, row in ROWS for k, v in row.items()}))
ROWS.append(('Coulomb 2 mN m (motor side)', {'plant.motor.coulomb_friction_nm': 0.002}))
# target: |error| within this share of the truth (issue 29)
TARGETS = {'R_a': 0.02, 'K_b': 0.02, 'torque scale': 0.02, 'viscous': 0.20, 'radius': 0.002, 'separation': 0.005}


def _values(cal) -> dict[str, tuple[float, float]]:  # noqa: ANN001 - a Calibration
    """Calibrated (left, right) per parameter (wheel side: eta K_b, eta K_t, eta^2 b_m); separation twice."""
    arm, tq, geo = cal.armature, cal.torque, cal.geometry.value
    return {'R_a': (arm[0].value.resistance_ohm, arm[1].value.resistance_ohm),
            'K_b': (arm[0].value.emf_v_s_per_rad, arm[1].value.emf_v_s_per_rad),
            'torque scale': (tq[0].value.scale, tq[1].value.scale),
            'viscous': (tq[0].value.viscous_nm_s_per_rad, tq[1].value.viscous_nm_s_per_rad),
            'radius': (geo.radius_left_m, geo.radius_right_m),
            'separation': (geo.separation_m, geo.separation_m)}


def _truth(sc: Scenario) -> dict[str, tuple[float, float]]:
    """The plant's (left, right) true values in the same units."""
    right, left = sc.plant().wheels()
    sep = sc.mismatch().separation_m(sc.robot)
    return {'R_a': (left.resistance_ohm, right.resistance_ohm),
            'K_b': (left.emf_per_rad_s, right.emf_per_rad_s),
            'torque scale': (left.torque_per_a, right.torque_per_a),
            'viscous': (left.wheel_viscous, right.wheel_viscous),
            'radius': (left.radius_m, right.radius_m),
            'separation': (sep, sep)}


def row(overrides: dict[str, float], seeds: int, duration_s: float, folder: Path,
        trajectory: dict[str, float]) -> tuple[dict, list[float]]:
    """Per parameter: truth (left), mean calibrated (left), errors (%) of both wheels over the seeds."""
    errors: dict[str, list[float]] = {k: [] for k in TARGETS}
    truth_out: dict[str, tuple[float, float]] = {}
    means: dict[str, list[tuple[float, float]]] = {k: [] for k in TARGETS}
    times = []
    coulomb: list[float] = []
    for s in range(seeds):
        sc = NOMINAL.with_overrides({**trajectory, **overrides, 'sim.duration_s': duration_s,
                                     'disturbance.seed': FIRST_SEED + s})
        bag = folder / f'bag_{len(list(folder.iterdir()))}'
        write_sim_bag_streaming(bag, sc)
        cal = calibrate_bags([str(bag)], NOMINAL, '/ground_truth')
        times.append(cal.seconds)
        coulomb.extend(t.value.coulomb_nm for t in cal.torque)
        got, truth = _values(cal), _truth(sc)
        truth_out = truth
        for k in TARGETS:
            means[k].append(got[k])
            errors[k].extend(100.0 * (g / t - 1.0) for g, t in zip(got[k], truth[k]))
    table = {k: (truth_out[k], tuple(np.mean(means[k], axis=0)), errors[k]) for k in TARGETS}
    table['coulomb'] = (sc.plant().wheels()[1].wheel_coulomb, float(np.mean(coulomb)), float(np.std(coulomb)))
    return table, times


AFTER_ROWS = ('R_a +25 %', 'K_t -10 %', 'radius left +2 %, right -1 %', 'separation +3 %', 'all at once')
TRUTH_KEYS = {'plant.motor.resistance_ohm': M.resistance_ohm, 'plant.motor.inductance_h': M.inductance_h,
              'plant.motor.torque_constant_nm_per_a': M.torque_constant_nm_per_a,
              'plant.motor.back_emf_constant_v_s_per_rad': M.back_emf_constant_v_s_per_rad,
              'plant.motor.rotor_inertia_kg_m2': M.rotor_inertia_kg_m2,
              'plant.motor.viscous_friction_nm_s_per_rad': M.viscous_friction_nm_s_per_rad,
              'plant.robot.wheel_radius_m': RB.wheel_radius_m, 'plant.robot.wheel_separation_m': RB.wheel_separation_m}


def calibrated_model(overrides: dict[str, float], seed: int, folder: Path, model_gains: bool = False) -> Scenario:
    """The model `evarobot calibrate` makes from one calibration bag (seed `seed`) of the plant `overrides`;
    `model_gains`: with the recording model's PI gains instead of the re-derived ones."""
    from evarobot_lowlevel.calibration.output import params_yaml
    from evarobot_lowlevel.sim.params import load_scenario

    sc = NOMINAL.with_overrides({**CALIBRATION_EIGHT, **overrides, 'disturbance.seed': seed})
    bag = folder / f'bag_{len(list(folder.iterdir()))}'
    write_sim_bag_streaming(bag, sc)
    params = bag.with_suffix('.yaml')
    params.write_text(params_yaml(calibrate_bags([str(bag)], NOMINAL, '/ground_truth')))
    calibrated = load_scenario(params)
    return dataclasses.replace(calibrated, controller=NOMINAL.controller) if model_gains else calibrated


def selected(rows: list[str] | None, names: tuple[str, ...] | None = None) -> list[tuple[str, dict[str, float]]]:
    """ROWS (those in `names` when given) whose name contains one of `rows` (all when None); unknown: exit 2."""
    pool = [(name, overrides) for name, overrides in ROWS if names is None or name in names]
    if not rows:
        return pool
    unknown = [want for want in rows if not any(want in name for name, _ in pool)]
    if unknown:
        raise SystemExit(f'bench_calibrate: no row matches {", ".join(map(repr, unknown))} '
                         f'(rows: {", ".join(name for name, _ in pool)})')
    return [(name, overrides) for name, overrides in pool if any(want in name for want in rows)]


def after(seeds: int, folder: Path, markdown: bool, rows: list[str] | None = None) -> None:
    """Payload error and coverage of the estimator with the model before and after calibration."""
    from evarobot_lowlevel.sim.batch import simulate_batch

    head = ('row', 'effort', 'payload error kg before -> after', 'coverage before -> after')
    print(('| ' + ' | '.join(head) + ' |\n|' + '---|' * len(head)) if markdown else ' ; '.join(head))
    for name, overrides in selected(rows, AFTER_ROWS):
        truth = {**TRUTH_KEYS, **overrides}  # the plant, every value explicit: the calibrated model must not move it
        runs = {True: ([], []), False: ([], [])}
        for s in range(seeds):
            calibrated = calibrated_model(overrides, FIRST_SEED + s, folder)
            for effort in (True, False):
                test = {**truth, 'payload.mass_kg': 5.0, 'disturbance.seed': FIRST_SEED + 1000 + s,
                        'joint_states.effort': effort}
                runs[effort][0].append(NOMINAL.with_overrides(test))
                runs[effort][1].append(calibrated.with_overrides(test))
        for effort, (before, after_) in runs.items():
            figs = []
            for groups in ([before], [[sc] for sc in after_]):  # a batch shares one controller: one per model
                est = [e for scs in groups for e in simulate_batch(scs).estimates]
                err, cov = [], []
                for e in est:
                    late = e.time_s >= 20.0
                    d = e.payload_kg[late] - 5.0
                    err.append(float(np.mean(d)))
                    cov.append(float(np.mean(np.abs(d) <= 1.96 * e.mass_std_kg[late])))
                figs.append((np.mean(err), np.mean(cov)))
            cells = (name, 'yes' if effort else 'no', f'{figs[0][0]:+.2f} -> {figs[1][0]:+.2f}',
                     f'{100 * figs[0][1]:.0f} % -> {100 * figs[1][1]:.0f} %')
            print(('| ' + ' | '.join(cells) + ' |') if markdown else ' ; '.join(cells))
            sys.stdout.flush()


def _scores(groups: list[list]) -> dict[str, np.ndarray]:  # noqa: ANN001 - Scenarios
    """Per run, one batch per group (a batch shares one controller and one model's wheel geometry): all
    samples within +-0.5 kg from 20 s, J_t within 20 % at the end, the 95 % interval's hits and samples
    from 20 s, tracking RMS (m)."""
    from evarobot_lowlevel.sim.batch import simulate_batch

    within, jt, hits, samples, rms = [], [], [], [], []
    for scenarios in groups:
        batch = simulate_batch(scenarios)
        rms.extend(batch.tracking_rms_m)
        for sc, e, truth in zip(scenarios, batch.estimates, batch.true_inertia):
            late = e.time_s >= 20.0
            d = e.payload_kg[late] - sc.payload.mass_kg
            within.append(bool(np.all(np.abs(d) <= 0.5)))
            jt.append(abs(e.inertia_kg_m2[-1] / truth[-1].inertia_kg_m2 - 1.0) <= 0.2)
            hits.append(int(np.sum(np.abs(d) <= 1.96 * e.mass_std_kg[late])))
            samples.append(int(np.sum(late)))
    return {'within': np.array(within), 'jt': np.array(jt), 'hits': np.array(hits), 'samples': np.array(samples),
            'rms': np.asarray(rms)}


def after_targets(calibrations: int, runs_per: int, folder: Path, markdown: bool,
                  rows: list[str] | None = None, model_gains: bool = False) -> None:
    """Issue 29's after-calibration targets: per row `calibrations` calibration bags, each model estimating
    `runs_per` runs (payloads 0 / 5 / 10 kg in turn, held-out seeds), with and without effort;
    `model_gains`: the calibrated models keep the recording model's PI gains."""
    n = calibrations * runs_per
    print(f'{calibrations} calibration bags per row (seeds {FIRST_SEED}..), each model on {runs_per} runs: {n} runs '
          f'per row, payloads 0/5/10 kg, 60 s, seeds {FIRST_SEED + 2000}..{FIRST_SEED + 2000 + n - 1}; PI gains: '
          + ("the model's" if model_gains else 're-derived for the calibrated wheels'))
    head = ('row', 'effort', 'within ±0.5 kg from 20 s (≥ 95)', 'J_t within ±20 % at 60 s', 'coverage (90–99 %)',
            'tracking RMS / nominal robot (≤ 1.2): median, max', 'before: within ±0.5 kg')
    print(('| ' + ' | '.join(head) + ' |\n|' + '---|' * len(head)) if markdown else ' ; '.join(head))
    for name, overrides in selected(rows, AFTER_ROWS):
        truth = {**TRUTH_KEYS, **overrides}
        runs: dict[bool, tuple[list, list, list]] = {True: ([], [], []), False: ([], [], [])}
        for c in range(calibrations):
            calibrated = calibrated_model(overrides, FIRST_SEED + c, folder, model_gains)
            for effort in (True, False):
                runs[effort][1].append([])  # one batch per calibrated model
            for r in range(runs_per):
                i = c * runs_per + r
                for effort in (True, False):
                    test = {'payload.mass_kg': (0.0, 5.0, 10.0)[i % 3], 'disturbance.seed': FIRST_SEED + 2000 + i,
                            'joint_states.effort': effort}
                    runs[effort][0].append(NOMINAL.with_overrides({**truth, **test}))
                    runs[effort][1][-1].append(calibrated.with_overrides({**truth, **test}))
                    runs[effort][2].append(NOMINAL.with_overrides(test))
        for effort, (before, after_, nominal) in runs.items():
            b, a, nom = _scores([before]), _scores(after_), _scores([nominal])
            ratio = a['rms'] / nom['rms']
            cells = (name, 'yes' if effort else 'no', f'{int(a["within"].sum())}/{n}', f'{int(a["jt"].sum())}/{n}',
                     f'{100 * a["hits"].sum() / a["samples"].sum():.1f} %',
                     f'{np.median(ratio):.3f}, {ratio.max():.3f}', f'{int(b["within"].sum())}/{n}')
            print(('| ' + ' | '.join(cells) + ' |') if markdown else ' ; '.join(cells))
            sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    global FIRST_SEED
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=10, help='seeds per row (default 10)')
    parser.add_argument('--duration', type=float, default=60.0, help='bag length, s (default 60)')
    parser.add_argument('--markdown', action='store_true', help='a markdown table')
    parser.add_argument('--paper-eight', action='store_true', help="the paper's 60 s eight (6 m) instead of the "
                        'calibration eight (four 15 s eights of 1.5 m)')
    parser.add_argument('--after', action='store_true', help='the estimator before and after calibration (see above)')
    parser.add_argument('--targets', type=int, metavar='CALIBRATIONS', default=0,
                        help="issue 29's after-calibration targets with this many calibration bags per row, "
                        'each model on --runs-per runs')
    parser.add_argument('--runs-per', type=int, default=10, help='runs per calibrated model with --targets')
    parser.add_argument('--model-gains', action='store_true', help="with --targets: the calibrated models keep the "
                        "recording model's PI gains (not the ones `evarobot calibrate` re-derives)")
    parser.add_argument('--row', action='append', metavar='TEXT',
                        help='only the rows whose name contains TEXT (repeat for several; default every row)')
    parser.add_argument('--first-seed', type=int, default=FIRST_SEED, help='first seed (default %(default)s)')
    args = parser.parse_args(argv)
    FIRST_SEED = args.first_seed
    if args.targets:
        with tempfile.TemporaryDirectory(prefix='bench_calibrate_') as tmp:
            after_targets(args.targets, args.runs_per, Path(tmp), args.markdown, args.row, args.model_gains)
        return 0
    if args.after:
        with tempfile.TemporaryDirectory(prefix='bench_calibrate_') as tmp:
            after(args.seeds, Path(tmp), args.markdown, args.row)
        return 0
    trajectory = {} if args.paper_eight else CALIBRATION_EIGHT
    shape = "the paper's eight (6 m, 60 s)" if args.paper_eight else 'the calibration eight (1.5 m, 15 s)'
    print(f'seeds {FIRST_SEED}..{FIRST_SEED + args.seeds - 1}, {args.duration:g} s bags, {shape}, empty robot, '
          'reference /ground_truth; error = calibrated / truth - 1 over both wheels and every seed')
    head = ('row', 'parameter', 'truth (left, right)', 'calibrated (mean)', 'mean abs error %', 'max abs error %',
            'within target')
    if args.markdown:
        print('| ' + ' | '.join(head) + ' |')
        print('|' + '---|' * len(head))
    else:
        print(f'{head[0]:30s} {head[1]:13s} {head[2]:>24s} {head[3]:>24s} {head[4]:>12s} {head[5]:>11s} {head[6]:>13s}')
    all_times: list[float] = []
    with tempfile.TemporaryDirectory(prefix='bench_calibrate_') as tmp:
        for name, overrides in selected(args.row):
            table, times = row(overrides, args.seeds, args.duration, Path(tmp), trajectory)
            all_times.extend(times)
            c_truth, c_mean, c_std = table.pop('coulomb')
            for k, (truth, mean, errs) in table.items():
                abs_err = np.abs(errs)
                ok = int(np.sum(abs_err <= 100.0 * TARGETS[k]))
                cells = (name, k, f'{truth[0]:.5g}, {truth[1]:.5g}', f'{mean[0]:.5g}, {mean[1]:.5g}',
                         f'{abs_err.mean():.3f}', f'{abs_err.max():.3f}',
                         f'{ok}/{len(errs)} (±{100 * TARGETS[k]:g} %)')
                if args.markdown:
                    print('| ' + ' | '.join(cells) + ' |')
                else:
                    print(f'{cells[0]:30s} {cells[1]:13s} {cells[2]:>24s} {cells[3]:>24s} {cells[4]:>12s} '
                          f'{cells[5]:>11s} {cells[6]:>13s}')
                name = ''
            coulomb_cells = ('', 'Coulomb N m', f'{c_truth:.4g}', f'{c_mean:.4g} (std {c_std:.2g})', '', '', '')
            if args.markdown:
                print('| ' + ' | '.join(coulomb_cells) + ' |')
            else:
                print(f'{"":30s} {coulomb_cells[1]:13s} {coulomb_cells[2]:>24s} {coulomb_cells[3]:>24s}')
            sys.stdout.flush()
    print(f'calibration of one {args.duration:g} s bag (read + fit): median {statistics.median(all_times):.2f} s, '
          f'max {max(all_times):.2f} s over {len(all_times)} bags')
    return 0


if __name__ == '__main__':
    sys.exit(main())
