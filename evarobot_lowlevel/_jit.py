"""Optional numba: kernels are plain Python that numba compiles when it is importable.

Set EVAROBOT_NO_NUMBA=1 to run the same kernels as plain Python (slow, but needs no compiler).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar('F', bound=Callable[..., Any])


KERNEL_PACKAGES = ('model', 'control', 'estimation', 'sim', 'trajectory')  # every kernel's source is under these


def source_hash(root: Path) -> str:
    """Hash of `_jit.py` and every module under KERNEL_PACKAGES of the package folder `root`, subpackages too.

    numba's cache only tracks a kernel's own file, not its callees, so any edit there starts a new cache.
    """
    digest = hashlib.sha1()
    paths = [root / '_jit.py']
    for sub in KERNEL_PACKAGES:
        paths.extend(sorted(p for p in (root / sub).rglob('*.py') if '__pycache__' not in p.parts))
    for path in paths:
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _source_hash() -> str:
    """`source_hash` of this package's own sources."""
    return source_hash(Path(__file__).resolve().parent)


def _cache_dir() -> str:
    """A numba cache folder per source version (user cache, or the temp folder)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    if not os.access(os.path.dirname(base) if not os.path.isdir(base) else base, os.W_OK):
        base = tempfile.gettempdir()
    return os.path.join(base, 'evarobot_lowlevel', f'numba-{_source_hash()}')


ENABLED = False
# Fused multiply-add and reciprocal division only: no reassociation, NaN and inf keep their meaning.
FASTMATH = {'contract', 'arcp'}
if os.environ.get('EVAROBOT_NO_NUMBA', '') not in ('1', 'true', 'yes'):
    os.environ.setdefault('NUMBA_CACHE_DIR', _cache_dir())
    try:
        import numba

        ENABLED = True
    except ImportError:  # pragma: no cover - depends on the install
        ENABLED = False


def kernel(func: F) -> F:
    """Compile `func` with numba (cached, nogil) when available, otherwise return it unchanged.

    Compiled once per signature, as a function its callers call: one compile serves every call site,
    where inlining each kernel into each caller multiplies the code numba types and LLVM optimises
    (docs/performance.md, "First run").
    """
    if ENABLED:
        return numba.njit(cache=True, nogil=True, fastmath=FASTMATH)(func)  # type: ignore[no-any-return]
    return func


def inline_kernel(func: F) -> F:
    """Like `kernel`, but inlined into each caller (numba IR), so it is compiled again at every call site.

    Where the results depend on it: `FASTMATH` contracts a multiply and an add into one rounding only
    within one function, so what the closed loop (sim/kernel.py) computes from the reference, the
    excitation and the estimators' updates is bit for bit the same only with them inlined into it. The
    small plant, PI, odometry and stamp-clock steps it runs every period are inlined too
    (docs/performance.md, "First run").
    """
    if ENABLED:
        return numba.njit(cache=True, nogil=True, fastmath=FASTMATH, inline='always')(func)  # type: ignore[no-any-return]
    return func


cold_kernel = kernel  # the same as `kernel`; marks one that must stay a function of its own (rare or large paths)


def prange_body_kernel(func: F) -> F:
    """Like `kernel`, with numpy's error model (a float division by zero gives inf or NaN), as numba
    compiles the body of a prange loop: for the function such a loop calls per item, so that it computes
    what its code inlined into the loop computed (sim/kernel.py `simulate_robot`)."""
    if ENABLED:
        return numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model='numpy')(func)  # type: ignore[no-any-return]
    return func


def parallel_kernel(func: F) -> F:
    """Like `kernel`, with numba's parallel loops (`prange`) enabled."""
    if ENABLED:
        return numba.njit(cache=True, nogil=True, parallel=True, fastmath=FASTMATH)(func)  # type: ignore[no-any-return]
    return func


if ENABLED:
    prange = numba.prange
else:
    prange = range
