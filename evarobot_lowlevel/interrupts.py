"""Exit codes after a handled Ctrl-C that stay what the code returns, under `python -m` too; a hard
deadline for a teardown that hangs inside the DDS layer; a child process that ends with its parent."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

# Set by a process of ours for the children that must not outlive it: `evarobot run --processes separate`
# for its node processes, `evarobot demo` for its live cases' `evarobot run`.
PARENT_PID_ENV = 'EVAROBOT_PARENT_PID'
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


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


def follow_parent() -> None:
    """A child started with $EVAROBOT_PARENT_PID gets SIGTERM when that process dies, even by SIGKILL: it
    closes as on Ctrl-C instead of running on. Linux only; elsewhere, or with the variable unset, a no-op."""
    parent = os.environ.get(PARENT_PID_ENV)
    if not parent or not sys.platform.startswith('linux'):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:  # it died before the request was made
        quiet_exit(0)


# struct sigevent of Linux (64 bytes): sigev_value, sigev_signo, sigev_notify, then for SIGEV_THREAD the
# function and its thread attributes.
class _SigEvent(ctypes.Structure):
    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int), ('notify', ctypes.c_int),
                ('function', ctypes.c_void_p), ('attributes', ctypes.c_void_p), ('pad', ctypes.c_int * 8)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [('sec', ctypes.c_long), ('nsec', ctypes.c_long)]


class _ITimerSpec(ctypes.Structure):
    _fields_ = [('interval', _TimeSpec), ('value', _TimeSpec)]


_SIGEV_THREAD, _CLOCK_MONOTONIC = 2, 1
_armed: list[ctypes.c_void_p] = []  # the timer of `exit_after`, kept alive


def exit_after(seconds: float, code: int = 0) -> bool:
    """End the process with `code` after `seconds`, from a thread that never needs the GIL.

    A node's teardown can hang inside rcl or the DDS layer while holding the GIL (rclpy's
    `destroy_node` does not release it), and then no Python thread, timer or signal handler runs again.
    A POSIX timer whose expiry starts a C thread that calls `_exit(code)` directly still ends the
    process. Output not flushed by then is lost: flush first. False where that is not available (not
    Linux with glibc); `faulthandler`'s deadline is the fallback there (exit code 1, with the stacks).
    """
    if not sys.platform.startswith('linux'):
        return _fallback(seconds)
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
        try:
            create, settime = libc.timer_create, libc.timer_settime
        except AttributeError:  # glibc before 2.34 keeps them in librt
            librt = ctypes.CDLL(ctypes.util.find_library('rt') or 'librt.so.1', use_errno=True)
            create, settime = librt.timer_create, librt.timer_settime
        event = _SigEvent(value=code, notify=_SIGEV_THREAD,
                          function=ctypes.cast(libc._exit, ctypes.c_void_p).value)
        timer = ctypes.c_void_p()
        if create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
            return _fallback(seconds)
        whole = int(seconds)
        spec = _ITimerSpec(value=_TimeSpec(whole, int((seconds - whole) * 1e9)))
        if settime(timer, 0, ctypes.byref(spec), None) != 0:
            return _fallback(seconds)
    except (OSError, AttributeError, ValueError):
        return _fallback(seconds)
    _armed.append(timer)
    return True


def _fallback(seconds: float) -> bool:
    import faulthandler

    faulthandler.dump_traceback_later(seconds, exit=True)
    return False
