"""Core and node-local parameters as ROS parameters: declared with descriptors, typed, checked on every set."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from evarobot_lowlevel.errors import EvarobotError, ParameterError
from evarobot_lowlevel.nodes.parameter_table import NodeParam, matches
from evarobot_lowlevel.parameters import current_names, describe_range
from evarobot_lowlevel.sim.params import COMPONENTS, Scenario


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


def declare(node: Node, spec: NodeParam) -> Any:
    """Declare one node-local parameter of `nodes.parameter_table` with a descriptor; returns its value.

    Node-local parameters are read once at start, so they are read-only unless `spec.read_only` is False
    (`ros2 param set` then refuses them with rclpy's reason). A parameter with choices is checked at
    start (ParameterError) and, when it may change, on every set (refused with the allowed values).
    """
    name, default, allowed = spec.name, spec.default, spec.allowed()
    node.declare_parameter(name, default, descriptor(spec.doc, allowed, low=spec.low, high=spec.high,
                                                     integer=spec.integer, read_only=spec.read_only))
    value = node.get_parameter(name).value
    reason = type_error(name, type(default), value)
    if reason:
        raise ParameterError(reason)
    if not spec.read_only:
        node.add_on_set_parameters_callback(_type_check({name: type(default)}))
    if spec.choices and value not in spec.choices:
        raise ParameterError(f'{node.get_name()}: {name} = {value!r} is invalid: must be {allowed}')
    if spec.choices and not spec.read_only:
        node.add_on_set_parameters_callback(_choice_check(name, spec.choices, allowed))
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
    read-only. None: all may change. A start value given under a deprecated name (`--ros-args -p`, a parameter
    file) is the value of the name now (`parameters.current_names`).
    """
    changeable = None if runtime is None else tuple(runtime)
    types: dict[str, type] = {}
    lock_use_sim_time(node)
    for section in sections:
        cls = COMPONENTS[section]
        defaults = cls()
        given = start_values(node, cls)
        for field in dataclasses.fields(cls):
            name = cls.qualified(field.name)
            meta = field.metadata
            ftype = _ROS_TYPES[field.type if isinstance(field.type, str) else field.type.__name__]
            low, high = meta.get('low'), meta.get('high')
            numeric = ftype in (int, float) and low is not None and high is not None
            fixed = changeable is not None and not matches(name, changeable)
            desc = descriptor(meta.get('doc', ''), describe_range(field),
                              low=low if numeric else None, high=high if numeric else None,
                              integer=ftype is int, read_only=fixed)
            default = given.get(name, ftype(getattr(defaults, field.name)))
            node.declare_parameter(name, default, desc, ignore_override=name in given)
            types[name] = ftype
    wrong = [reason for name, kind in types.items()
             if (reason := type_error(name, kind, node.get_parameter(name).value))]
    if wrong:
        raise ParameterError('; '.join(wrong))
    node.add_on_set_parameters_callback(_type_check(types))


def start_values(node: Node, cls: type) -> dict[str, Any]:
    """Start values the node was given under a deprecated name of `cls`, by the name now (noted once).

    They win over a start value of the name now: rclpy merges every file and `-p` into one mapping, and a
    shipped file with the names now under a user's own one with the old names must not hide the user's.
    """
    overrides = node._parameter_overrides  # noqa: SLF001 - rclpy keeps its start values (-p, files) only here
    old = {name: overrides[name].value for name in cls.deprecated_names() if name in overrides}
    return current_names(old, [cls], node.get_name()) if old else {}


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
            if not matches(name, allowed):
                return SetParametersResult(successful=False, reason=f'{name} cannot change at run time')
        if not changes:
            return SetParametersResult(successful=True)
        try:
            scenario_of(node, sections, changes)
        except EvarobotError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    return callback
