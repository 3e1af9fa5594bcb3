"""Every node's parameters, declared once: the node-local ones with type, default, range, unit and description,
the core sections each node declares and which of its parameters may change at run time.

ROS-free: the nodes declare from it (`ros_parameters.declare`), and `evarobot_lowlevel.parameters_doc` writes
config/evarobot.yaml and docs/parameters.md from it and from the core dataclasses.
"""

from __future__ import annotations

import dataclasses

from evarobot_lowlevel.interfaces.contract import STAMP_TOLERANCE_S, STORAGES

PLANT_MODES = ('lockstep', 'realtime', 'async')
AT_END = ('hold', 'exit')  # what the plant does at the end of its scenario


@dataclasses.dataclass(frozen=True)
class NodeParam:
    """One node-local parameter; its type is the default's, its range inclusive (or string choices)."""

    name: str
    default: bool | int | float | str
    doc: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    unit: str = ''
    read_only: bool = True  # read once at start: `ros2 param set` refuses it

    @property
    def integer(self) -> bool:
        """The parameter is an integer (not a bool)."""
        return isinstance(self.default, int) and not isinstance(self.default, bool)

    def allowed(self) -> str:
        """The allowed values as the descriptor's additional_constraints say them ('' = any of the type)."""
        if self.choices:
            return 'one of ' + '|'.join(self.choices)
        if self.low is not None:
            return f'{"an integer" if self.integer else "a number"} in [{self.low}, {self.high}]'
        return ''


@dataclasses.dataclass(frozen=True)
class NodeTable:
    """What one node declares: its own parameters, the core sections, and the core names it applies live."""

    description: str
    local: tuple[NodeParam, ...]
    sections: tuple[str, ...] = ()  # keys of sim.params.COMPONENTS
    runtime: tuple[str, ...] = ()  # core names (or `section.` prefixes) that may change; the others are read-only

    def live(self, name: str) -> bool:
        """The node applies a change of core parameter `name` while running (else it is read-only there)."""
        return matches(name, self.runtime)


def matches(name: str, allowed: tuple[str, ...]) -> bool:
    """`name` is one of `allowed` or starts with one of its `section.` prefixes."""
    return any(name == a or (a.endswith('.') and name.startswith(a)) for a in allowed)


def _by_name(*specs: NodeParam) -> dict[str, NodeParam]:
    """Parameters keyed by name."""
    return {spec.name: spec for spec in specs}


# The joint_states guard of the controller and the estimator (nodes.guard).
JOINT_STATES_GUARD = _by_name(
    NodeParam('guard.ignore_suspect_joint_states', True, 'ignore joint_states while a second node publishes them, '
              'and those whose stamp does not increase (reported as a diagnostics ERROR either way)'),
    NodeParam('guard.watch_period_s', 0.1, 'wall seconds between two looks at the publishers of joint_states',
              low=0.01, high=60.0, unit='s'),
)
# The plant's wheel_voltage_cmd guard (nodes.command_guard).
COMMAND_GUARD = _by_name(
    NodeParam('command_publisher', 'controller', 'the only node whose wheel_voltage_cmd is applied: a name in the '
              'plant namespace, or a fully qualified one'),
    NodeParam('guard.watch_period_s', 0.1, 'wall seconds between two looks at the publishers of wheel_voltage_cmd '
              'and joint_states', low=0.01, high=60.0, unit='s'),
)

PLANT = _by_name(
    NodeParam('mode', 'lockstep', 'lockstep: step when the command arrives; realtime: lockstep paced to the wall '
              'clock at real_time_factor; async: step on a wall timer', choices=PLANT_MODES),
    NodeParam('real_time_factor', 1.0, 'realtime: sim seconds per wall second', low=0.001, high=1000.0),
    NodeParam('command_timeout_s', 0.1, 'no command for this long (plant time) -> 0 V', low=0.0, high=10.0,
              unit='s'),
    NodeParam('lockstep_timeout_s', 0.05, 'lockstep: wall time to wait for the command of a step before stepping '
              'with the held one', low=0.0001, high=10.0, unit='s'),
    NodeParam('odom_rate_hz', 50.0, 'odom and ground_truth rate (plant time)', low=0.1, high=1000.0, unit='Hz'),
    NodeParam('wait_for_subscribers', 1, 'start once joint_states has this many subscribers (0 = at once)',
              low=0, high=100),
    NodeParam('clock_every_steps', 10, 'lockstep and realtime: publish /clock every this many steps (1: every step, '
              'slower; nodes compute on the message stamps)', low=1, high=1000000),
    NodeParam('publish_clock', True, 'lockstep: publish /clock (global: with several robots on one domain only one '
              'plant should)'),
    NodeParam('autostart', True, 'start by itself (else call start())'),
    NodeParam('stop_at_end', True, 'stop stepping after sim.duration_s'),
    NodeParam('at_end', 'hold', 'after sim.duration_s: hold (stay up with the final /diagnostics until stopped, as '
              '`evarobot run` needs) or exit (end the process, exit 0)', choices=AT_END),
)

CONTROLLER = _by_name(
    NodeParam('cmd_vel_timeout_s', 0.5, 'cmd_vel older than this -> brake to zero', low=0.0, high=100.0, unit='s'),
    NodeParam('use_stamped_cmd_vel', True, 'cmd_vel is TwistStamped (else Twist); cmd_vel_unstamped (Twist) is '
              'followed either way'),
    NodeParam('cmd_vel_stamp_tolerance_s', STAMP_TOLERANCE_S, "a cmd_vel stamp further than this from the graph's "
              'time is on another clock: the command is timed by its arrival', low=0.0, high=1e9, unit='s'),
    NodeParam('sync_cmd_vel', True, 'pair each joint_states with the cmd_vel of the same stamp when cmd_vel is '
              'published ahead (lockstep)'),
    NodeParam('cmd_vel_wait_s', 0.02, 'sync: longest wall-clock wait for the cmd_vel of a step', low=0.0,
              high=10.0, unit='s'),
    NodeParam('bumpless_start', True, 'integrators start at the voltages holding the trajectory start velocity'),
)

ESTIMATOR = _by_name(
    NodeParam('use_stamped_cmd_vel', True, 'cmd_vel is TwistStamped (else Twist)'),
    NodeParam('max_pending', 20000, 'at most this many samples wait for their cmd_vel (a memory bound); then the '
              'oldest is left out (counted in reference_late)', low=1, high=100000),
    NodeParam('reference_wait_s', 4.0, "a sample waits for the cmd_vel of its stamp until it has waited this wall "
              "time with no cmd_vel coming (time outside this node's callbacks, its process running), then it is "
              'left out and counted in reference_late (a backlog after a stall brings its cmd_vel late: a reliable '
              "reader's lost messages come again at its writer's next heartbeat, every 3 s in Fast DDS); 0: outside "
              'commands, each sample used at once with the newest', low=0.0, high=60.0, unit='s'),
    NodeParam('joint_states_silence_s', 2.0, 'an error is logged when no joint_states came for this wall time while '
              'cmd_vel still comes', low=0.1, high=3600.0, unit='s'),
    NodeParam('diagnostics_rate_hz', 1.0, '/diagnostics rate (samples)', low=0.01, high=100.0, unit='Hz'),
)

TRAJECTORY = _by_name(
    NodeParam('use_stamped_cmd_vel', True, 'publish TwistStamped (else Twist)'),
    NodeParam('lookahead_steps', 1, 'cmd_vel is published this many control steps ahead of the measurement that '
              'triggers it', low=0, high=1000),
    NodeParam('pose_rate_hz', 50.0, 'reference/pose rate', low=0.1, high=1000.0, unit='Hz'),
    NodeParam('excitation_stale_s', 2.0, "trajectory.excitation auto: the estimator's wish (its /diagnostics "
              '`wants_excitation`) counts for this much stamp time; older, or none heard, the gate closes',
              low=0.01, high=3600.0, unit='s'),
)

RECORDER = _by_name(
    NodeParam('bag_path', '', 'bag folder to create (must not exist); empty = evarobot_<pid>'),
    NodeParam('storage', 'mcap', 'storage plugin', choices=tuple(STORAGES)),
    NodeParam('queue_depth', 0, 'subscription queue depth; 0: keep all (reliable DDS then never drops a sample the '
              'recorder has not taken yet)', low=0, high=10000000),
    NodeParam('chunk_s', 0.25, 'an MCAP chunk is closed at least this often, in plant and in wall time (at most this '
              'much is lost when the recorder is killed)', low=0.01, high=10.0, unit='s'),
    NodeParam('max_bag_duration_s', 0.0, 'start a new storage file after this much bag time (0: one file, as ros2 '
              'bag record)', low=0.0, high=1e9, unit='s'),
    NodeParam('max_bag_size_bytes', 0, 'start a new storage file at this size (0: one file)', low=0, high=2**62,
              unit='B'),
    NodeParam('writer_thread', False, 'write the bag from a thread of its own (the executor never waits for the '
              'disk; slower in one process: GIL)'),
    NodeParam('custom_data', '', "JSON object of strings for metadata.yaml's custom_data (evarobot run: the "
              "simulated robot's plant truth)"),
)

PAYLOAD_RUNTIME = ('payload.mass_kg', 'payload.com_x_m', 'payload.inertia_kg_m2', 'payload.changes')
_MODEL = ('motor', 'robot')
_PLANT_PARTS = ('plant_motor', 'plant_left', 'plant_right', 'plant_robot', 'plant_thermal', 'current_sensor')

# Node name (as each node names itself) -> what it declares, in the order it declares it.
NODES: dict[str, NodeTable] = {
    'plant': NodeTable(
        'the simulated robot: motors, wheels, encoders, joint_states, odom, /clock',
        (*PLANT.values(), *COMMAND_GUARD.values()),
        (*_MODEL, 'payload', 'disturbance', 'encoder', 'joint_states', 'trajectory', 'limits', 'sim', *_PLANT_PARTS),
        PAYLOAD_RUNTIME),
    # The controller needs the trajectory's start and the plant's constants for its bumpless start only.
    'controller': NodeTable(
        'the wheel-speed PI controller with the command limits and the feedforward',
        (*CONTROLLER.values(), *JOINT_STATES_GUARD.values()),
        ('controller', 'limits', *_MODEL, 'payload', 'trajectory', 'joint_states', 'sim'),
        ('controller.', 'limits.')),
    'estimator': NodeTable(
        'the online payload and inertia estimator',
        (*ESTIMATOR.values(), *JOINT_STATES_GUARD.values()),
        ('estimator', *_MODEL, 'encoder', 'joint_states', 'sim'),
        ('estimator.',)),
    # The trajectory and the plant check the reference against limits and motors (time scaling).
    'trajectory': NodeTable(
        'the reference trajectory: cmd_vel, reference/pose, reference/path',
        tuple(TRAJECTORY.values()),
        ('trajectory', 'limits', *_MODEL, 'payload', 'joint_states', 'sim')),
    'recorder': NodeTable('the bag recorder of every contract topic', tuple(RECORDER.values())),
}
