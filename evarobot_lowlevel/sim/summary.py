"""Run summary: estimates against the truth, tracking error, voltages; printed by sim, run and demo."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from evarobot_lowlevel.sim.log import EstimateLog, SimLog, TrueInertia


SETTLE_START_S = 20.0  # settled samples: at least this long after the start ...
SETTLE_CHANGE_S = 10.0  # ... and this long after every payload change
FALSE_CHANGE_S = 5.0  # a detection with no true change this long before it is a false one


def truth_at(truth: list[TrueInertia], time_s: np.ndarray, field: str = 'payload_kg') -> np.ndarray:
    """The true value of `field` at each time (the plant's segments start at their time_s)."""
    out = np.full(len(time_s), float(getattr(truth[0], field)))
    for seg in truth[1:]:
        out[time_s >= seg.time_s - 1e-9] = float(getattr(seg, field))
    return out


def settled(truth: list[TrueInertia], time_s: np.ndarray) -> np.ndarray:
    """Samples at least SETTLE_START_S after the start and SETTLE_CHANGE_S after every change."""
    mask = time_s >= SETTLE_START_S - 1e-9
    for seg in truth[1:]:
        mask &= ~((time_s >= seg.time_s - 1e-9) & (time_s < seg.time_s + SETTLE_CHANGE_S - 1e-9))
    return mask


def payload_figures(est: EstimateLog, truth: list[TrueInertia]) -> dict[str, Any]:
    """Payload error and 95 % interval coverage over the settled samples; detections, true and false."""
    err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
    mask = settled(truth, est.time_s)
    changes = np.asarray(est.changes)
    at = est.time_s[1:][np.diff(changes) > 0] if len(changes) > 1 else np.zeros(0)
    true_times = np.array([seg.time_s for seg in truth[1:]])
    false = sum(1 for t in at if not np.any((true_times <= t + 1e-9) & (true_times >= t - FALSE_CHANGE_S)))
    return {
        'payload_max_abs_err_settled_kg': float(np.max(err[mask])) if np.any(mask) else math.nan,
        'payload_coverage': float(np.mean(err[mask] <= 1.96 * est.mass_std_kg[mask])) if np.any(mask) else math.nan,
        'changes_detected': int(changes[-1]) if len(changes) else 0,
        'false_changes': int(false),
        'change_times_s': [float(t) for t in at],
    }


EXCITED = 0.5  # the excitation counts as active while its gate is over this


def excitation_figures(log: SimLog, err: np.ndarray) -> dict[str, Any]:
    """The excitation's mode, time active (gate over EXCITED) and the gate's integral (s), and the tracking RMS
    while active and otherwise (m, NaN for no such step): what batch mode's summary counts too."""
    gate = log.excitation_gate if log.excitation_gate is not None else np.zeros(len(err))
    on = gate > EXCITED
    rms = lambda e: float(math.sqrt(np.mean(e**2))) if len(e) else math.nan  # noqa: E731
    return {
        'excitation': str(log.scenario.get('trajectory.excitation', 'off')),
        'excitation_active_s': float(np.count_nonzero(on) * log.period_s),
        'excitation_gate_integral_s': float(np.sum(gate) * log.period_s),
        'tracking_rms_excited_m': rms(err[on]),
        'tracking_rms_quiet_m': rms(err[~on]),
    }


def sensors(log: SimLog) -> dict[str, Any]:
    """The estimator's input (sensor_report) of the run's scenario."""
    from evarobot_lowlevel.estimation.sensors import sensor_report
    from evarobot_lowlevel.sim.params import Scenario

    keys = ('encoder.', 'joint_states.', 'estimator.', 'sim.', 'robot.', 'motor.')
    flat = {k: v for k, v in log.scenario.items() if k.startswith(keys)}
    sc = Scenario().with_overrides(flat)
    rep = sensor_report(sc.encoder, sc.joint_states, sc.estimator, sc.sim.control_period_s, sc.robot.wheel_radius_m)
    return {'velocity_method': rep['velocity_method'], 'joint_states_rate_hz': rep['input_rate_hz'],
            'torque_source': rep['torque_source'], 'stamp_jitter_s': sc.joint_states.stamp_jitter_s,
            'sensor_warnings': list(rep['warnings'])}


def summarise(log: SimLog, supply_v: float) -> dict[str, Any]:
    """Figures of one run (JSON-ready)."""
    est = log.estimates
    truth = log.true_inertia[-1]
    err = np.hypot(log.true_state[:, 0] - log.ref_pose[:, 0], log.true_state[:, 1] - log.ref_pose[:, 1])
    late = est.time_s >= min(20.0, est.time_s[-1])
    payload_err = est.payload_kg - truth_at(log.true_inertia, est.time_s)
    d_true = -truth.com_x_m
    return {
        'estimator': est.mode,
        'duration_s': float(log.time_s[-1]) if len(log.time_s) else 0.0,
        'payload_true_kg': truth.payload_kg,
        'payload_est_kg': float(est.payload_kg[-1]),
        'payload_std_kg': float(est.mass_std_kg[-1]),
        'payload_max_abs_err_after_20s_kg': float(np.max(np.abs(payload_err[late]))),
        'inertia_true_kg_m2': truth.inertia_kg_m2,
        'inertia_est_kg_m2': float(est.inertia_kg_m2[-1]),
        'inertia_std_kg_m2': float(est.inertia_std_kg_m2[-1]),
        'inertia_with_d_est_kg_m2': float(est.inertia_with_d_kg_m2[-1]),
        'inertia_rel_err': float(est.inertia_kg_m2[-1] / truth.inertia_kg_m2 - 1.0),
        'd_true_m': d_true,
        'd_est_m': float(est.d_m[-1]),
        'd_std_m': float(est.d_std_m[-1]),
        **payload_figures(est, log.true_inertia),
        'tracking_rms_m': float(math.sqrt(np.mean(err**2))) if len(err) else math.nan,
        'tracking_max_m': float(np.max(err)) if len(err) else math.nan,
        'peak_voltage_v': float(np.max(np.abs(log.voltage_v))) if len(log.voltage_v) else math.nan,
        'saturated_share': float(np.mean(np.any(np.abs(log.voltage_v) >= 0.999 * supply_v, axis=1)))
        if len(log.voltage_v) else math.nan,
        **excitation_figures(log, err),
        'final_pose': [float(v) for v in log.true_state[-1, :3]] if len(log.true_state) else [],
        'reference_time_stretch': float(log.scenario.get('reference_time_stretch', 1.0)),  # 1.0 = unchanged
        'reference_warning': str(log.scenario.get('reference_warning', '')),
        **(sensors(log) if log.scenario else {}),
    }


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable lines of a summary."""
    extra = []
    if 'velocity_method' in s:
        extra.append(f"  sensors   wheel speed {s['velocity_method']}, joint_states {s['joint_states_rate_hz']:.4g} Hz "
                     f"(stamp jitter {1e3 * s['stamp_jitter_s']:.3g} ms), torque from {s['torque_source']}")
        extra += [f"  warning   {w}" for w in s['sensor_warnings']]
    return '\n'.join([
        f"estimator {s['estimator']}, {s['duration_s']:.1f} s",
        f"  payload   {s['payload_est_kg']:8.3f} kg  +- {1.96 * s['payload_std_kg']:.3f} (95 %)   "
        f"true {s['payload_true_kg']:.3f} kg   max |err| after 20 s {s['payload_max_abs_err_after_20s_kg']:.3f} kg",
        f"  settled   max |err| {s['payload_max_abs_err_settled_kg']:.3f} kg, 95 % interval holds the truth "
        f"{100 * s['payload_coverage']:.1f} % of the time; changes detected {s['changes_detected']} "
        f"({s['false_changes']} false)",
        f"  J_t       {s['inertia_est_kg_m2']:8.4f} kg m2 +- {1.96 * s['inertia_std_kg_m2']:.4f}      "
        f"true {s['inertia_true_kg_m2']:.4f}   ({100 * s['inertia_rel_err']:+.1f} %)   "
        f"with d: {s['inertia_with_d_est_kg_m2']:.4f}",
        f"  d         {s['d_est_m']:8.4f} m   +- {1.96 * s['d_std_m']:.4f}         true {s['d_true_m']:.4f} m",
        f"  tracking  RMS {1000 * s['tracking_rms_m']:.2f} mm, max {1000 * s['tracking_max_m']:.2f} mm; "
        f"peak voltage {s['peak_voltage_v']:.2f} V, saturated {100 * s['saturated_share']:.2f} % of steps",
        *extra,
    ] + ([f"  excitation {s['excitation']}: active {s['excitation_active_s']:.1f} s (gate > {EXCITED}; gate integral "
          f"{s['excitation_gate_integral_s']:.1f} s), tracking RMS {1000 * s['tracking_rms_excited_m']:.2f} mm while "
          f"active, {1000 * s['tracking_rms_quiet_m']:.2f} mm otherwise"]
         if s.get('excitation', 'off') != 'off' else []) + ([f"  reference time stretch {s['reference_time_stretch']:.3f}"]
         if s.get('reference_time_stretch', 1.0) != 1.0 else []))
