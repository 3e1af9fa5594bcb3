"""One bag's row of the many-bags table of `evarobot analyze`: the numbers of its metrics.json entry."""

from __future__ import annotations

from pathlib import Path
from typing import Any

# column -> Arrow type name; every row has these (None where not known)
ANALYZE_COLUMNS = {
    'storage': 'string', 'duration_s': 'float64', 'messages': 'int64', 'missing_topics': 'int64',
    'tracking_rms_m': 'float64', 'tracking_max_m': 'float64',
    'payload_kg': 'float64', 'payload_truth_kg': 'float64', 'payload_error_kg': 'float64',
    'payload_half_width_95_kg': 'float64', 'payload_convergence_time_s': 'float64',
    'inertia_kg_m2': 'float64', 'inertia_truth_kg_m2': 'float64', 'd_m': 'float64',
    'voltage_saturation_share': 'float64', 'max_abs_voltage_v': 'float64',
    'unreliable': 'string', 'warnings': 'int64', 'notes': 'string',
}


def _get(tree: Any, *keys: str) -> Any:
    """tree[k1][k2]..., None where a level is missing or None."""
    for key in keys:
        if not isinstance(tree, dict):
            return None
        tree = tree.get(key)
    return tree


def analyze_row(path: Path) -> dict[str, Any]:
    """Read and measure one bag as `evarobot analyze` does, without figures (BagError on a bad bag)."""
    from evarobot_lowlevel.analysis.report import measure_bag
    from evarobot_lowlevel.bag.reader import read_bag

    bag = read_bag(path)
    m, _ = measure_bag(path, bag, path.name)
    est = m.get('estimates', {})
    return {'storage': m.get('storage'), 'duration_s': m.get('duration_s'), 'messages': int(sum(bag.counts.values())),
            'missing_topics': len(m.get('missing_topics') or ()),
            'tracking_rms_m': _get(m, 'tracking', 'rms_m'), 'tracking_max_m': _get(m, 'tracking', 'max_m'),
            'payload_kg': _get(est, 'payload_kg', 'final'), 'payload_truth_kg': _get(est, 'payload_kg', 'truth'),
            'payload_error_kg': _get(est, 'payload_kg', 'error'),
            'payload_half_width_95_kg': _get(est, 'payload_kg', 'final_half_width_95'),
            'payload_convergence_time_s': _get(est, 'payload_kg', 'convergence_time_s'),
            'inertia_kg_m2': _get(est, 'inertia_with_d_kg_m2', 'final'),
            'inertia_truth_kg_m2': _get(est, 'inertia_with_d_kg_m2', 'truth'), 'd_m': _get(est, 'd_m', 'final'),
            'voltage_saturation_share': _get(m, 'voltage', 'saturation_share'),
            'max_abs_voltage_v': _get(m, 'voltage', 'max_abs_v'),
            'unreliable': '; '.join(m.get('unreliable') or ()) or None, 'warnings': len(m.get('warnings') or ()),
            'notes': '; '.join(m.get('notes') or ()) or None}
