"""Numbers `evarobot analyze` reports for one bag (JSON-ready dicts)."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.reader import BagData
from evarobot_lowlevel.analysis.series import Estimate, estimates, excitation_wish, spans, tracking

CONVERGENCE_TOLERANCE = 0.05  # relative
PAYLOAD_TOLERANCE_FLOOR_KG = 1.0  # 5 % of at least this, so a zero payload has a tolerance


def _num(x: float | np.floating | None) -> float | None:
    """A JSON number, or None for NaN/inf/missing."""
    return None if x is None or not math.isfinite(float(x)) else float(x)


def topic_stats(bag: BagData) -> dict[str, dict[str, object]]:
    """Count, rate, largest gap and number of gaps (> 1.5 × median interval) per topic in the bag."""
    out: dict[str, dict[str, object]] = {}
    for name, msgtype in bag.types.items():
        entry: dict[str, object] = {'type': msgtype, 'count': bag.counts.get(name, 0)}
        data = bag.topics.get(name)
        if data is not None and data.count > 1:
            dt = np.diff(data.t_ns) / 1e9
            med = float(np.median(dt))
            entry.update(rate_hz=_num((data.count - 1) / ((data.t_ns[-1] - data.t_ns[0]) / 1e9 or math.nan)),
                         median_interval_s=_num(med), max_gap_s=_num(dt.max()),
                         gaps=int(np.sum(dt > 1.5 * med)) if med > 0 else 0)
        out[name] = entry
    return out


def convergence_time_s(est: Estimate, floor: float = 0.0) -> float | None:
    """Time after which |estimate - truth| stays within 5 % of the truth (None if it never settles)."""
    if est.truth is None or not len(est.value):
        return None
    tol = CONVERGENCE_TOLERANCE * np.maximum(np.abs(est.truth), floor)
    outside = ~(np.abs(est.value - est.truth) <= tol)
    if outside[-1]:
        return None
    last_out = np.flatnonzero(outside)
    return float(est.t_s[0] if not len(last_out) else est.t_s[last_out[-1] + 1])


def estimate_metrics(est: Estimate) -> dict[str, object]:
    """Final value, truth, error, interval and convergence time of one estimate."""
    floor = PAYLOAD_TOLERANCE_FLOOR_KG if est.unit == 'kg' else 0.0
    out: dict[str, object] = {'name': est.name, 'unit': est.unit, 'source': est.source,
                              'final': _num(est.value[-1]), 'samples': len(est.value)}
    if est.half_width is not None:
        out['final_half_width_95'] = _num(est.half_width[-1])
    if est.truth is not None:
        truth = float(est.truth[-1])
        err = float(est.value[-1]) - truth
        out.update(truth=_num(truth), error=_num(err),
                   relative_error=_num(err / truth) if truth else None,
                   rms_error=_num(np.sqrt(np.nanmean((est.value - est.truth) ** 2))),
                   convergence_time_s=convergence_time_s(est, floor),
                   tolerance=_num(CONVERGENCE_TOLERANCE * max(abs(truth), floor)))
        if est.half_width is not None:
            inside = np.abs(est.value - est.truth) <= est.half_width
            out['interval_coverage'] = _num(np.mean(inside))
    return out


def voltage_metrics(bag: BagData, supply_v: float = contract.SUPPLY_V) -> dict[str, object] | None:
    """Share of steps in which a wheel voltage is at the supply limit."""
    volt = bag.get('/wheel_voltage')
    if volt is None or 'data' not in volt.cols or volt.cols['data'].shape[1] == 0:
        return None
    sat = np.abs(volt.cols['data']) >= 0.999 * supply_v
    return {'supply_v': supply_v, 'saturation_share': _num(np.mean(sat.any(axis=1))),
            'saturation_share_per_wheel': [_num(x) for x in np.mean(sat, axis=0)],
            'max_abs_v': _num(np.abs(volt.cols['data']).max())}


def bag_metrics(bag: BagData) -> tuple[dict[str, object], dict[str, object]]:
    """(metrics, series for the figures) of one bag; metrics say what could not be computed and why."""
    notes: list[str] = []
    missing = bag.missing()
    if missing:
        notes.append('missing topics: ' + ', '.join(missing))
    ests, est_notes = estimates(bag)
    notes += est_notes
    track, track_source = tracking(bag)
    metrics: dict[str, object] = {
        'bag': str(bag.path), 'storage': bag.storage, 'duration_s': (bag.end_ns - bag.start_ns) / 1e9,
        'topics': topic_stats(bag), 'missing_topics': missing,
    }
    if track is not None:
        err = track['error_m']
        metrics['tracking'] = {'source': track_source, 'rms_m': _num(np.sqrt(np.mean(err**2))),
                               'max_m': _num(err.max()), 'final_m': _num(err[-1])}
    else:
        notes.append(f'no tracking error: {track_source}')
    pred = bag.get('/estimator/prediction_error')
    if pred is not None:
        metrics['prediction_error'] = {'e_v_rms_m_s': _num(np.sqrt(np.mean(pred.cols['v'] ** 2))),
                                       'e_w_rms_rad_s': _num(np.sqrt(np.mean(pred.cols['w'] ** 2)))}
    else:
        notes.append('no /estimator/prediction_error')
    volt = voltage_metrics(bag)
    if volt is not None:
        metrics['voltage'] = volt
    else:
        notes.append('no /wheel_voltage: no saturation share')
    metrics['estimates'] = {key: estimate_metrics(est) for key, est in ests.items()}
    wish = excitation_wish(bag)
    if wish is not None and wish['asked'] is not None:
        asked = spans(wish['t_s'], wish['asked'])
        metrics['excitation'] = {'source': f'/diagnostics {contract.WANTS_KEY}',
                                 'asked_s': _num(sum(end - start for start, end in asked)), 'asked_spans': len(asked)}
    metrics['notes'] = notes
    return metrics, {'estimates': ests, 'tracking': track, 'prediction_error': pred,
                     'voltage': bag.get('/wheel_voltage'), 'excitation': wish}
