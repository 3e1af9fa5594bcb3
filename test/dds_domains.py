"""Free DDS domains for tests: never hard-coded, so parallel runs (make test, colcon test, CI) don't meet.

A domain is taken by locking `evarobot-dds-domain-N.lock` in the machine's lock folder (fcntl, released when the
holder exits or the test ends), so two test processes on one machine never share a domain. Only the
domains whose Fast DDS ports stay below Linux's ephemeral range are used (1-101, 215-232).
"""

from __future__ import annotations

import os

from evarobot_lowlevel.commands.domains import CANDIDATES, env_domain, lock_domain

_held: dict[int, int] = {}  # domain -> file descriptor of its lock
_kept: set[int] = set()  # domains held for the whole process (module-level environments)


def free_domain(keep: bool = False) -> int:
    """Lock and return a DDS domain that no other process on this machine holds (`keep`: past this test)."""
    own = env_domain()  # the domain this test process was started with: its children avoid it
    try:
        domain, fd = lock_domain({own, *_held}, start=os.getpid() % len(CANDIDATES))
    except OSError as err:
        raise RuntimeError(str(err)) from None
    _held[domain] = fd
    if keep:
        _kept.add(domain)
    return domain


def release_all() -> None:
    """Release every domain this process holds for the current test only."""
    for domain in [d for d in _held if d not in _kept]:
        os.close(_held.pop(domain))
