"""`evarobot estimate`: run the streaming estimator over a bag's joint_states and cmd_vel, offline.

The estimator is fed exactly as `evarobot sim` and `estimator_node` feed it: one `Estimator.update` per
/joint_states sample, with its header stamp, the reference of the latest command at or before its time
(/cmd_vel and a teleop's /cmd_vel_unstamped, timed as the live nodes time them: replay/inputs.py)
and, for samples without effort, the /wheel_voltage since the previous sample; an estimate after the
first sample and then at the first sample of each publish period (stamp time), stamped with that
sample's time. On a bag from `evarobot sim` with the same settings this reproduces the recorded
estimate topics.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.replay.inputs import estimator_inputs
from evarobot_lowlevel.bag.reader import BagData, read_bag
from evarobot_lowlevel.sim.output.common import diagnostic_times
from evarobot_lowlevel.errors import BagError
from evarobot_lowlevel.estimation import stream
from evarobot_lowlevel.estimation.estimator import Estimate, Estimator, estimates, snapshot_width
from evarobot_lowlevel.estimation.wish import wants_excitation
from evarobot_lowlevel.sim.log import EstimateLog
from evarobot_lowlevel.sim.params import Scenario

ESTIMATE_TOPICS = ('/estimator/inertia', '/estimator/payload_mass', '/estimator/prediction_error', '/diagnostics')
INPUT_TOPICS = ('/joint_states', '/cmd_vel', '/cmd_vel_unstamped', '/wheel_voltage')
FIELDS = [f.name for f in dataclasses.fields(Estimate)]
_LOGGED = {f.name for f in dataclasses.fields(EstimateLog)}
CHUNK = 2048  # at most this many published estimates per compiled piece of the loop
FLOAT_FIELDS = [f.name for f in dataclasses.fields(Estimate) if f.type in ('float', float) and f.name in _LOGGED]


@dataclasses.dataclass
class Reestimate:
    """The estimates of one run over a bag, one row per published estimate."""

    scenario: Scenario
    t_ns: np.ndarray
    estimates: list[Estimate]
    samples: int  # joint_states fed
    missing_reference: int  # joint_states before the first cmd_vel (fed with a zero reference)
    notes: list[str]

    def log(self) -> EstimateLog:
        """As the EstimateLog the bag encoders take."""
        cols = {name: np.array([getattr(e, name) for e in self.estimates], np.float64) for name in FLOAT_FIELDS}
        target = self.scenario.estimator.target_payload_std_kg
        return EstimateLog(mode=self.scenario.estimator.mode, time_s=self.t_ns / 1e9,
                           changes=np.array([e.changes for e in self.estimates], np.float64),
                           candidate=np.array([e.candidate for e in self.estimates], np.float64),
                           wants_excitation=np.array([wants_excitation(e, target) for e in self.estimates], np.float64),
                           **cols)


def recorded_mode(bag: BagData) -> str | None:
    """The estimator mode the bag's /diagnostics report (first report), if any."""
    diag = bag.get('/diagnostics')
    modes = [m for m in (diag.meta.get('mode', []) if diag is not None else []) if m]  # type: ignore[union-attr]
    return modes[0] if modes and modes[0] in ('paper', 'robust') else None


def publish_every(scenario: Scenario) -> int:
    """Control periods between two estimates (as the simulator and estimator_node count them)."""
    return max(1, int(round(1.0 / (scenario.estimator.publish_rate_hz * scenario.sim.control_period_s))))


def joint_states_rate_hz(bag: BagData) -> float | None:
    """Rate of the bag's /joint_states from the median interval of their stamps (None: too few)."""
    js = bag.get('/joint_states')
    if js is None or js.count < 3:
        return None
    stamps = np.asarray(js.cols.get('stamp_ns', js.t_ns), np.int64)
    dt = float(np.median(np.diff(stamps))) / 1e9
    return float(min(max(round(1.0 / dt, 3), 20.0), 1000.0)) if dt > 0 else None


def run_estimator(bag: BagData, scenario: Scenario, progress: Callable[[int, int], None] | None = None) -> Reestimate:
    """Feed every joint_states sample of `bag` to a fresh estimator; collect the published estimates."""
    inp = estimator_inputs(bag)
    t_ns = inp['t_ns']
    n = len(t_ns)
    if not n:
        raise BagError(f'{bag.path}: /joint_states has no messages')
    notes: list[str] = []
    no_effort = np.isnan(inp['effort_left']) & np.isnan(inp['effort_right'])
    if no_effort.all():
        notes.append('/joint_states carry no effort: torque from /wheel_voltage and the motor model')
        if not inp['volt_count'].any():
            notes.append('no /wheel_voltage either: no torque, every sample is rejected')
    eff_cols = [] if no_effort.all() else ['effort_left', 'effort_right']
    bad = ~np.all(np.isfinite(np.column_stack([inp[k] for k in ('vel_left', 'vel_right', *eff_cols,
                                                                  'v_ref', 'w_ref')])), axis=1)
    if bad.any():
        notes.append(f'{int(bad.sum())} joint_states samples with NaN/inf inputs (the estimator rejects them)')
    if n > 2:
        dt = float(np.median(np.diff(inp['stamp_ns']))) / 1e9
        period = scenario.joint_states_period_s()
        if dt > 0 and abs(dt - period) > 0.01 * period:
            notes.append(f'/joint_states period {dt:.6g} s differs from 1 / joint_states.rate_hz = {period:g} s '
                         'the estimator model assumes (pass --params)')
    missing_ref = int((~inp['has_ref']).sum())
    if bag.get('/cmd_vel') is None and bag.get('/cmd_vel_unstamped') is None:
        notes.append('no /cmd_vel or /cmd_vel_unstamped: the reference is taken as zero')
    elif missing_ref:
        notes.append(f'{missing_ref} joint_states before the first command: reference taken as zero there')
    if bag.get('/cmd_vel_unstamped') is not None:
        notes.append('the reference includes /cmd_vel_unstamped (a teleop), timed by its arrival')
    est = Estimator(scenario.estimator, scenario.estimator_model())
    every_ns = int(round(publish_every(scenario) * scenario.sim.control_period_s * 1e9))
    end_ns = int(round(scenario.sim.duration_s * 1e9))
    # The whole loop runs compiled (estimation.stream.run_samples), in pieces of at most CHUNK published
    # estimates, each piece's Estimates extracted at once: bit for bit what one Estimator.update per
    # sample and one Estimator.estimate per publish time give.
    cols = np.column_stack([np.asarray(inp[k], np.float64) for k in ('vel_left', 'vel_right', 'effort_left',
                                                                        'effort_right', 'v_ref', 'w_ref',
                                                                        'volt_left', 'volt_right', 'volt_count')])
    stamps = np.ascontiguousarray(inp['stamp_ns'], np.int64)
    publish = np.array([0, 0, 0, every_ns, end_ns], np.int64)
    chunk = min(n, CHUNK)
    snaps = np.zeros((chunk, snapshot_width(est.params)))
    snap_ss = np.zeros((chunk, stream.SS_SIZE))
    snap_rows = np.zeros(chunk, np.int64)
    state = est.state
    out: list[Estimate] = []
    rows: list[np.ndarray] = []
    last_good = None
    i = 0
    step = max(1, n // 100)  # samples between progress reports
    while i < n:
        i, got = stream.run_samples(est.stream, est.stamps, est.constants, state.paper, state.block, state.eq_v,
                                    state.eq_w, state.rc, cols, stamps, i, min(n, i + step), publish, snaps,
                                    snap_ss, snap_rows)
        if got:
            new, last_good = estimates(est.params, est.model, state.rc, snaps[:got], snap_ss[:got], last_good)
            out.extend(new)
            rows.append(snap_rows[:got].copy())
        if progress is not None:
            progress(i, n)
    index = np.concatenate(rows).astype(np.intp) if rows else np.zeros(0, np.intp)
    return Reestimate(scenario, t_ns[index], out, n, missing_ref, notes)


def read_input(path: str | Path, *, copy: bool, progress: Callable[[int, int], None] | None = None) -> BagData:
    """The bag's estimator inputs decoded (+ /diagnostics for the mode); the contract's other topics kept
    as bytes if `copy`."""
    raw = [t.name for t in (*contract.TOPICS, *contract.LIVE_TOPICS, *contract.VIEW_TOPICS)
           if t.name not in ESTIMATE_TOPICS] if copy else []
    return read_bag(path, [*INPUT_TOPICS, '/diagnostics'], progress=progress, raw_topics=raw)


def estimate_series(bag: BagData, result: Reestimate) -> dict[str, tuple[np.ndarray, object]]:
    """The four estimator topics of `result`, encoded as `evarobot sim` encodes them."""
    from evarobot_lowlevel.sim.output.fast import estimate_topics

    end = int(bag.topics['/joint_states'].t_ns[-1])
    diag_ns, diag_rows = diagnostic_times(result.t_ns, end)
    return estimate_topics(result.log(), result.t_ns, diag_ns, diag_rows)  # type: ignore[return-value]


def write_estimate_bag(out: str | Path, bag: BagData, result: Reestimate, storage: str | None = None) -> list[str]:
    """BAG2: the input's other contract topics copied byte for byte (recorded QoS) + the new estimates.

    Returns the input topics not copied (not in the contract).
    """
    from evarobot_lowlevel.bag.writer import write_series

    series: dict[str, tuple[np.ndarray, object]] = {}
    qos: dict[str, list[object]] = {}
    for name, data in bag.topics.items():
        if name in ESTIMATE_TOPICS or data.raw is None or not data.count:
            continue
        series[name] = (data.t_ns, data.raw)
        qos[name] = data.qos
    series.update(estimate_series(bag, result))
    storage = storage or (bag.storage if bag.storage in contract.STORAGES else 'mcap')
    write_series(out, series, storage, qos)  # type: ignore[arg-type]
    return sorted(n for n in bag.types if n not in contract.KNOWN)


def write_csv(path: str | Path, result: Reestimate, unreliable: bool = False) -> None:
    """time_s plus every Estimate field, one row per estimate, and `unreliable` (true when the bag's inputs
    were found damaged or implausible); written atomically."""
    path = Path(path)
    if not path.parent.is_dir():
        raise BagError(f'{path}: folder {path.parent} does not exist')
    tmp = path.with_name(f'.{path.name}.tmp-{os.getpid()}')
    try:
        with open(tmp, 'w', newline='', encoding='utf8') as fh:
            writer = csv.writer(fh)
            writer.writerow(['time_s', *FIELDS, 'unreliable'])
            for t, est in zip(result.t_ns.tolist(), result.estimates):
                row: list[object] = [f'{t // 1_000_000_000}.{t % 1_000_000_000:09d}']
                for name in FIELDS:
                    value = getattr(est, name)
                    row.append('; '.join(value) if name == 'warnings' else repr(value) if isinstance(value, float)
                               else value)
                row.append('true' if unreliable else 'false')
                writer.writerow(row)
        os.replace(tmp, path)
    except OSError as err:
        raise BagError(f'{path}: cannot write CSV: {err}') from None
    finally:
        if tmp.exists():
            tmp.unlink()
