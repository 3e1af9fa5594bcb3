"""The plant node's measurements out: joint_states at their rate and stamp noise, and the driver stream."""

from __future__ import annotations

from typing import Any

from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.encoder import stamp_jitter_ns
from evarobot_lowlevel.nodes import messages, wire
from evarobot_lowlevel.sim.params import Scenario


class JointStatesOut:
    """Publishes each step's measurement: joint_states every sample step, the driver stream every step.

    With joint_states every step and with effort, the one message serves both (no driver topic). Else
    sample j goes out at step round(j T / h), stamped with its noise joint_states.stamp_jitter_s and
    without effort if joint_states.effort is false, and every step goes to driver/joint_states.
    """

    def __init__(self, sc: Scenario, total_steps: int, pub_js: Any, pub_driver: Any | None) -> None:
        """sc: the run's scenario; pub_driver: the driver/joint_states publisher (None if every step)."""
        self.pub_js, self.pub_driver = pub_js, pub_driver
        self._publish_js = wire.raw_publisher(pub_js)
        self._publish_driver = wire.raw_publisher(pub_driver) if pub_driver is not None else None
        self.every_step = messages.joint_states_every_step(sc)
        self.ratio = sc.joint_states_period_s() / sc.sim.control_period_s  # sample j at step round(j * ratio)
        self.index = 0
        self.next_step = 0
        self.jitter_ns = stamp_jitter_ns(sc.joint_states.stamp_jitter_s, sc.disturbance.seed,
                                         int(total_steps / self.ratio) + 3)
        self.effort = sc.joint_states.effort
        self.published = 0  # joint_states messages sent, and the stamp of the last one
        self.last_stamp_ns = 0
        self.encoder = wire.joint_state_encoder(messages.JOINT_NAMES)
        self.encoder_no_effort = wire.Encoder(
            wire.layouts.joint_state('', messages.JOINT_NAMES, 2, 2, 0),
            [('header.stamp.sec', 'header.stamp.nanosec'), ('position',), ('velocity',)])

    def publish(self, step: int, meas: list[float], stamp_ns: int) -> None:
        """The measurement `meas` (model.kernels MEAS_* order) of plant step `step`, stamped `stamp_ns`."""
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        pos_vel = (meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R], meas[mk.MEAS_VEL_L], meas[mk.MEAS_VEL_R])
        if self.every_step and self.effort:
            self._publish_js(self.encoder.encode(sec, nsec, *pos_vel, meas[mk.MEAS_EFF_L], meas[mk.MEAS_EFF_R]))
            self.published += 1
            self.last_stamp_ns = stamp_ns
            return
        if self.pub_driver is not None:
            self._publish_driver(self.encoder.encode(sec, nsec, *pos_vel, meas[mk.MEAS_EFF_L],
                                                        meas[mk.MEAS_EFF_R]))
        if step < self.next_step:
            return
        stamp_ns += int(self.jitter_ns[min(self.index, len(self.jitter_ns) - 1)])
        self.index += 1
        self.next_step = int(round(self.index * self.ratio))
        self.published += 1
        self.last_stamp_ns = stamp_ns
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        if self.effort:
            self._publish_js(self.encoder.encode(sec, nsec, *pos_vel, meas[mk.MEAS_EFF_L], meas[mk.MEAS_EFF_R]))
        else:
            self._publish_js(self.encoder_no_effort.encode(sec, nsec, *pos_vel))
