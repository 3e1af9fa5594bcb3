"""README.md stays one screenful's worth, and every relative link in it and in docs/ resolves."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import ROOT

README_MAX_BYTES = 12 * 1024
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')
HEADING = re.compile(r'^#+\s+(.*)$', re.M)


def _pages() -> list[Path]:
    return [ROOT / 'README.md', ROOT / 'CHANGELOG.md', *sorted((ROOT / 'docs').rglob('*.md'))]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r'[`*_]', '', heading.strip().lower())
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def _code_free(text: str) -> str:
    """The text without fenced code blocks (shell comments there are no headings, links no links)."""
    return re.sub(r'^```.*?^```', '', text, flags=re.M | re.S)


@pytest.mark.timeout(30)
def test_readme_is_at_most_12_kb() -> None:
    size = (ROOT / 'README.md').stat().st_size
    assert size <= README_MAX_BYTES, f'README.md is {size} bytes: move detail to docs/'


@pytest.mark.timeout(30)
def test_every_relative_link_resolves() -> None:
    broken = []
    for page in _pages():
        assert page.exists(), page
        for target in LINK.findall(_code_free(page.read_text(encoding='utf-8'))):
            if re.match(r'^[a-z]+:', target):  # https:, mailto:, ...
                continue
            path, _, anchor = target.partition('#')
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f'{page.relative_to(ROOT)}: {target} (no such file)')
            elif anchor and dest.suffix == '.md':
                anchors = {_anchor(h) for h in HEADING.findall(_code_free(dest.read_text(encoding='utf-8')))}
                if anchor not in anchors:
                    broken.append(f'{page.relative_to(ROOT)}: {target} (no such heading)')
    assert not broken, '\n'.join(broken)


@pytest.mark.timeout(30)
def test_docs_state_what_is_not_history() -> None:
    """No commit hashes and no session diary in docs/ and the README (history is CHANGELOG.md's)."""
    found = []
    for page in _pages():
        if page.name == 'CHANGELOG.md':
            continue
        for number, line in enumerate(page.read_text(encoding='utf-8').splitlines(), 1):
            for pattern in (r'\bthis session\b', r'\bcommit [0-9a-f]{7,}\b', r'\b[0-9a-f]{7}\^', r'\bused to\b'):
                if re.search(pattern, line, re.I):
                    found.append(f'{page.relative_to(ROOT)}:{number}: {line.strip()[:100]}')
    assert not found, '\n'.join(found)


@pytest.mark.timeout(30)
def test_the_readme_names_both_test_commands_and_links_every_docs_page() -> None:
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert 'make test' in readme and 'make test-all' in readme and 'make demo' in readme
    linked = {target.partition('#')[0] for target in LINK.findall(readme)}
    pages = {str(p.relative_to(ROOT)) for p in (ROOT / 'docs').rglob('*.md')}
    assert pages <= linked, sorted(pages - linked)
