"""The check in a run's summary and a re-estimate: `model_mismatch_flagged`, its details, and the payload and
J_t standard deviations widened where the check flags (`ModelCheck.widened_std`; docs/plant_mismatch.md,
"Noticing a wrong model")."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from evarobot_lowlevel.model_check.check import ModelCheck
from evarobot_lowlevel.model_check.signals import (ArmatureRows, best_timing, check_rows, checks_over_time,
                                                   model_armature, rows_of_inputs, rows_of_log)

if TYPE_CHECKING:
    from evarobot_lowlevel.estimation.estimator import Estimate
    from evarobot_lowlevel.sim.log import EstimateLog, SimLog
    from evarobot_lowlevel.sim.params import Scenario


def torque_source(scenario: Scenario) -> str:
    """Where the estimator's torque comes from: effort or voltage."""
    return 'effort' if scenario.joint_states.effort else 'voltage'


def widened_log(est: EstimateLog, checks: list[ModelCheck], source: str) -> EstimateLog:
    """`est` with mass (payload) and J_t stds widened at each row its check flags (`ModelCheck.widened_std`)."""
    def widened(std: np.ndarray, value: np.ndarray) -> np.ndarray:
        rows = zip(checks, std.tolist(), value.tolist(), strict=True)
        return np.array([c.widened_std(s, v, source) for c, s, v in rows], np.float64)

    return dataclasses.replace(est, mass_std_kg=widened(est.mass_std_kg, est.mass_kg),
                               inertia_std_kg_m2=widened(est.inertia_std_kg_m2, est.inertia_kg_m2))


def run_summary(log: SimLog, scenario: Scenario) -> dict[str, Any]:
    """Summary keys of an offline run: model_mismatch_flagged, model_mismatch (details), and when flagged the
    widened payload_std_kg, inertia_std_kg_m2 and payload_coverage (the noise-only ones kept as *_noise_only)."""
    from evarobot_lowlevel.sim.summary import payload_figures

    rows = rows_of_log(log, scenario)
    model = model_armature(scenario)
    final = check_rows(rows, model)
    out: dict[str, Any] = {'model_mismatch_flagged': final.flagged, 'model_mismatch': final.as_dict()}
    if not final.flagged:
        return out
    est = log.estimates
    wide = widened_log(est, checks_over_time(rows, model, est.time_s), torque_source(scenario))
    out.update(payload_std_noise_only_kg=float(est.mass_std_kg[-1]), payload_std_kg=float(wide.mass_std_kg[-1]),
               inertia_std_noise_only_kg_m2=float(est.inertia_std_kg_m2[-1]),
               inertia_std_kg_m2=float(wide.inertia_std_kg_m2[-1]),
               payload_coverage_noise_only=payload_figures(est, log.true_inertia)['payload_coverage'],
               payload_coverage=payload_figures(wide, log.true_inertia)['payload_coverage'])
    return out


def summary_lines(s: dict[str, Any]) -> list[str]:
    """Lines for the printed summary."""
    check = s.get('model_mismatch')
    if not check:
        return []
    lines = [f"  model     {check['message']}" + (' (FLAGGED)' if s['model_mismatch_flagged'] else '')]
    if s['model_mismatch_flagged']:
        lines.append(f"  model     payload std widened for the flagged model: {s['payload_std_noise_only_kg']:.3f} -> "
                     f"{s['payload_std_kg']:.3f} kg; coverage {100 * s['payload_coverage_noise_only']:.1f} -> "
                     f"{100 * s['payload_coverage']:.1f} %")
    return lines


def bag_check(inp: dict[str, np.ndarray], scenario: Scenario) -> tuple[ModelCheck, ArmatureRows | None]:
    """The check of a bag's estimator inputs over the whole bag, and its rows (None: no current or voltage);
    with one /wheel_voltage per sample, timed as fits best (signals.py)."""
    rows, note = rows_of_inputs(inp, scenario)
    model = model_armature(scenario)
    count = np.asarray(inp['volt_count'])
    if rows is not None and len(count) > 1 and np.median(count[1:]) == 1:
        rows = best_timing(rows, model)
    return check_rows(rows, model, note), rows


def widened_estimates(estimates: list[Estimate], t_ns: np.ndarray, stamp0_ns: int, rows: ArmatureRows | None,
                      scenario: Scenario) -> list[Estimate]:
    """A re-estimate's estimates (at stamps t_ns) with mass and J_t stds widened from when the running check
    flags; the torque from effort (a bag without it has no rows)."""
    if rows is None:
        return estimates
    checks = checks_over_time(rows, model_armature(scenario), (np.asarray(t_ns, np.int64) - stamp0_ns) / 1e9)
    out = []
    for est, chk in zip(estimates, checks):  # widened_std keeps a std where its check does not flag
        out.append(dataclasses.replace(est, mass_std_kg=chk.widened_std(est.mass_std_kg, est.mass_kg, 'effort'),
                                       inertia_std_kg_m2=chk.widened_std(est.inertia_std_kg_m2, est.inertia_kg_m2,
                                                                         'effort')))
    return out
