"""The DDS domain locks are the machine's: processes with different temp folders never take the same domain,
and a lock file that cannot be opened counts as taken."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from evarobot_lowlevel.commands.domains import CANDIDATES, lock_domain, lock_folder

HOLD = '''
import sys
from evarobot_lowlevel.commands.domains import lock_domain
domain, fd = lock_domain(start=0)
print(domain, flush=True)
sys.stdin.read()  # hold the lock until the test closes stdin
'''


@pytest.mark.timeout(60)
def test_processes_with_different_temp_folders_take_different_domains(tmp_path: Path) -> None:
    """Both start their search at the same candidate, each with a TMPDIR of its own: the second must not get
    the domain the first holds."""
    holders = []
    try:
        for name in ('a', 'b'):
            folder = tmp_path / name
            folder.mkdir()
            child = subprocess.Popen([sys.executable, '-c', HOLD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, env={**os.environ, 'TMPDIR': str(folder)})
            holders.append(child)
            line = child.stdout.readline()
            assert line.strip().isdigit(), line
            child.domain = int(line)
        assert holders[0].domain != holders[1].domain
        assert not [*(tmp_path / 'a').iterdir(), *(tmp_path / 'b').iterdir()]  # no lock in either TMPDIR
    finally:
        for child in holders:
            child.stdin.close()
            child.wait(timeout=20)


@pytest.mark.timeout(60)
def test_a_lock_file_that_cannot_be_opened_counts_as_taken() -> None:
    """A free domain's lock path swapped for a link into a folder that does not exist (as root, no file mode keeps
    this process out), its old file's lock held meanwhile: the search skips that domain instead of failing."""
    domain, held = lock_domain(start=len(CANDIDATES) - 1)  # no one takes it while this lock is held
    blocker = lock_folder() / f'evarobot-dds-domain-{domain}.lock'
    blocker.unlink()
    blocker.symlink_to('/nonexistent-evarobot-folder/lock')
    try:
        other, fd = lock_domain(start=CANDIDATES.index(domain))
        os.close(fd)
        assert other != domain
    finally:
        blocker.unlink()
        os.close(held)


OTHER_USER = '''
import fcntl, sys
exec(open(sys.argv[1]).read())  # domains.py on its own (stdlib only): this user cannot reach the environment
fd = _open_lock(Path(sys.argv[2]))
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
print('locked')
'''


@pytest.mark.timeout(60)
@pytest.mark.skipif(os.geteuid() != 0 or not Path('/usr/bin/python3').exists(),
                    reason='needs root to run a child as another user, and a system python3 that user can start')
def test_another_users_lock_file_locks_read_only() -> None:
    """A lock file made by one user (0644, their umask) is opened and locked by another: read-only, which is all
    flock needs, so one user's stale lock files never keep another user's processes from those domains."""
    import tempfile

    import evarobot_lowlevel.commands.domains as domains

    folder = Path(tempfile.mkdtemp(dir='/tmp'))
    try:
        folder.chmod(0o755)
        path = folder / 'evarobot-dds-domain-1.lock'
        path.touch()
        path.chmod(0o644)
        done = subprocess.run(['/usr/bin/python3', '-c', OTHER_USER, domains.__file__, str(path)], capture_output=True,
                              text=True, cwd='/', preexec_fn=lambda: os.setuid(65534), timeout=30)
        assert done.returncode == 0 and done.stdout.strip() == 'locked', done.stderr[-1000:]
    finally:
        for child in folder.iterdir():
            child.unlink()
        folder.rmdir()
