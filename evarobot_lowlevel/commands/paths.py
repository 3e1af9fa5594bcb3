"""Output and input paths of the bag commands: never empty, never silently overwritten."""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

from evarobot_lowlevel.errors import EvarobotError


def nonempty(text: str) -> str:
    """argparse type: a path that is not empty (nor only blanks)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('empty path')
    if '\x00' in text:
        raise argparse.ArgumentTypeError('path contains a NUL byte')
    return text


def add_overwrite(parser: argparse.ArgumentParser) -> None:
    """The --overwrite flag."""
    parser.add_argument('--overwrite', action='store_true', help='replace existing output files or folders')


def prepare_output(path: str | Path, flag: str, *, overwrite: bool, folder: bool) -> Path:
    """Refuse an existing output (removed with `overwrite`) and a parent that is missing or read-only."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path('.')
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise EvarobotError(f'{flag} {path}: exists already (give --overwrite to replace it)')
        if path.is_dir() != folder and not path.is_symlink():
            raise EvarobotError(f'{flag} {path}: exists and is not a {"folder" if folder else "file"}')
        try:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        except OSError as err:
            raise EvarobotError(f'{flag} {path}: cannot replace: {err.strerror or err}') from None
    if not parent.is_dir():
        raise EvarobotError(f'{flag} {path}: folder {parent} does not exist')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise EvarobotError(f'{flag} {path}: folder {parent} is not writable')
    return path
