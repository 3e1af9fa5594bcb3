"""Console scripts of the nodes: a light module, so a Ctrl-C or SIGTERM while a node is still importing
rclpy and its kernels ends it quietly (exit 0) instead of with a KeyboardInterrupt traceback.

    python -m evarobot_lowlevel.nodes plant_node --ros-args ...   # the same as the console script
"""

from __future__ import annotations

import importlib
import signal
import sys

NODES = ('plant_node', 'controller_node', 'estimator_node', 'trajectory_node', 'recorder_node')


class _Stop(BaseException):
    """SIGTERM before rclpy took over the signals."""


def _stop(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    raise _Stop


def start(name: str, args: list[str] | None = None) -> int:
    """Import node module `name` and run its main(); a signal during the import is a clean exit 0."""
    previous = signal.signal(signal.SIGTERM, _stop)
    try:
        module = importlib.import_module(f'evarobot_lowlevel.nodes.{name}')
    except (KeyboardInterrupt, _Stop):
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)  # rclpy.init installs its own
    try:
        module.main(args)
    except KeyboardInterrupt:  # a signal between two of rclpy's handlers' lifetimes
        return 0
    return 0


def plant_node() -> int:
    """Console script `plant_node`."""
    return start('plant_node')


def controller_node() -> int:
    """Console script `controller_node`."""
    return start('controller_node')


def estimator_node() -> int:
    """Console script `estimator_node`."""
    return start('estimator_node')


def trajectory_node() -> int:
    """Console script `trajectory_node`."""
    return start('trajectory_node')


def recorder_node() -> int:
    """Console script `recorder_node`."""
    return start('recorder_node')


def main(argv: list[str] | None = None) -> int:
    """`python -m evarobot_lowlevel.nodes NAME [--ros-args ...]`."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in NODES:
        print(f'usage: python -m evarobot_lowlevel.nodes {{{"|".join(NODES)}}} [--ros-args ...]', file=sys.stderr)
        return 2
    return start(argv[0], [sys.argv[0], *argv[1:]])
