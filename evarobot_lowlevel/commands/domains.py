"""Free DDS domains on this machine, taken by a lock file so processes started side by side never meet.

A domain is held by an exclusive `flock` on `evarobot-dds-domain-N.lock` in the temp folder, released when the
holder closes it or exits. Only domains whose Fast DDS ports stay below Linux's ephemeral range are offered.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Collection
from pathlib import Path

CANDIDATES = (*range(1, 102), *range(215, 233))


def lock_domain(avoid: Collection[int] = (), start: int = 0) -> tuple[int, int]:
    """Lock a domain outside `avoid` that no other process here holds: (domain, lock file descriptor).

    The search begins at index `start` of CANDIDATES (a process id spreads concurrent callers); close the
    descriptor to release the domain. Raises OSError when every candidate is taken.
    """
    lock_dir = Path(tempfile.gettempdir())
    for i in range(len(CANDIDATES)):
        domain = CANDIDATES[(start + i) % len(CANDIDATES)]
        if domain in avoid:
            continue
        fd = os.open(lock_dir / f'evarobot-dds-domain-{domain}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return domain, fd
    raise OSError('no free DDS domain on this machine (every lock in the temp folder is held)')


def env_domain() -> int | None:
    """This process's ROS_DOMAIN_ID as a number, None when unset or not a number."""
    try:
        return int(os.environ.get('ROS_DOMAIN_ID', ''))
    except ValueError:
        return None
