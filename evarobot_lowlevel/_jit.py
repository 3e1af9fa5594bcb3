"""Optional numba: kernels are plain Python that numba compiles when it is importable.

Set EVAROBOT_NO_NUMBA=1 to run the same kernels as plain Python (slow, but needs no compiler).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

ENABLED = False
if os.environ.get('EVAROBOT_NO_NUMBA', '') not in ('1', 'true', 'yes'):
    try:
        import numba

        ENABLED = True
    except ImportError:  # pragma: no cover - depends on the install
        ENABLED = False


def kernel(func: F) -> F:
    """Compile `func` with numba (cached, nogil) when available; otherwise return it unchanged."""
    if ENABLED:
        return numba.njit(cache=True, nogil=True)(func)  # type: ignore[no-any-return]
    return func


def parallel_kernel(func: F) -> F:
    """Like `kernel`, with numba's parallel loops (`prange`) enabled."""
    if ENABLED:
        return numba.njit(cache=True, nogil=True, parallel=True)(func)  # type: ignore[no-any-return]
    return func


if ENABLED:
    prange = numba.prange
else:
    prange = range
