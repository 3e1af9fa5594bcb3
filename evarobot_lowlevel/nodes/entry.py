"""Console scripts of the nodes: a light module, so a Ctrl-C or SIGTERM while a node is still importing
rclpy, numpy and numba ends it quietly (exit 0) instead of with a KeyboardInterrupt traceback, or with
"Exception ignored" lines from objects the interrupted import left half-built.

    python -m evarobot_lowlevel.nodes plant_node --ros-args ...   # the same as the console script
"""

from __future__ import annotations

import importlib
import signal
import sys

from evarobot_lowlevel.interrupts import follow_parent, forget_handled_interrupt, quiet_exit

NODES = ('plant_node', 'controller_node', 'estimator_node', 'trajectory_node', 'recorder_node')
def _exit_now(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    quiet_exit(0)  # nothing to clean up yet; no finalizer of a half-imported module runs


def start(name: str, args: list[str] | None = None) -> int:
    """Import node module `name` and run its main(); a signal during the import is a clean exit 0."""
    previous = {sig: signal.signal(sig, _exit_now) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        module = importlib.import_module(f'evarobot_lowlevel.nodes.{name}')
    finally:
        for sig, handler in previous.items():  # main() installs its own (nodes/process.py: Shutdown)
            signal.signal(sig, handler)
    try:
        module.main(args)
    except KeyboardInterrupt:  # a signal between two of rclpy's handlers' lifetimes
        pass
    finally:  # a handled Ctrl-C ends with exit 0, not SIGINT (evarobot_lowlevel/interrupts.py)
        forget_handled_interrupt()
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
    follow_parent()
    return start(argv[0], [sys.argv[0], *argv[1:]])
