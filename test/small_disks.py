"""A tmpfs for a test: a disk with little room for bytes or for files (tests run as root here)."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest


@contextlib.contextmanager
def tmpfs(folder: Path, size: str, files: int | None = None) -> Iterator[Path]:
    """A tmpfs of `size` at `folder` for the block, with room for exactly `files` files if given (skip the
    test where it cannot be mounted, or where that many inodes do not hold that many files)."""
    folder.mkdir(exist_ok=True)
    options = f'size={size}' if files is None else f'size={size},nr_inodes={files + 1}'
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(folder)], capture_output=True,
                          text=True)
    if done.returncode:
        pytest.skip(f'cannot mount a tmpfs: {done.stderr.strip()}')
    try:
        if files is not None:
            _probe(folder, files)
        yield folder
    finally:
        subprocess.run(['umount', '-l', str(folder)], check=False)


def _probe(folder: Path, files: int) -> None:
    """Skip unless `folder` takes exactly `files` new files (the root inode counts on some kernels, not others)."""
    made = 0
    with contextlib.suppress(OSError):
        for made in range(files + 2):
            (folder / f'probe{made}').touch()
        made += 1
    for probe in folder.glob('probe*'):
        probe.unlink()
    if made != files:
        pytest.skip(f'a tmpfs of nr_inodes={files + 1} holds {made} files here, not {files}')
