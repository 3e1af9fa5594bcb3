"""Free DDS domains for tests: never hard-coded, so parallel runs (make test, colcon test, CI) don't meet.

A domain is taken by locking `evarobot-dds-domain-N.lock` in the temp folder (fcntl, released when the
holder exits or the test ends), so two test processes on one machine never share a domain. Only the
domains whose Fast DDS ports stay below Linux's ephemeral range are used (1-101, 215-232).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

CANDIDATES = [*range(1, 102), *range(215, 233)]
_held: dict[int, int] = {}  # domain -> file descriptor of its lock
_kept: set[int] = set()  # domains held for the whole process (module-level environments)


def _own_domain() -> int | None:
    """The ROS_DOMAIN_ID this test process was started with (its children avoid it)."""
    try:
        return int(os.environ.get('ROS_DOMAIN_ID', ''))
    except ValueError:
        return None


def free_domain(keep: bool = False) -> int:
    """Lock and return a DDS domain that no other process on this machine holds (`keep`: past this test)."""
    own = _own_domain()
    lock_dir = Path(tempfile.gettempdir())
    start = os.getpid() % len(CANDIDATES)
    for i in range(len(CANDIDATES)):
        domain = CANDIDATES[(start + i) % len(CANDIDATES)]
        if domain == own or domain in _held:
            continue
        fd = os.open(lock_dir / f'evarobot-dds-domain-{domain}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held[domain] = fd
        if keep:
            _kept.add(domain)
        return domain
    raise RuntimeError('no free DDS domain on this machine')


def release_all() -> None:
    """Release every domain this process holds for the current test only."""
    for domain in [d for d in _held if d not in _kept]:
        os.close(_held.pop(domain))
