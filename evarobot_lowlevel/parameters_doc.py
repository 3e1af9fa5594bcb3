"""config/evarobot.yaml and docs/parameters.md, written from the one declaration of every parameter: the core
dataclasses (`sim.params.COMPONENTS`) and the node table (`nodes.parameter_table`).

    python -m evarobot_lowlevel.parameters_doc --write   # write both files
    python -m evarobot_lowlevel.parameters_doc --check   # exit 1 naming a file that is not current
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import yaml

from evarobot_lowlevel.nodes.parameter_table import NODES, NodeParam
from evarobot_lowlevel.parameters import Parameters
from evarobot_lowlevel.sim.params import COMPONENTS

ROOT = Path(__file__).resolve().parents[1]
YAML_PATH = Path('config') / 'evarobot.yaml'
DOC_PATH = Path('docs') / 'parameters.md'
# Unit of a core parameter from the end of its name (names say their SI unit); longest suffix first.
SUFFIX_UNITS = (
    ('_nm_s_per_rad', 'N m s/rad'), ('_v_s_per_rad', 'V s/rad'), ('_kg_m2_per_s', 'kg m^2/s'),
    ('_nm_per_a', 'N m/A'), ('_v_per_rad', 'V/rad'), ('_kg_per_s', 'kg/s'), ('_m_per_s', 'm/s'),
    ('_k_per_w', 'K/W'), ('_per_s', '1/s'), ('_per_k', '1/K'), ('_kg_m2', 'kg m^2'), ('_nm2_s', 'N^2 m^2 s'),
    ('_radps2', 'rad/s^2'), ('_radps', 'rad/s'), ('_mps2', 'm/s^2'), ('_mps', 'm/s'), ('_rad', 'rad'),
    ('_ohm', 'Ohm'), ('_hz', 'Hz'), ('_kg', 'kg'), ('_nm', 'N m'), ('_m', 'm'), ('_s', 's'), ('_h', 'H'),
    ('_v', 'V'), ('_a', 'A'), ('_k', 'K'),
)
# Sub-groups of a core section: (title, prefixes of the names in the section); every parameter of the section is
# in exactly one, and the groups of a nested name are next to each other (the YAML opens each mapping once).
GROUPS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    'estimator': (
        ('mode', ('mode',)),
        ('paper mode: recursive least squares', ('paper.',)),
        ('robust mode: blocks, memory, the nominal-robot prior and the noise statistics',
         ('robust.block_s', 'robust.effort_lead_s', 'robust.curvature_correction', 'robust.memory_s', 'robust.prior_blocks', 'robust.early_prior_',
          'robust.noise_')),
        ('robust mode: change test and candidates', ('robust.change.',)),
        ('robust mode: drift check and drift alarm', ('robust.drift.',)),
        ('input and output', ('stamp_filter_s', 'publish_rate_hz')),
        ('excitation on demand (trajectory.excitation auto)', ('target_',)),
    ),
    'trajectory': (
        ('reference shape', ('kind', 'x0_m', 'y0_m', 'amplitude_m', 'period_s', 'radius_m', 'speed_mps',
                             'heading_rad')),
        ('time scaling', ('time_scaling', 'limit_margin', 'voltage_margin')),
        ('excitation on demand (trajectory/excitation.py)', ('excitation',)),
    ),
    'controller': (
        ('PI and anti-windup', ('kp_', 'ki_', 'anti_windup', 'tracking_time_s')),
        ('model feedforward', ('feedforward',)),
    ),
}
# Why the node entries of the shipped file are comments (ROS 2 gives a node's own entry precedence).
NODE_SECTIONS_NOTE = (
    "# Each node's own parameters at their defaults, one entry per node (any namespace). They are commented",
    "# out: a node's own entry wins over `/**` and over `--ros-args -p NAME:=VALUE` (and over launch",
    '# arguments), so an active one would hide those. Uncomment an entry in a copy to fix values for that node.',
)
PARENTS = {'plant': 'the simulated robot apart from the model (docs/plant_mismatch.md); only the plant reads these'}


@dataclasses.dataclass(frozen=True)
class Entry:
    """One parameter as the generated files show it."""

    name: str  # dotted, as ROS and --params see it
    kind: str  # bool, int, float or str
    default: Any
    allowed: str  # range or choices ('' = any value of the type)
    unit: str
    doc: str


def unit_of(name: str) -> str:
    """SI unit a parameter's name ends in ('' for a number without a unit)."""
    return next((unit for suffix, unit in SUFFIX_UNITS if name.endswith(suffix)), '')


def _allowed(low: float | None, high: float | None, choices: Sequence[str]) -> str:
    """'one of a|b', '[low, high]' (inclusive) or '' (any value of the type)."""
    if choices:
        return 'one of ' + '|'.join(choices)
    return f'[{low}, {high}]' if low is not None or high is not None else ''


def core_entry(cls: type[Parameters], field: dataclasses.Field) -> Entry:
    """Entry of one core dataclass field."""
    meta = field.metadata
    kind = field.type if isinstance(field.type, str) else field.type.__name__
    return Entry(cls.qualified(field.name), kind, getattr(cls(), field.name),
                 _allowed(meta.get('low'), meta.get('high'), meta.get('choices', ())), unit_of(field.name),
                 meta.get('doc', ''))


def node_entry(spec: NodeParam) -> Entry:
    """Entry of one node-local parameter."""
    return Entry(spec.name, type(spec.default).__name__, spec.default, _allowed(spec.low, spec.high, spec.choices),
                 spec.unit, spec.doc)


def grouped(section: str) -> list[tuple[str, list[Entry]]]:
    """The fields of a core section in their groups (one untitled group when the section has none)."""
    cls = COMPONENTS[section]
    entries = [core_entry(cls, f) for f in dataclasses.fields(cls)]
    groups = GROUPS.get(section)
    if not groups:
        return [('', entries)]
    out: list[tuple[str, list[Entry]]] = [(title, []) for title, _ in groups]
    for entry in entries:
        rel = entry.name.removeprefix(f'{cls.section}.')
        hits = [i for i, (_, prefixes) in enumerate(groups) if any(rel.startswith(p) for p in prefixes)]
        if len(hits) != 1:
            raise ValueError(f'{entry.name}: in {len(hits)} groups of {section} (parameters_doc.GROUPS)')
        out[hits[0]][1].append(entry)
    return out


def _scalar(value: Any) -> str:
    """A value as YAML writes it (quoted only where YAML would read another type)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1000)
    return text.removesuffix('\n').removesuffix('\n...')


def _comment(entry: Entry) -> str:
    """The comment after a value: description, unit and range."""
    allowed = f'range {entry.allowed}' if entry.allowed.startswith('[') else entry.allowed
    extra = ', '.join(part for part in (entry.unit, allowed) if part)
    return f'{entry.doc} ({extra})' if extra else entry.doc


def _yaml_tree(entries: Sequence[tuple[str, Entry]], depth: int,
               titles: Sequence[str] = ()) -> Iterator[str]:
    """YAML lines of (relative name, entry) pairs at indent level `depth`, dotted names nested; `titles` (one per
    entry, or none): a comment line where the title changes."""
    opened: list[str] = []  # the mappings the previous line is in
    shown = ''
    for (rel, entry), title in zip(entries, titles or [''] * len(entries)):
        *parents, leaf = rel.split('.')
        common = 0
        while common < min(len(parents), len(opened)) and parents[common] == opened[common]:
            common += 1
        del opened[common:]
        if title and title != shown:
            yield '  ' * (depth + common) + f'# {title}'
        shown = title
        for level in range(common, len(parents)):
            yield '  ' * (depth + level) + f'{parents[level]}:'
            opened.append(parents[level])
        yield '  ' * (depth + len(parents)) + f'{leaf}: {_scalar(entry.default)}  # {_comment(entry)}'


def _first_line(cls: type) -> str:
    """First line of a class docstring, without its full stop."""
    return (cls.__doc__ or '').strip().splitlines()[0].rstrip('.')


def yaml_text() -> str:
    """config/evarobot.yaml: core parameters under `/**`, each node's own in a commented-out `/**/NODE`."""
    lines = [
        '# Every parameter of evarobot_lowlevel with its default, SI units (the names say them). Generated by',
        '# `python -m evarobot_lowlevel.parameters_doc --write` from the declarations (docs/parameters.md lists',
        '# the same in tables): change those, not the shipped file; a copy of it is yours to edit.',
        '# `/**`: the core parameters; each node declares the sections it needs (docs/parameters.md), and',
        '# `evarobot sim --params` reads this entry only.',
        '/**:',
        '  ros__parameters:',
    ]
    parent = ''
    for section, cls in COMPONENTS.items():
        head, _, tail = cls.section.rpartition('.')
        if head and head != parent:
            lines.append(f'    {head}:  # {PARENTS[head]}')
        parent = head
        indent = '    ' + '  ' * bool(head)
        lines.append(f'{indent}{tail}:  # {_first_line(cls)}')
        pairs = [(title, e) for title, entries in grouped(section) for e in entries]
        lines.extend(_yaml_tree([(e.name.removeprefix(f'{cls.section}.'), e) for _, e in pairs],
                                len(indent) // 2 + 1, [title for title, _ in pairs]))
    lines += ['', *NODE_SECTIONS_NOTE]
    for node, table in NODES.items():
        sections = ', '.join(COMPONENTS[s].section for s in table.sections) or 'none'
        block = [f'/**/{node}:', '  ros__parameters:',
                 *_yaml_tree([(s.name, node_entry(s)) for s in table.local], 2)]
        lines += ['', f'# {node}: {table.description}. Core sections: {sections}.', *(f'# {b}' for b in block)]
    return '\n'.join(lines) + '\n'


def _cell(text: Any) -> str:
    """A markdown table cell."""
    return str(text).replace('|', '\\|').replace('\n', ' ')


def _md_value(entry: Entry) -> str:
    """A default as the tables show it."""
    return f'`{_scalar(entry.default)}`'


def doc_text() -> str:
    """docs/parameters.md: one table per node, then one per core section (and group)."""
    out = [
        '# Parameters',
        '',
        'Every parameter of the package, generated with `python -m evarobot_lowlevel.parameters_doc --write` '
        'from the core parameter dataclasses and `evarobot_lowlevel/nodes/parameter_table.py`, together with '
        '[config/evarobot.yaml](../config/evarobot.yaml); `test/test_parameters_doc.py` checks that both are '
        'current. SI units; a range is inclusive.',
        '',
        'A parameter file has the core parameters under `/**` (`evarobot sim --params` reads this entry only); '
        "the shipped one lists each node's own parameters in a commented-out `/**/NODE` entry (a node's own "
        'entry wins over `/**` and over `-p NAME:=VALUE`). A node declares the core sections it needs; a core '
        'parameter is '
        'read-only in a node unless the node applies it while running (marked *live* below). Node-local '
        'parameters are read once at start: read-only. Set one at start with '
        '`--ros-args -p NAME:=VALUE`, a live one with `ros2 param set`.',
        '',
        '## Nodes',
    ]
    for node, table in NODES.items():
        out += ['', f'### {node} node', '', f'{table.description[0].upper()}{table.description[1:]}.', '']
        if table.sections:
            live = ', '.join(f'`{r}*`' if r.endswith('.') else f'`{r}`' for r in table.runtime) or 'none'
            sections = ', '.join(f'`{COMPONENTS[s].section}`' for s in table.sections)
            out += [f'Core sections: {sections}. Live: {live}.', '']
        out += ['| Parameter | Type | Default | Range | Unit | Read-only | Description |',
                '|---|---|---|---|---|---|---|']
        for spec in table.local:
            e = node_entry(spec)
            out.append(f'| `{e.name}` | {e.kind} | {_md_value(e)} | {_cell(e.allowed)} | {e.unit} | '
                       f'{"yes" if spec.read_only else "no"} | {_cell(e.doc)} |')
    out += ['', '## Core parameters']
    for section, cls in COMPONENTS.items():
        users = [n for n, t in NODES.items() if section in t.sections]
        out += ['', f'### {cls.section}', '', f'{_first_line(cls)}. Declared by: {", ".join(users)}.']
        for title, entries in grouped(section):
            if title:
                out += ['', f'#### {cls.section}: {title}']
            out += ['', '| Parameter | Type | Default | Range | Unit | Live in | Description |',
                    '|---|---|---|---|---|---|---|']
            for e in entries:
                live = ', '.join(n for n in users if NODES[n].live(e.name)) or '-'
                out.append(f'| `{e.name}` | {e.kind} | {_md_value(e)} | {_cell(e.allowed)} | {e.unit} | {live} | '
                           f'{_cell(e.doc)} |')
    renamed = {old: new for cls in COMPONENTS.values() for old, new in cls.deprecated_names().items()}
    out += ['', '## Deprecated names', '',
            'Each of these flat names is deprecated and still read wherever a name is (`--set`, `--params` and '
            "parameter files, a node's start values), as its name now, with a one-line note on stderr. Both names "
            "of one parameter in one file or one `--set` list are an error; among a node's start values, which "
            'ROS merges from every file and `-p`, the deprecated one wins (a file of your own over the shipped '
            'one). `ros2 param set` knows the names now only.', '',
            '| Deprecated | Read as |', '|---|---|']
    out += [f'| `{old}` | `{new}` |' for old, new in renamed.items()]
    return '\n'.join(out) + '\n'


def outputs() -> dict[Path, str]:
    """Each generated file (relative to the source tree) and its text."""
    return {YAML_PATH: yaml_text(), DOC_PATH: doc_text()}


def write(root: Path = ROOT) -> None:
    """Write every generated file under `root`."""
    for rel, text in outputs().items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text, encoding='utf-8')


def stale(root: Path = ROOT) -> list[str]:
    """The generated files under `root` that are missing or differ from their generated text."""
    return [str(rel) for rel, text in outputs().items()
            if not (root / rel).is_file() or (root / rel).read_text(encoding='utf-8') != text]


def main(argv: Sequence[str] | None = None) -> int:
    """--write: write the files; --check: exit 1 naming each file that is not current; else exit 2."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args == ['--write']:
        write()
        return 0
    if args != ['--check']:
        print('usage: python -m evarobot_lowlevel.parameters_doc --write | --check', file=sys.stderr)
        return 2
    if not_current := stale():
        print(f'not current: {", ".join(not_current)}: run python -m evarobot_lowlevel.parameters_doc --write',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
