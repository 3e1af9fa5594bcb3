"""`Layout`s of the contract's fixed-size message types, parametrised by their strings and lengths.

Each factory returns one shared, cached Layout per set of arguments (the bag writers encode window by
window): use it, never extend it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import TypeVar

from evarobot_lowlevel.interfaces.cdr import Layout

F = TypeVar('F', bound=Callable[..., Layout])


def _frozen(value: object) -> object:
    """Lists (of lists) as tuples, so that they can key the cache."""
    return tuple(_frozen(v) for v in value) if isinstance(value, (list, tuple)) else value


def _cached(factory: F) -> F:
    """Cache a layout factory on its (hashable-made) arguments."""
    cached = functools.lru_cache(maxsize=256)(factory)

    @functools.wraps(factory)
    def wrapper(*args: object) -> Layout:
        return cached(*(_frozen(a) for a in args))

    return wrapper  # type: ignore[return-value]


@_cached
def clock() -> Layout:
    """rosgraph_msgs/msg/Clock."""
    return Layout('rosgraph_msgs/msg/Clock').time('clock')


@_cached
def twist_stamped(frame_id: str) -> Layout:
    """geometry_msgs/msg/TwistStamped."""
    return (Layout('geometry_msgs/msg/TwistStamped').header(frame_id)
            .vector3('twist.linear').vector3('twist.angular'))


@_cached
def twist() -> Layout:
    """geometry_msgs/msg/Twist."""
    return Layout('geometry_msgs/msg/Twist').vector3('linear').vector3('angular')


@_cached
def joint_state(frame_id: str, names: Sequence[str], n_pos: int, n_vel: int, n_eff: int) -> Layout:
    """sensor_msgs/msg/JointState with known names and sequence lengths."""
    return (Layout('sensor_msgs/msg/JointState').header(frame_id).strings(names)
            .f64_seq('position', n_pos).f64_seq('velocity', n_vel).f64_seq('effort', n_eff))


@_cached
def float64_multi_array(dims: Sequence[tuple[str, int, int]], data_offset: int, n: int) -> Layout:
    """std_msgs/msg/Float64MultiArray with known layout dims (label, size, stride) and length."""
    lay = Layout('std_msgs/msg/Float64MultiArray').u32(len(dims))
    for label, size, stride in dims:
        lay.string(label).u32(size).u32(stride)
    return lay.u32(data_offset).f64_seq('data', n)


@_cached
def odometry(frame_id: str, child_frame_id: str) -> Layout:
    """nav_msgs/msg/Odometry."""
    return (Layout('nav_msgs/msg/Odometry').header(frame_id).string(child_frame_id)
            .vector3('pose.pose.position').quaternion('pose.pose.orientation')
            .field('pose.covariance', 'f8', 36)
            .vector3('twist.twist.linear').vector3('twist.twist.angular')
            .field('twist.covariance', 'f8', 36))


@_cached
def pose_stamped(frame_id: str) -> Layout:
    """geometry_msgs/msg/PoseStamped."""
    return (Layout('geometry_msgs/msg/PoseStamped').header(frame_id)
            .vector3('pose.position').quaternion('pose.orientation'))


@_cached
def inertia_stamped(frame_id: str) -> Layout:
    """geometry_msgs/msg/InertiaStamped."""
    lay = Layout('geometry_msgs/msg/InertiaStamped').header(frame_id).field('inertia.m').vector3('inertia.com')
    for name in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz'):
        lay.field(f'inertia.{name}')
    return lay


@_cached
def float64() -> Layout:
    """std_msgs/msg/Float64."""
    return Layout('std_msgs/msg/Float64').field('data')


@_cached
def tf_message(transforms: Sequence[tuple[str, str]]) -> Layout:
    """tf2_msgs/msg/TFMessage of one TransformStamped per (parent, child) frame pair; fields
    `t<i>.<TransformStamped field>`."""
    lay = Layout('tf2_msgs/msg/TFMessage').u32(len(transforms))
    for i, (parent, child) in enumerate(transforms):
        lay.time(f't{i}.header.stamp').string(parent).string(child)
        lay.vector3(f't{i}.transform.translation').quaternion(f't{i}.transform.rotation')
    return lay
