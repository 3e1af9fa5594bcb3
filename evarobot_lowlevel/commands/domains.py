"""Free DDS domains on this machine, taken by a lock file so processes started side by side never meet.

A domain is held by an exclusive `flock` on `evarobot-dds-domain-N.lock`, released when the holder closes it or
exits. DDS domains are the machine's, not a user's or a shell's, so the locks live in the machine's lock folder
(`lock_folder`), whatever TMPDIR says; the files are opened read-only, so one user's lock file serves
another's process, and a lock file that cannot be opened counts as taken. Only domains whose Fast DDS ports stay
below Linux's ephemeral range are offered.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Collection
from pathlib import Path

CANDIDATES = (*range(1, 102), *range(215, 233))
LOCK_FOLDERS = ('/run/lock', '/tmp')  # machine-wide and writable by everyone where they exist (FHS)


def lock_folder() -> Path:
    """The folder of the domain locks: the first of LOCK_FOLDERS this process may write in, else the temp folder."""
    for folder in LOCK_FOLDERS:
        if os.path.isdir(folder) and os.access(folder, os.W_OK | os.X_OK):
            return Path(folder)
    return Path(tempfile.gettempdir())


def _open_lock(path: Path) -> int:
    """A descriptor to flock `path` on, the file made if missing. Read-only: flock needs no write access, so a
    lock file another user made (with their umask) serves everyone."""
    try:
        return os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return os.open(path, os.O_RDONLY | os.O_CREAT, 0o444)


def lock_domain(avoid: Collection[int] = (), start: int = 0) -> tuple[int, int]:
    """Lock a domain outside `avoid` that no other process here holds: (domain, lock file descriptor).

    The search begins at index `start` of CANDIDATES (a process id spreads concurrent callers); close the
    descriptor to release the domain. Raises OSError when every candidate is taken.
    """
    lock_dir = lock_folder()
    for i in range(len(CANDIDATES)):
        domain = CANDIDATES[(start + i) % len(CANDIDATES)]
        if domain in avoid:
            continue
        try:
            fd = _open_lock(lock_dir / f'evarobot-dds-domain-{domain}.lock')
        except OSError:  # no such file allowed there (or another user's, where the kernel refuses to open it)
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return domain, fd
    raise OSError(f'no free DDS domain on this machine (every lock in {lock_dir} is held)')


def env_domain() -> int | None:
    """This process's ROS_DOMAIN_ID as a number, None when unset or not a number."""
    try:
        return int(os.environ.get('ROS_DOMAIN_ID', ''))
    except ValueError:
        return None
