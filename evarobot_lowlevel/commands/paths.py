"""Output and input paths of the commands: never empty, never over or around an input, never silently
overwritten, and `--overwrite` replaces only what evarobot made (docs/data_safety.md)."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from evarobot_lowlevel.errors import EvarobotError

MARKER = '.evarobot-output'  # in every output folder a command made: --overwrite may replace that folder
CSV_HEAD = 'time_s,'  # how a CSV of `evarobot estimate` starts


def nonempty(text: str) -> str:
    """argparse type: a path that is not empty (nor only blanks)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('empty path')
    if '\x00' in text:
        raise argparse.ArgumentTypeError('path contains a NUL byte')
    return text


def add_overwrite(parser: argparse.ArgumentParser) -> None:
    """The --overwrite flag."""
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an output an earlier evarobot command made (never anything else)')


def _real(path: Path) -> Path:
    """Absolute path with every symlink of its existing part resolved."""
    try:
        return Path(os.path.realpath(path))
    except (OSError, ValueError):
        return Path(os.path.abspath(path))


def bag_root(path: str | Path) -> Path:
    """The folder a bag input stands for: the bag folder itself, or the folder of a bag's storage file."""
    real = _real(Path(path))
    if real.is_file() and real.suffix in ('.mcap', '.db3', '.yaml') and (real.parent / 'metadata.yaml').is_file():
        return real.parent
    return real


def _is_bag_folder(folder: Path) -> bool:
    meta = folder / 'metadata.yaml'
    try:
        if not meta.is_file():
            return False
        with open(meta, 'rb') as fh:
            return b'rosbag2_bagfile_information' in fh.read(4096)
    except OSError:
        return False


def _relation(out: Path, inp: Path) -> str | None:
    """How output `out` overlaps input `inp` (both real paths), or None."""
    if out == inp:
        return 'is'
    if out.is_relative_to(inp):
        return 'lies inside'
    if inp.is_relative_to(out):
        return 'contains'
    return None


def _ours(path: Path, folder: bool) -> bool:
    """Whether `path` is an output an evarobot command wrote (the only kind --overwrite replaces)."""
    if folder:
        return path.is_dir() and (path / MARKER).is_file()
    try:
        with open(path, 'rb') as fh:
            head = fh.read(64).lstrip()
    except OSError:
        return False
    return head.startswith(b'{') or head.startswith(CSV_HEAD.encode())


def _probe(parent: Path) -> str | None:
    """Why nothing can be created in `parent` (None: a file could be made there)."""
    try:
        fd, name = tempfile.mkstemp(prefix='.evarobot-probe-', dir=parent)
    except OSError as err:
        return err.strerror or str(err)
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)
    return None


@dataclass
class Output:
    """One output path of a command: a folder (a bag, an analysis) or a file (JSON, CSV)."""

    path: Path
    flag: str
    folder: bool
    replaces: bool = False  # an earlier evarobot output is there and is replaced once the new one is complete
    aside: Path | None = None


def check_output(path: str | Path, flag: str, *, folder: bool, overwrite: bool,
                 inputs: Iterable[str | Path] = (), others: Sequence[Output] = ()) -> Output:
    """EvarobotError (one line) unless `path` can be written: not an input, not around or inside one, not
    inside a bag, not over another output, nothing there (or, with `overwrite`, an evarobot output), and
    its folder exists and takes a new file. Touches nothing."""
    path = Path(path)
    real = _real(path)
    for inp in inputs:
        root = bag_root(inp)
        how = _relation(real, root)
        if how is not None:
            raise EvarobotError(f'{flag} {path}: {how} the input {inp}; choose a path outside it')
    for other in others:
        how = _relation(real, _real(other.path))
        if how is not None:
            raise EvarobotError(f'{flag} {path}: {how} the {other.flag} output {other.path}')
    for parent in real.parents:
        if _is_bag_folder(parent):
            raise EvarobotError(f'{flag} {path}: lies inside the bag {parent}; choose a path outside it')
    replaces = False
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise EvarobotError(f'{flag} {path}: exists already (give --overwrite to replace an earlier evarobot output)')
        if path.is_symlink():
            raise EvarobotError(f'{flag} {path}: is a symbolic link; not replacing it')
        if folder and not path.is_dir():
            raise EvarobotError(f'{flag} {path}: exists and is not a folder')
        if not folder and not path.is_file():
            raise EvarobotError(f'{flag} {path}: exists and is not a regular file')
        if not _ours(path, folder):
            what = f'a folder without {MARKER}' if folder else 'a file that is not a JSON or CSV evarobot writes'
            raise EvarobotError(f'{flag} {path}: was not made by evarobot ({what}); not replacing it')
        replaces = True
    parent = real.parent
    if not parent.is_dir():
        raise EvarobotError(f'{flag} {path}: folder {path.parent} does not exist')
    why = _probe(parent)
    if why is not None:
        raise EvarobotError(f'{flag} {path}: cannot write in {path.parent}: {why}')
    return Output(path, flag, folder, replaces)


def _aside_name(path: Path) -> Path:
    return path.with_name(f'.{path.name}.replaced-{os.getpid()}')


@contextlib.contextmanager
def replacing(outputs: Sequence[Output]) -> Iterator[None]:
    """Move the earlier outputs being replaced aside (renamed, not removed) for the block; once it completes
    they are removed, if it fails they are put back. New folders get the evarobot marker."""
    moved: list[Output] = []
    try:
        for out in outputs:
            if out.replaces and out.path.exists():
                out.aside = _aside_name(out.path)
                try:
                    os.rename(out.path, out.aside)
                except OSError as err:
                    raise EvarobotError(f'{out.flag} {out.path}: cannot move the earlier output aside: '
                                        f'{err.strerror or err}') from None
                moved.append(out)
        yield
    except BaseException:
        for out in moved:  # the earlier output goes back; what the failed command left is kept beside it
            with contextlib.suppress(OSError):
                if out.path.exists() or out.path.is_symlink():
                    os.rename(out.path, out.path.with_name(f'{out.path.name}.incomplete-{os.getpid()}'))
                os.rename(out.aside, out.path)  # type: ignore[arg-type]
        raise
    for out in outputs:
        if out.folder and out.path.is_dir():
            mark(out.path)
    for out in moved:
        if out.aside is not None:
            if out.aside.is_dir():
                shutil.rmtree(out.aside, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    out.aside.unlink()


def mark(folder: Path, command: str = '') -> None:
    """Put the evarobot marker into an output folder this command made."""
    with contextlib.suppress(OSError):
        (folder / MARKER).write_text(json.dumps({'made_by': 'evarobot', 'command': command}) + '\n')


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write `path` beside (a temp file) and rename it over the target once complete."""
    path = Path(path)
    tmp = path.with_name(f'.{path.name}.tmp-{os.getpid()}')
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as err:
        raise EvarobotError(f'{path}: cannot write: {err.strerror or err}') from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()
