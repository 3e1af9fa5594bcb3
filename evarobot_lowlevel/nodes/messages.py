"""Stamps and the message layouts of the live graph: conventions, stamp and voltage-command helpers, topic choice.

Conventions of the live graph (documented here once):

* Stamps. In lockstep the plant owns time: step k is stamped ``k * control_period_s`` (sim time from 0)
  and published on /clock (every ``clock_every_steps``; nodes take their time from the stamps). In
  realtime step k is stamped ``t0 + k * control_period_s``, t0 the wall clock (system time) at start:
  the step index follows wall time, so stamps are the steps' scheduled times.
* Every-step topics are serialized and parsed in place (nodes/wire.py); they are ordinary messages.
* ``wheel_voltage_cmd`` (std_msgs/Float64MultiArray) carries four numbers:
  ``data = [left_V, right_V, stamp_sec, stamp_nanosec]`` with a single layout dimension labelled
  ``VOLTAGE_CMD_LABEL``. The stamp is the one of the joint_states message the command answers
  (Float64MultiArray has no header; integers up to 2**53 are exact in float64, so the stamp is exact).
  Readers that only want the voltages take ``data[:2]``.
* ``wheel_voltage`` (applied voltages) has the layout of the offline bags: one dimension ``wheel``
  (size 2), ``data = [left_V, right_V]``, applied over [t_k, t_k+1).
* ``cmd_vel`` stamped ``t`` is the reference for the control instant ``t``; the trajectory node publishes
  it one step ahead so the controller rarely waits for it.
"""

from __future__ import annotations

import math

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.params import Scenario


JOINT_NAMES = list(contract.JOINT_NAMES)
ODOM_FRAME, BASE_FRAME = contract.ODOM_FRAME, contract.BASE_FRAME
VOLTAGE_CMD_LABEL = 'left_v,right_v,stamp_sec,stamp_nanosec'
DRIVER_TOPIC = 'driver/joint_states'  # the driver's every-step measurement when joint_states are not every step


def ns_of(stamp) -> int:
    """builtin_interfaces/Time to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp, t_ns: int) -> None:
    """Fill a builtin_interfaces/Time from integer nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


def finite(*values: float) -> bool:
    """True if every value is a finite number."""
    isfinite = math.isfinite
    for v in values:  # a plain loop: a generator in all() costs more at 1 kHz
        if not isfinite(v):
            return False
    return True


def clock_ns_reader(clock):
    """A call giving `clock.now().nanoseconds` without building rclpy Time objects (the every-step stamp
    checks read the clock once per message)."""
    handle = getattr(clock, 'handle', None)
    if handle is None or not hasattr(handle, 'get_now'):  # another rclpy: the public way
        return lambda: clock.now().nanoseconds

    def now_ns() -> int:
        with handle:
            return handle.get_now().nanoseconds
    return now_ns


def yaw_quaternion(q, yaw: float) -> None:
    """Fill a geometry_msgs/Quaternion with a rotation by `yaw` about z."""
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def voltage_cmd_message(msg_cls, dim_cls, left_v: float, right_v: float, t_ns: int):
    """wheel_voltage_cmd: [left, right, stamp_sec, stamp_nanosec] (see the module docstring)."""
    msg = msg_cls()
    msg.layout.dim = [dim_cls(label=VOLTAGE_CMD_LABEL, size=4, stride=4)]
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    msg.data = [float(left_v), float(right_v), float(sec), float(nsec)]
    return msg


def decode_voltage_cmd(msg) -> tuple[float, float, int | None]:
    """(left V, right V, stamp ns or None when the message carries no stamp)."""
    return voltage_cmd_values(msg.data)


def voltage_cmd_values(data) -> tuple[float, float, int | None]:
    """decode_voltage_cmd of the data array (or tuple) of a wheel_voltage_cmd."""
    if data is None or len(data) < 2:
        return math.nan, math.nan, None
    if len(data) >= 4 and finite(data[2], data[3]):
        return float(data[0]), float(data[1]), int(data[2]) * 1_000_000_000 + int(data[3])
    return float(data[0]), float(data[1]), None


def period_ns(scenario: Scenario) -> int:
    """The control period in integer nanoseconds."""
    return int(round(scenario.sim.control_period_s * 1e9))


def joint_states_every_step(scenario: Scenario) -> bool:
    """joint_states are the driver's every-step measurement (rate = control rate, exact stamps)."""
    return (scenario.joint_states_period_s() <= scenario.sim.control_period_s * (1.0 + 1e-9)
            and scenario.joint_states.stamp_jitter_s == 0.0)


def measurement_topic(scenario: Scenario) -> str:
    """Topic the PI (controller_node) takes its wheel speeds from: joint_states, or the driver's own
    every-step stream when joint_states come slower or with jittered stamps (the PI runs on the driver)."""
    return 'joint_states' if joint_states_every_step(scenario) else DRIVER_TOPIC


def decimation(scenario: Scenario, rate_hz: float) -> int:
    """Steps between two messages of a topic published at `rate_hz`."""
    return max(1, int(round(1.0 / (rate_hz * scenario.sim.control_period_s))))
