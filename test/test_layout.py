"""The package's layers: no module imports another that imports it back, at any depth or inside a function."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'evarobot_lowlevel'

pytestmark = pytest.mark.timeout(60)


def module_name(path: Path) -> str:
    """Dotted name of a file of the package (a package's `__init__` is the package)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """The package's modules that `path` imports anywhere (top level or inside functions)."""
    me = module_name(path)
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                here = me.split('.') if path.name == '__init__.py' else me.split('.')[:-1]
                up = here[:len(here) - node.level + 1]
                base = '.'.join([*up, base] if base else up)
            names = [base, *(f'{base}.{alias.name}' for alias in node.names)]
        # a module importing its own package (or a parent package) is not an edge of a cycle
        found.update(n for n in names if n in known and n != me and not me.startswith(n + '.'))
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    files = {module_name(p): p for p in PACKAGE.rglob('*.py') if '__pycache__' not in p.parts}
    known = set(files)
    return {name: imported_modules(path, known) for name, path in files.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (each a set of modules that import each other)."""
    order: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        order[v] = low[v] = len(order)
        stack.append(v)
        for w in graph[v]:
            if w not in order:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], order[w])
        if low[v] == order[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in order:
            visit(v)
    return groups


def test_the_checker_finds_a_cycle() -> None:
    """The checker itself: a two-module loop and a three-module loop are found, a chain is not."""
    graph = {'a': {'b'}, 'b': {'a'}, 'c': {'d'}, 'd': {'e'}, 'e': {'c'}, 'f': {'a'}}
    assert sorted(cycles(graph)) == [['a', 'b'], ['c', 'd', 'e']]
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': set()}) == []


def test_no_import_cycle() -> None:
    """Among the package's modules, counting imports inside functions too."""
    graph = import_graph()
    assert len(graph) > 50  # the walk found the package
    assert 'evarobot_lowlevel.commands.run_setup' in graph['evarobot_lowlevel.commands.run_separate']
    found = cycles(graph)
    assert not found, 'import cycles: ' + '; '.join(' <-> '.join(group) for group in found)
