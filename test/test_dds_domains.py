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
    """A folder where the last candidate's lock file would be (as root, no file mode keeps this process out):
    the search skips that domain instead of failing."""
    last = CANDIDATES[-1]
    blocker = lock_folder() / f'evarobot-dds-domain-{last}.lock'
    try:
        blocker.mkdir()
    except FileExistsError:
        pytest.skip(f'{blocker} exists: another process uses that domain')
    try:
        domain, fd = lock_domain(start=len(CANDIDATES) - 1)
        os.close(fd)
        assert domain != last
    finally:
        blocker.rmdir()
