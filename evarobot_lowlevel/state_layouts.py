"""Flat-array layouts: one table of named slots per family, the index constants generated from it.

The compiled kernels keep their state in flat float arrays indexed by module-level integer constants
(numba reads them as compile-time constants). Each family is declared once, as a `Layout` of rows
(name, size, comment) laid end to end; the constants are literal assignments between two marker lines
of the module that declares the table, written by `python -m evarobot_lowlevel.state_layouts` (and checked to
be current by test/test_state_layouts.py), so `grep ES_LAGS` finds its value and its meaning.
`Layout.describe(row)` names every slot of a state row for debugging.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
import sys
from pathlib import Path

import numpy as np

BEGIN = '# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---'
END = '# --- end of generated ---'

# Module and the name of each Layout in it: every family `python -m evarobot_lowlevel.state_layouts` writes.
FAMILIES: tuple[tuple[str, str], ...] = (
    ('evarobot_lowlevel.estimation.robust.layout', 'BLOCK'),
    ('evarobot_lowlevel.estimation.robust.layout', 'EQUATION'),
    ('evarobot_lowlevel.estimation.robust.layout', 'CONFIG'),
    ('evarobot_lowlevel.estimation.robust.layout', 'EQUATION_CONFIG'),
    ('evarobot_lowlevel.estimation.robust.layout', 'SUMS'),
    ('evarobot_lowlevel.estimation.robust.layout', 'CHECKPOINT'),
    ('evarobot_lowlevel.estimation.robust.layout', 'NOISE_CP'),
    ('evarobot_lowlevel.estimation.robust.gmm', 'SCRATCH'),
    ('evarobot_lowlevel.estimation.robust.sums', 'COVARIANCE_SCRATCH'),
    ('evarobot_lowlevel.estimation.robust.window', 'SCRATCH'),
    ('evarobot_lowlevel.estimation.robust.drift', 'RECENT_SCRATCH'),
    ('evarobot_lowlevel.estimation.robust.drift', 'DRIFT_SCRATCH'),
    ('evarobot_lowlevel.estimation.robust.estimator', 'OUTPUT_SCRATCH'),
    ('evarobot_lowlevel.estimation.paper', 'PAPER'),
    ('evarobot_lowlevel.estimation.stream', 'STREAM'),
    ('evarobot_lowlevel.estimation.stream', 'STAMPS'),
    ('evarobot_lowlevel.estimation.stream', 'CONSTANTS'),
    ('evarobot_lowlevel.model.dynamics', 'STATE'),
    ('evarobot_lowlevel.model.kernels', 'PLANT'),
    ('evarobot_lowlevel.model.kernels', 'MEASUREMENT'),
    ('evarobot_lowlevel.model.encoder', 'WHEEL'),
    ('evarobot_lowlevel.model.encoder', 'DRIVER'),
    ('evarobot_lowlevel.model.odometry', 'ODOMETRY'),
    ('evarobot_lowlevel.control.kernels', 'CONSTANTS'),
    ('evarobot_lowlevel.control.kernels', 'LIMITS'),
    ('evarobot_lowlevel.control.kernels', 'STATE'),
    ('evarobot_lowlevel.control.feedforward', 'ADAPTIVE'),
    ('evarobot_lowlevel.control.feedforward', 'ADAPTIVE_CONSTANTS'),
    ('evarobot_lowlevel.trajectory', 'REFERENCE'),
    ('evarobot_lowlevel.trajectory.excitation', 'CONSTANTS'),
    ('evarobot_lowlevel.sim.feed', 'MODEL'),
    ('evarobot_lowlevel.sim.feed', 'OUTPUT'),
    ('evarobot_lowlevel.sim.kernel', 'STEP_LOG'),
    ('evarobot_lowlevel.sim.kernel', 'SUMMARY'),
    ('evarobot_lowlevel.sim.kernel', 'JOINT_CONSTANTS'),
    ('evarobot_lowlevel.sim.kernel', 'JOINT_LOG'),
    ('evarobot_lowlevel.sim.kernel', 'LOOP'),
)


@dataclasses.dataclass(frozen=True)
class Layout:
    """Slots laid end to end: `rows` of (NAME, size, comment); size 0 marks a position (no slot of its own)."""

    prefix: str  # every name starts with it; `<prefix>SIZE` is the total length
    rows: tuple[tuple[str, int, str], ...]

    def __post_init__(self) -> None:
        """Names unique, with the prefix; sizes not negative."""
        names = [name for name, _, _ in self.rows]
        if len(set(names)) != len(names):
            raise ValueError(f'{self.prefix}: a name occurs twice')
        for name, size, _ in self.rows:
            if not name.startswith(self.prefix) or size < 0:
                raise ValueError(f'{self.prefix}: bad row {name} ({size})')

    @property
    def size(self) -> int:
        """Length of a full row."""
        return sum(size for _, size, _ in self.rows)

    def offsets(self) -> dict[str, int]:
        """Index constant of every row, and `<prefix>SIZE`."""
        out: dict[str, int] = {}
        at = 0
        for name, size, _ in self.rows:
            out[name] = at
            at += size
        out[self.prefix + 'SIZE'] = at
        return out

    def source(self) -> str:
        """The generated assignments: one line per row, its comment with it."""
        lines = []
        for (name, size, comment), value in zip(self.rows, self.offsets().values()):
            what = f'{size} slot{"s" if size != 1 else ""}' if size else 'a position'
            lines.append(f'{name} = {value}  # {what}: {comment}'.rstrip())
        lines.append(f'{self.prefix}SIZE = {self.size}')
        return '\n'.join(lines)

    def describe(self, row: np.ndarray) -> dict[str, float | list[float]]:
        """Every slot of `row` by name (a float, or a list for a slot of several); a shorter row gives its part."""
        values = np.asarray(row, dtype=np.float64).ravel()
        out: dict[str, float | list[float]] = {}
        for (name, size, _), at in zip(self.rows, self.offsets().values()):
            if size == 0 or at + size > len(values):
                continue
            out[name] = float(values[at]) if size == 1 else [float(x) for x in values[at : at + size]]
        return out

    def text(self, row: np.ndarray) -> str:
        """`describe` as lines NAME = value(s), for printing."""
        return '\n'.join(f'{name} = {value}' for name, value in self.describe(row).items())


def generated_block(path: Path) -> str:
    """The text between the markers of a module's source (empty if it has none)."""
    match = re.search(re.escape(BEGIN) + r'\n(.*?)\n' + re.escape(END), path.read_text(), re.S)
    return match.group(1) if match else ''


def expected_blocks() -> dict[Path, str]:
    """Per module of FAMILIES, the generated block its tables give (families of one module in order)."""
    out: dict[Path, list[str]] = {}
    for module_name, attr in FAMILIES:
        module = importlib.import_module(module_name)
        out.setdefault(Path(str(module.__file__)), []).append(getattr(module, attr).source())
    return {path: '\n'.join(parts) for path, parts in out.items()}


def write() -> list[Path]:
    """Rewrite the generated blocks that differ from their tables; returns the files changed."""
    changed = []
    for path, block in expected_blocks().items():
        text = path.read_text()
        if BEGIN not in text or END not in text:
            raise SystemExit(f'{path}: no generated block (add the two marker lines)')
        head, rest = text.split(BEGIN + '\n', 1)
        _, tail = rest.split(END, 1)
        new = f'{head}{BEGIN}\n{block}\n{END}{tail}'
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


if __name__ == '__main__':
    for changed_path in write():
        print(f'wrote {changed_path}')
    sys.exit(0)
