"""Time series an analysis needs, pulled from whichever contract topics a bag has."""

from __future__ import annotations

import dataclasses

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.reader import BagData
from evarobot_lowlevel.sim.output.common import nearest

Array = np.ndarray


@dataclasses.dataclass
class Estimate:
    """One estimated quantity over time, its 95 % half-width (if known) and the truth at the same times."""

    name: str
    unit: str
    t_s: Array
    value: Array
    truth: Array | None
    half_width: Array | None = None  # 1.96 std, at t_s
    source: str = ''


def piecewise_truth(t_ns: Array, change_ns: Array, values: Array) -> Array:
    """Truth at `t_ns` from values that hold from each `change_ns` on (the first also before)."""
    idx = np.clip(np.searchsorted(change_ns, t_ns, side='right') - 1, 0, len(change_ns) - 1)
    return values[idx]


def robot_mass_kg(bag: BagData) -> tuple[float, str]:
    """The robot's mass without payload, and where it came from."""
    diag = bag.get('/diagnostics')
    if diag is not None and 'robot_mass_kg' in diag.cols and np.isfinite(diag.cols['robot_mass_kg']).any():
        return float(np.nanmedian(diag.cols['robot_mass_kg'])), '/diagnostics robot_mass_kg'
    inertia, payload = bag.get('/estimator/inertia'), bag.get('/estimator/payload_mass')
    if inertia is not None and payload is not None:
        idx = nearest(payload.t_ns, inertia.t_ns)
        return float(np.median(inertia.cols['m'] - payload.cols['data'][idx])), '/estimator/inertia m - payload_mass'
    return contract.ROBOT_MASS_KG, 'default'


def _interp_std(diag_t: Array, std: Array, t: Array) -> Array:
    """Diagnostics std (1 Hz) held to the estimate times: the latest report at or before each time."""
    idx = np.clip(np.searchsorted(diag_t, t, side='right') - 1, 0, len(diag_t) - 1)
    return std[idx]


def estimates(bag: BagData) -> tuple[dict[str, Estimate], list[str]]:
    """Payload, d, J_t (without and with d) estimates with truth where the bag has it; plus notes."""
    notes: list[str] = []
    out: dict[str, Estimate] = {}
    truth_topic, diag = bag.get('/plant/true_inertia'), bag.get('/diagnostics')
    inertia, payload = bag.get('/estimator/inertia'), bag.get('/estimator/payload_mass')
    if truth_topic is None:
        notes.append('no /plant/true_inertia: estimates without truth')
    m_robot, m_source = robot_mass_kg(bag)

    def truth_of(t_ns: Array, column: str, transform=lambda x: x) -> Array | None:
        if truth_topic is None:
            return None
        return piecewise_truth(t_ns, truth_topic.t_ns, transform(truth_topic.cols[column]))

    def std_of(t_ns: Array, key: str) -> Array | None:
        if diag is None or key not in diag.cols:
            return None
        return 1.96 * _interp_std(diag.cols['stamp_ns'], diag.cols[key], t_ns)

    if payload is not None:
        t = payload.t_ns
        out['payload_kg'] = Estimate('payload', 'kg', t / 1e9, payload.cols['data'],
                                     truth_of(t, 'm', lambda m: m - m_robot), std_of(t, 'mass_std_kg'),
                                     f'/estimator/payload_mass; robot mass {m_robot:.3f} kg from {m_source}')
    elif diag is not None and 'payload_kg' in diag.cols:
        t = diag.cols['stamp_ns']
        out['payload_kg'] = Estimate('payload', 'kg', t / 1e9, diag.cols['payload_kg'],
                                     truth_of(t, 'm', lambda m: m - m_robot), std_of(t, 'mass_std_kg'),
                                     '/diagnostics payload_kg')
    else:
        notes.append('no /estimator/payload_mass or /diagnostics: no payload estimate')
    if inertia is not None:
        t = inertia.t_ns
        out['d_m'] = Estimate('d', 'm', t / 1e9, -inertia.cols['com_x'], truth_of(t, 'com_x', np.negative),
                              std_of(t, 'd_std_m'), '/estimator/inertia -com.x')
        out['inertia_kg_m2'] = Estimate('J_t without d', 'kg m^2', t / 1e9, inertia.cols['izz'],
                                        truth_of(t, 'izz'), std_of(t, 'inertia_std_kg_m2'), '/estimator/inertia izz')
    else:
        notes.append('no /estimator/inertia: no d or J_t estimate')
    if diag is not None and 'inertia_with_d_kg_m2' in diag.cols:
        t = diag.cols['stamp_ns']
        out['inertia_with_d_kg_m2'] = Estimate('J_t with d', 'kg m^2', t / 1e9, diag.cols['inertia_with_d_kg_m2'],
                                               truth_of(t, 'izz'), None, '/diagnostics inertia_with_d_kg_m2')
    elif diag is None:
        notes.append('no /diagnostics: no intervals and no J_t with d')
    return out, notes


def tracking(bag: BagData) -> tuple[dict[str, Array] | None, str]:
    """Position error (m) over time of ground truth (else odom) against the reference, nearest stamps."""
    ref = bag.get('/reference/pose')
    pose = bag.get('/ground_truth') or bag.get('/odom')
    if ref is None or pose is None:
        return None, 'no /reference/pose' if ref is None else 'no /ground_truth or /odom'
    idx = nearest(pose.t_ns, ref.t_ns)
    err = np.hypot(pose.cols['x'][idx] - ref.cols['x'], pose.cols['y'][idx] - ref.cols['y'])
    return {'t_s': ref.t_ns / 1e9, 'error_m': err, 'x': pose.cols['x'], 'y': pose.cols['y'],
            'ref_x': ref.cols['x'], 'ref_y': ref.cols['y']}, pose.name


def spans(t_s: Array, flags: Array) -> list[tuple[float, float]]:
    """Runs of consecutive True reports as (start, end) seconds, each report holding until the next."""
    out: list[tuple[float, float]] = []
    start = None
    for i, flag in enumerate(flags):
        if flag and start is None:
            start = float(t_s[i])
        if not flag and start is not None:
            out.append((start, float(t_s[i])))
            start = None
    if start is not None:
        out.append((start, float(t_s[-1])))
    return out


def excitation_wish(bag: BagData) -> dict[str, Array] | None:
    """The estimator's payload std (its /diagnostics, once a second) and, where the bag holds it, whether it
    asked for the excitation at each report (`wants_excitation`, trajectory.excitation auto); None without."""
    diag = bag.get('/diagnostics')
    if diag is None or 'mass_std_kg' not in diag.cols or len(diag.cols['stamp_ns']) == 0:
        return None
    wants = diag.cols.get(contract.WANTS_KEY)
    asked = None if wants is None else np.nan_to_num(wants) > 0.5
    return {'t_s': diag.cols['stamp_ns'] / 1e9, 'payload_std_kg': diag.cols['mass_std_kg'], 'asked': asked}
