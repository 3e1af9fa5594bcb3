"""Exit codes after a handled Ctrl-C that stay what the code returns, under `python -m` too."""

from __future__ import annotations

import os
import sys


def forget_handled_interrupt() -> None:
    """Clear CPython's record of a KeyboardInterrupt that ended an exec'd string, once it is handled.

    A KeyboardInterrupt that leaves code run from a source string (`exec`/`eval` of a str, which numba
    and dataclasses do while compiling) sets a flag in the interpreter, and `python -m` then ends the
    process by SIGINT whatever exit code the program chose afterwards. Evaluating a string resets the
    flag; this one cannot be interrupted before it does.
    """
    exec('pass', {})  # noqa: S102 - a constant string, run only for the reset described above


def quiet_exit(code: int) -> None:
    """End the process now with `code`, output flushed, no finalizer run (half-built or hung objects)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, RuntimeError):  # closed, or a flush already under way (reentrant)
            pass
    os._exit(code)
