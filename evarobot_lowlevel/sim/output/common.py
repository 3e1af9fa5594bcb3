"""What both SimLog encoders share: bag times per topic and the /diagnostics messages."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.interfaces.odom_covariance import OdomNoise
from evarobot_lowlevel.model.params import PayloadParams, RobotParams
from evarobot_lowlevel.sim.log import EstimateLog, SimLog

Int64s = NDArray[np.int64]


@dataclasses.dataclass
class Times:
    """Bag times (ns) and the SimLog rows each topic publishes."""

    step_ns: Int64s  # every step
    slow_rows: NDArray[np.intp]  # step indices published at 50 Hz
    estimate_ns: Int64s  # one per estimate row
    inertia_ns: Int64s  # one per true_inertia entry
    diag_ns: Int64s  # 1 Hz from the first estimate on
    diag_rows: NDArray[np.intp]  # estimate row nearest to each diagnostics time

    @property
    def slow_ns(self) -> Int64s:
        """Times of the 50 Hz topics."""
        return self.step_ns[self.slow_rows]


def seconds_to_ns(time_s: NDArray[np.float64] | list[float]) -> Int64s:
    """Seconds to integer nanoseconds, rounded."""
    return np.rint(np.asarray(time_s, np.float64) * 1e9).astype(np.int64)


def times(log: SimLog) -> Times:
    """Bag times for `log`: t_k = k * period, 50 Hz topics every round(0.02 s / period) steps."""
    n = len(log.time_s)
    period_ns = int(round(log.period_s * 1e9))
    step_ns = np.arange(n, dtype=np.int64) * period_ns
    decimation = slow_decimation(log.period_s)
    est_ns = seconds_to_ns(log.estimates.time_s)
    diag_ns, diag_rows = diagnostic_times(est_ns, int(step_ns[-1]) if n else 0)
    return Times(
        step_ns=step_ns,
        slow_rows=np.arange(0, n, decimation),
        estimate_ns=est_ns,
        inertia_ns=seconds_to_ns([e.time_s for e in log.true_inertia]),
        diag_ns=diag_ns,
        diag_rows=diag_rows,
    )


def slow_decimation(period_s: float) -> int:
    """Steps between two samples of the 50 Hz topics."""
    return max(1, int(round(0.02 / period_s)))


def odom_covariances(log: SimLog, rows: NDArray[np.intp]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """/odom's (pose, twist) covariances at steps `rows`, as the plant node gives them (interfaces/odom_covariance.py)."""
    noise = OdomNoise.from_flat(log.scenario, slow_decimation(log.period_s) * log.period_s)
    return noise.covariances(log.odom[rows, 3], log.odom[rows, 4], log.joint_pos_rad[rows])


def diagnostic_times(est_ns: Int64s, end_ns: int) -> tuple[Int64s, NDArray[np.intp]]:
    """1 Hz /diagnostics times from the first estimate to max(end_ns, last estimate), and the nearest rows."""
    if not len(est_ns):
        return np.zeros(0, np.int64), np.zeros(0, np.intp)
    end = int(max(end_ns, est_ns[-1]))
    diag_ns = np.arange(int(est_ns[0]), end + 1, 1_000_000_000, dtype=np.int64)
    return diag_ns, nearest(est_ns, diag_ns)


def nearest(sorted_ns: Int64s, query_ns: Int64s) -> NDArray[np.intp]:
    """Index into `sorted_ns` of the element nearest to each query time."""
    if not len(sorted_ns):
        return np.zeros(len(query_ns), np.intp)
    right = np.clip(np.searchsorted(sorted_ns, query_ns), 1, max(1, len(sorted_ns) - 1))
    left = right - 1
    if len(sorted_ns) == 1:
        return np.zeros(len(query_ns), np.intp)
    use_right = np.abs(sorted_ns[right] - query_ns) < np.abs(query_ns - sorted_ns[left])
    return np.where(use_right, right, left)


def quaternion_zw(yaw_rad: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """z and w of the quaternion of a rotation by yaw about z."""
    return np.sin(0.5 * yaw_rad), np.cos(0.5 * yaw_rad)


def _fmt(value: float) -> str:
    return f'{float(value):.9g}'


def diagnostic_message(est: EstimateLog, row: int, t_ns: int, feedforward: str | None = None) -> object:
    """The /diagnostics DiagnosticArray for estimate row `row`, stamped `t_ns`.

    With `feedforward` (a sim run's controller.feedforward) a second status, the controller's, records the
    mode as controller_node's status names it, so `evarobot analyze` knows the bag's mode.
    """
    ts = contract.typestore()
    types = ts.types
    stds = {name: float(getattr(est, name)[row]) for name in contract.HUGE_STD}
    huge = [name for name, value in stds.items() if not np.isfinite(value) or value > contract.HUGE_STD[name]]
    excitation = float(est.excitation[row])
    status_cls = types['diagnostic_msgs/msg/DiagnosticStatus']
    if excitation < 1.0 or huge:
        level = status_cls.WARN
        reasons = (['low excitation'] if excitation < 1.0 else []) + [f'large {n}' for n in huge]
        message = ', '.join(reasons)
    else:
        level = status_cls.OK
        message = f'payload {est.payload_kg[row]:.3f} kg +- {1.96 * stds["mass_std_kg"]:.3f} kg (95 %)'
    values = {
        'mode': est.mode,
        'payload_kg': _fmt(est.payload_kg[row]),
        'mass_std_kg': _fmt(stds['mass_std_kg']),
        'd_m': _fmt(est.d_m[row]),
        'd_std_m': _fmt(stds['d_std_m']),
        'inertia_kg_m2': _fmt(est.inertia_kg_m2[row]),
        'inertia_std_kg_m2': _fmt(stds['inertia_std_kg_m2']),
        'inertia_with_d_kg_m2': _fmt(est.inertia_with_d_kg_m2[row]),
        'excitation': _fmt(excitation),
        'changes_detected': str(int(est.changes[row])),
        'robot_mass_kg': _fmt(est.mass_kg[row] - est.payload_kg[row]),
        'candidate': str(int(est.candidate[row] > 0.0)),
        'mass_drift_share': _fmt(est.mass_drift_share[row]),
        'inertia_drift_share': _fmt(est.inertia_drift_share[row]),
    }
    if est.wants_excitation is not None:
        values[contract.WANTS_KEY] = str(int(est.wants_excitation[row] > 0.0))
    kv = types['diagnostic_msgs/msg/KeyValue']
    status = status_cls(
        level=level,
        name=contract.DIAGNOSTIC_NAME,
        message=message,
        hardware_id=contract.HARDWARE_ID,
        values=[kv(key=k, value=v) for k, v in values.items()],
    )
    statuses = [status]
    if feedforward is not None:
        statuses.append(status_cls(level=status_cls.OK, name=contract.CONTROLLER_DIAGNOSTIC_NAME,
                                   message=f'feedforward {feedforward}', hardware_id=contract.HARDWARE_ID,
                                   values=[kv(key='feedforward', value=str(feedforward))]))
    return types['diagnostic_msgs/msg/DiagnosticArray'](header=header(t_ns, ''), status=statuses)


def header(t_ns: int, frame_id: str) -> object:
    """A std_msgs/Header typestore object."""
    types = contract.typestore().types
    stamp = types['builtin_interfaces/msg/Time'](sec=int(t_ns) // 1_000_000_000, nanosec=int(t_ns) % 1_000_000_000)
    return types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id)


def diagnostics(log: SimLog, tm: Times) -> list[bytes]:
    """Serialized /diagnostics messages at `tm.diag_ns`."""
    return estimate_diagnostics(log.estimates, tm.diag_ns, tm.diag_rows, feedforward_of(log))


def feedforward_of(log: SimLog) -> str | None:
    """The run's controller.feedforward as its settings record it, or None (not a sim run's log)."""
    mode = log.scenario.get('controller.feedforward')
    return str(mode) if mode is not None else None


def estimate_diagnostics(est: EstimateLog, diag_ns: Int64s, diag_rows: NDArray[np.intp],
                         feedforward: str | None = None) -> list[bytes]:
    """Serialized /diagnostics messages of estimate rows `diag_rows`, stamped `diag_ns`."""
    ts = contract.typestore()
    return [
        bytes(ts.serialize_cdr(diagnostic_message(est, int(row), int(t), feedforward),
                               'diagnostic_msgs/msg/DiagnosticArray'))
        for t, row in zip(diag_ns, diag_rows)
    ]


def robot_of(log: SimLog) -> tuple[RobotParams, PayloadParams]:
    """The robot and its payload at the start, from the run's flat scenario (defaults for what it lacks)."""
    def section(cls):  # noqa: ANN001, ANN202 - a Parameters dataclass
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{n: log.scenario[f'{cls.section}.{n}'] for n in names if f'{cls.section}.{n}' in log.scenario})

    return section(RobotParams), section(PayloadParams)


def view_times(tm: Times) -> tuple[Int64s, Int64s]:
    """Bag times of /tf (the /odom samples') and of /robot_description (once, at 0, when the steps hold 0)."""
    starts = tm.step_ns[:1]
    return tm.slow_ns, starts[starts == 0]
