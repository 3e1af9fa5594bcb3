"""Exceptions raised by evarobot_lowlevel."""

from __future__ import annotations


class EvarobotError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(EvarobotError, ValueError):
    """A parameter (flag, YAML entry or ROS parameter) is unknown, of the wrong type or out of range."""


class BagError(EvarobotError):
    """A bag cannot be written, read or understood."""


class DiskFullError(BagError):
    """A bag writer stopped because its disk is full (what was written before is kept, recoverable)."""
