"""What every node shares: core parameters as ROS parameters, QoS profiles, stamps and message helpers.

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

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from evarobot_lowlevel.bag import contract
from evarobot_lowlevel.errors import EvarobotError, ParameterError
from evarobot_lowlevel.interrupts import exit_after, quiet_exit
from evarobot_lowlevel.parameters import describe_range
from evarobot_lowlevel.sim.params import COMPONENTS, Scenario

JOINT_NAMES = list(contract.JOINT_NAMES)
ODOM_FRAME, BASE_FRAME = contract.ODOM_FRAME, contract.BASE_FRAME
VOLTAGE_CMD_LABEL = 'left_v,right_v,stamp_sec,stamp_nanosec'

# Every-step topics: reliable and deep enough that a reader lagging a few hundred steps loses nothing.
STEP_DEPTH = 2000
STOP_WATCHDOG_S = 1.2  # a node without data ends at the latest this long after a stop request
HARD_EXIT_GRACE_S = 0.7  # ... or this much later, from C, if its teardown hangs holding the GIL
STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
SLOW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock as rosbag2 and rclcpp publish it (rclcpp::ClockQoS): keep last 1, best effort. Every use_sim_time
# node's TimeSource reads it so; nodes compute on the message stamps, so a /clock lost costs nothing.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)

# Core parameter sections each node declares (names as in config/evarobot.yaml).
PLANT_SECTIONS = ('motor', 'robot', 'payload', 'disturbance', 'encoder', 'joint_states', 'trajectory', 'limits',
                  'sim', 'plant_motor', 'plant_left', 'plant_right', 'plant_robot', 'plant_thermal', 'current_sensor')
# The controller needs the trajectory's start and the plant's constants for its bumpless start only.
CONTROLLER_SECTIONS = ('controller', 'limits', 'motor', 'robot', 'payload', 'trajectory', 'joint_states', 'sim')
ESTIMATOR_SECTIONS = ('estimator', 'motor', 'robot', 'encoder', 'joint_states', 'sim')
DRIVER_TOPIC = 'driver/joint_states'  # the driver's every-step measurement when joint_states are not every step
# The trajectory and the plant check the reference against limits and motors (time scaling).
TRAJECTORY_SECTIONS = ('trajectory', 'limits', 'motor', 'robot', 'payload', 'joint_states', 'sim')

_ROS_TYPES = {'float': float, 'int': int, 'bool': bool, 'str': str}


_KIND = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}  # ROS 2 names of parameter types


def type_error(name: str, expected: type, value: Any) -> str | None:
    """Why `value` is refused for parameter `name` of type `expected` (None: the type is right), e.g.
    "sim.duration_s: expected a double, got integer 3"."""
    if type(value) is expected:
        return None
    kind = _KIND.get(expected, expected.__name__)
    got = _KIND.get(type(value), 'array' if isinstance(value, (list, tuple)) or hasattr(value, 'typecode')
                    else type(value).__name__)
    shown = str(value).lower() if isinstance(value, bool) else repr(value) if isinstance(value, str) else str(
        list(value) if hasattr(value, 'typecode') else value)
    return f'{name}: expected {"an" if kind[0] in "aeiou" else "a"} {kind}, got {got} {shown}'


def _type_check(types: dict[str, type]):
    """on-set-parameters callback refusing a value of the wrong type with `type_error`'s reason."""

    def callback(params: list) -> SetParametersResult:
        for p in params:
            if p.name in types:
                reason = type_error(p.name, types[p.name], p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    return callback


def descriptor(doc: str, allowed: str = '', *, low: float | None = None, high: float | None = None,
               integer: bool = False, read_only: bool = False) -> ParameterDescriptor:
    """A ParameterDescriptor with a description, the allowed values and a numeric range.

    Dynamically typed for rclpy, so that a value of the wrong type reaches this package's own check
    (`type_error`: what was expected and what came) instead of rclpy's "Wrong parameter type, expected
    '3' got '2'"; every node declares its parameters with `declare` or `declare_sections`, which check.
    """
    desc = ParameterDescriptor(description=doc, additional_constraints=allowed, read_only=read_only,
                               dynamic_typing=True)
    if low is not None and high is not None:
        if integer:
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    return desc


def declare(node: Node, name: str, default: Any, doc: str, *, low: float | None = None,
            high: float | None = None, choices: Sequence[str] = (), read_only: bool = True) -> Any:
    """Declare one node-specific parameter with a descriptor; returns its value.

    Node-specific parameters are read once at start, so they are read-only unless `read_only=False`
    (`ros2 param set` then refuses them with rclpy's reason). A parameter with `choices` is checked at
    start (ParameterError) and, when it may change, on every set (refused with the allowed values).
    """
    integer = isinstance(default, int) and not isinstance(default, bool)
    if choices:
        allowed = 'one of ' + '|'.join(choices)
    elif low is not None:
        allowed = f'{"an integer" if integer else "a number"} in [{low}, {high}]'
    else:
        allowed = ''
    node.declare_parameter(name, default, descriptor(doc, allowed, low=low, high=high, integer=integer,
                                                     read_only=read_only))
    value = node.get_parameter(name).value
    reason = type_error(name, type(default), value)
    if reason:
        raise ParameterError(reason)
    if not read_only:
        node.add_on_set_parameters_callback(_type_check({name: type(default)}))
    if choices and value not in choices:
        raise ParameterError(f'{node.get_name()}: {name} = {value!r} is invalid: must be {allowed}')
    if choices and not read_only:
        node.add_on_set_parameters_callback(_choice_check(name, tuple(choices), allowed))
    return value


def _choice_check(name: str, choices: tuple[str, ...], allowed: str):
    """on-set-parameters callback refusing a value of `name` outside `choices`."""

    def callback(params: list) -> SetParametersResult:
        for p in params:
            if p.name == name and p.value not in choices:
                return SetParametersResult(successful=False, reason=f'{name} = {p.value!r} is invalid: must be '
                                           f'{allowed}')
        return SetParametersResult(successful=True)

    return callback


def declare_sections(node: Node, sections: Iterable[str], runtime: Iterable[str] | None = None) -> None:
    """Declare every field of the given core sections as a ROS parameter (descriptor, range, doc).

    `runtime`: names (or `section.` prefixes) the node applies while running; every other one is declared
    read-only. None: all may change.
    """
    changeable = None if runtime is None else tuple(runtime)
    types: dict[str, type] = {}
    lock_use_sim_time(node)
    for section in sections:
        cls = COMPONENTS[section]
        defaults = cls()
        for field in dataclasses.fields(cls):
            name = cls.qualified(field.name)
            meta = field.metadata
            ftype = _ROS_TYPES[field.type if isinstance(field.type, str) else field.type.__name__]
            low, high = meta.get('low'), meta.get('high')
            numeric = ftype in (int, float) and low is not None and high is not None
            fixed = changeable is not None and not _matches(name, changeable)
            desc = descriptor(meta.get('doc', ''), describe_range(field),
                              low=low if numeric else None, high=high if numeric else None,
                              integer=ftype is int, read_only=fixed)
            default = ftype(getattr(defaults, field.name))
            node.declare_parameter(name, default, desc)
            types[name] = ftype
    wrong = [reason for name, kind in types.items()
             if (reason := type_error(name, kind, node.get_parameter(name).value))]
    if wrong:
        raise ParameterError('; '.join(wrong))
    node.add_on_set_parameters_callback(_type_check(types))


def lock_use_sim_time(node: Node) -> None:
    """Refuse any later change of `use_sim_time` (the node's clock is chosen at start); idempotent."""
    if getattr(node, '_evarobot_sim_time_locked', False):
        return
    node._evarobot_sim_time_locked = True  # noqa: SLF001 - a flag of ours on the node
    start_value = node.get_parameter('use_sim_time').value

    def callback(params: list) -> SetParametersResult:
        for p in params:
            if p.name == 'use_sim_time' and p.value != start_value:
                return SetParametersResult(successful=False, reason=f'use_sim_time is read-only after start '
                                           f'(it is {str(start_value).lower()}): restart the node to change it')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def _matches(name: str, allowed: Sequence[str]) -> bool:
    """`name` is one of `allowed` or starts with one of its `section.` prefixes."""
    return any(name == a or (a.endswith('.') and name.startswith(a)) for a in allowed)


def section_values(node: Node, sections: Iterable[str]) -> dict[str, Any]:
    """Current values of the declared core parameters, dotted names."""
    flat: dict[str, Any] = {}
    for section in sections:
        cls = COMPONENTS[section]
        for field in dataclasses.fields(cls):
            name = cls.qualified(field.name)
            flat[name] = node.get_parameter(name).value
    return flat


def scenario_of(node: Node, sections: Iterable[str], changes: dict[str, Any] | None = None) -> Scenario:
    """Scenario from the node's declared parameters (other sections at their defaults); validated."""
    flat = section_values(node, sections)
    flat.update(changes or {})
    return Scenario().with_overrides(flat)


def validator(node: Node, sections: Sequence[str], runtime: Iterable[str] | None = None):
    """An on-set-parameters callback that validates core parameters with the core's own checks.

    `runtime`: names (or `section.` prefixes) that may change while running; None = all of `sections`.
    A refused change returns the core's ParameterError message as the reason.
    """
    known = set(section_values(node, sections))
    allowed = tuple(runtime) if runtime is not None else tuple(f'{s}.' for s in sections)

    def callback(params: list) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in known}
        for name in changes:
            if not _matches(name, allowed):
                return SetParametersResult(successful=False, reason=f'{name} cannot change at run time')
        if not changes:
            return SetParametersResult(successful=True)
        try:
            scenario_of(node, sections, changes)
        except EvarobotError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    return callback


def ns_of(stamp) -> int:
    """builtin_interfaces/Time to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp, t_ns: int) -> None:
    """Fill a builtin_interfaces/Time from integer nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


def finite(*values: float) -> bool:
    """True if every value is a finite number."""
    return all(math.isfinite(v) for v in values)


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


EXECUTOR_ENV = 'EVAROBOT_EXECUTOR'  # events | single (default): the executor of a node process


def make_executor(kind: str | None = None, context=None):
    """EventsExecutor ('events') or SingleThreadedExecutor ('single'; default, or $EVAROBOT_EXECUTOR)."""
    import os

    kind = kind or os.environ.get(EXECUTOR_ENV, 'single')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind != 'single':
        raise ParameterError(f'{EXECUTOR_ENV}={kind!r}: expected events or single')
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


class Shutdown:
    """SIGINT and SIGTERM as a request that the program checks between two spins.

    Raising KeyboardInterrupt from the handler would land anywhere, also inside rclpy (half-built Tasks
    print "Exception ignored in Future.__del__" at exit), and rclpy's own handlers shut the context down
    under a callback that may be publishing (RCLError "context is invalid"). Instead the handler sets
    `requested`, and `check()` raises KeyboardInterrupt between two spins. A spin that waits for a future
    (spin_until_future_complete, which the EventsExecutor does not leave at its timeout while events keep
    coming) is ended by `watch(node, future)`: a 10 Hz steady timer that completes the future once a
    signal came. While `deferred` (building the nodes: a KeyboardInterrupt inside numba's compiler or
    rclpy would leave half-built objects whose finalizers print at exit), a first signal only sets the
    request and a second one ends the process at once (exit 130). With `exit_while_deferred` (a build
    that owns no data: a cold start compiles the kernels for a minute or more) the first signal already
    ends the process at once, quietly, exit 0. `ignore()` during the final cleanup: a second Ctrl-C must
    not cut a bag short. With `exit_after_s` (a running node that owns no data) a request also arms a
    watchdog: if the program has not ended that many seconds later (a rare hang in rclpy's or the DDS
    layer's teardown), it ends quietly with exit 0; if that hang holds the GIL, so that no Python code
    runs again, a C-level timer (`interrupts.exit_after`) ends it HARD_EXIT_GRACE_S later, exit 0 too.
    """

    def __init__(self, deferred: bool = False, *, exit_while_deferred: bool = False,
                 exit_after_s: float | None = None) -> None:
        """Install the handlers for SIGINT and SIGTERM (also when SIGINT was ignored: background jobs)."""
        import signal

        self.requested = False
        self.deferred = deferred
        self.exit_while_deferred = exit_while_deferred
        self.exit_after_s = exit_after_s
        self.timer = None
        self._watchdog = None
        self._previous = {sig: signal.signal(sig, self._handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    def _handler(self, signum, frame) -> None:  # noqa: ARG002 - signal handler signature
        if self.deferred and (self.requested or self.exit_while_deferred):
            # A second signal while starting, or a start with nothing to lose: do not wait for it to finish.
            quiet_exit(130 if self.requested else 0)
        self.requested = True
        if self.exit_after_s is not None and self._watchdog is None and not self.deferred:
            import threading

            self._watchdog = threading.Timer(self.exit_after_s, quiet_exit, args=(0,))
            self._watchdog.daemon = True
            self._watchdog.start()
            # rclpy's destroy_node can hang in the DDS layer holding the GIL (measured: 1 process in
            # about 150 shutdowns); then the timer above never runs, this C-level deadline still does.
            exit_after(self.exit_after_s + HARD_EXIT_GRACE_S, 0)

    def watch(self, node, future) -> None:
        """Complete `future` (result None) within 0.1 s of a signal, from a timer of `node`."""
        from rclpy.clock import Clock, ClockType

        def poke() -> None:
            if self.requested and not future.done():
                future.set_result(None)

        self.timer = node.create_timer(0.1, poke, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check(self) -> None:
        """Raise KeyboardInterrupt if a signal came."""
        if self.requested:
            raise KeyboardInterrupt

    def ignore(self) -> None:
        """Ignore SIGINT and SIGTERM from now on (cleanup)."""
        import signal

        for sig in self._previous:
            signal.signal(sig, signal.SIG_IGN)

    def restore(self) -> None:
        """Put back the handlers found at construction."""
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run_node(node_cls, args: list[str] | None = None, *, build_owns_data: bool = False) -> None:
    """main() of every node: init, spin (executor of $EVAROBOT_EXECUTOR), clean shutdown on Ctrl-C/SIGTERM.

    A signal while the node is being built (a fresh install compiles the kernels there, for a minute or
    more) ends the process at once with exit 0: nothing has run yet. A node whose build opens its data
    (`build_owns_data`: the recorder's bag) instead sees the signal once built (a second one ends it at
    once). Once running, a signal is a request (`Shutdown`) seen within one spin: the node is closed (the
    recorder's bag) and destroyed while its context is still valid, with further signals ignored. Exit
    code 0, no traceback. A node without data that has not ended STOP_WATCHDOG_S after the signal ends
    then, quietly, exit 0.
    A node that sets `exit_requested` (the plant with at_end: exit) ends as after a signal, exit 0.
    An EvarobotError (a bad parameter) prints one line and exits 2.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = Shutdown(deferred=True, exit_while_deferred=not build_owns_data,
                    exit_after_s=None if build_owns_data else STOP_WATCHDOG_S)
    node = executor = None
    code = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = node_cls()
        executor = make_executor()
        executor.add_node(node)
        stop.deferred = False
        stop.check()  # a signal that came while the node was being built
        # Not executor.spin(): the EventsExecutor's spin() of rclpy Kilted busy-loops; spin_once returns
        # after each callback, or after 0.2 s without one.
        while not stop.requested and not getattr(node, 'exit_requested', False):  # a plant's at_end: exit
            executor.spin_once(timeout_sec=0.2)
    except KeyboardInterrupt:
        pass
    except EvarobotError as err:
        print(f'{node_cls.__name__}: error: {err}', flush=True)
        code = 2
    finally:
        stop.ignore()
        if executor is not None:
            # While the context is valid: left to Executor.__del__, its guard condition's destroy could
            # come after the context's shutdown and print "Exception ignored ... InvalidHandle" at exit.
            executor.shutdown(timeout_sec=0)
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        raise SystemExit(code)
