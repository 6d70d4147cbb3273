"""The docs stand alone: every relative link and path in README.md, docs/*.md and the other
markdown files (package READMEs, test READMEs) resolves inside the repository (and a link's
``#anchor`` names a heading of its target).

Checked: markdown links ``[text](target)`` that are not URLs, and paths in backticks that start
with ``./``, ``../`` or a top-level folder of the repository (``src/``, ``docs/``, ...). Topic
names (``plan/target``) and placeholders (``src/<package>/``) are not paths.
"""

from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md')),
        *sorted(p for folder in ('src', 'test', 'benchmarks', 'scripts', 'docker')
                for p in (ROOT / folder).rglob('*.md'))]
TOP = {p.name for p in ROOT.iterdir() if not p.name.startswith('.') or p.name == '.ci'}

LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
CODE = re.compile(r'`([^`\s]+)`')
FENCE = re.compile(r'^```.*?^```', re.S | re.M)


def slug(heading: str) -> str:
    """Return GitHub's anchor of a markdown heading."""
    s = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return s.replace(' ', '-')


def anchors(md: Path, text: str | None = None) -> set[str]:
    text = FENCE.sub('', md.read_text(encoding='utf-8') if text is None else text)
    return {slug(m.group(1)) for m in re.finditer(r'^#{1,6}\s+(.*?)\s*#*$', text, re.M)}


def problems(md: Path, text: str | None = None) -> list[str]:
    """Return what in ``md`` (or ``text``, judged as if it were ``md``) points outside the
    repository or nowhere."""
    text = md.read_text(encoding='utf-8') if text is None else text
    out = []
    for line_no, line in enumerate(text.splitlines(), 1):
        for target in LINK.findall(line):
            if re.match(r'^[a-z][a-z0-9+.-]*:', target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition('#')
            dest = (md.parent / path).resolve() if path else md
            where = f'{md.relative_to(ROOT)}:{line_no}: link {target!r}'
            if ROOT not in dest.parents and dest != ROOT:
                out.append(f'{where} leaves the repository')
            elif path and not dest.exists():
                out.append(f'{where}: {dest.relative_to(ROOT)} does not exist')
            elif anchor and dest.suffix == '.md' and anchor not in (
                    anchors(dest) if path else anchors(md, text)):
                out.append(f'{where}: no heading #{anchor} in {dest.relative_to(ROOT)}')
        for token in CODE.findall(line):
            token = token.rstrip('.,;:')
            if any(c in token for c in '<>*{}$|') or '=' in token:
                continue
            first = token.split('/')[0]
            if not (token.startswith(('./', '../')) or (first in TOP and '/' in token)):
                continue
            path = token.split(':')[0]
            # a top-level folder from the root, or (in a package's README) from the file
            dests = [(md.parent / path).resolve()]
            if first in TOP:
                dests.insert(0, (ROOT / path).resolve())
            where = f'{md.relative_to(ROOT)}:{line_no}: path {token!r}'
            if all(ROOT not in d.parents and d != ROOT for d in dests):
                out.append(f'{where} leaves the repository')
            elif not any(d.exists() for d in dests):
                out.append(f'{where} does not exist')
    return out


@pytest.mark.parametrize('md', DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_and_paths_resolve_inside_the_repository(md):
    assert not problems(md), '\n'.join(problems(md))


def test_the_checker_finds_what_it_should():
    text = ('# Title\n[a](../../shared/x.md) [b](DEVELOPING.md#no-such-heading)\n'
            '`../../shared/tools/vcanvm` `src/no_such_package/x.py` `plan/target`\n'
            '[c](#title) [d](#nothing) `src/<package>/` [e](DESIGN.md#packages) `docs/`\n')
    found = problems(ROOT / 'docs' / 'bad.md', text)  # judged as if it were in docs/
    assert len(found) == 5, found
    assert sum('leaves the repository' in f for f in found) == 2
    assert any('no heading #no-such-heading' in f for f in found)
    assert any('src/no_such_package/x.py' in f for f in found)
    assert any('no heading #nothing' in f for f in found)


def test_docs_cite_conventions_by_section_name_not_number():
    cited = []
    for folder in ('src', 'test', 'benchmarks', 'scripts', 'docs'):
        for f in (ROOT / folder).rglob('*'):
            if f.suffix in ('.py', '.md', '.sh', '.yaml', '.xml') and f.is_file():
                for n, line in enumerate(f.read_text(encoding='utf-8',
                                                     errors='replace').splitlines(), 1):
                    if f.name != 'test_docs.py' and (re.search(r'\bconventions? \d', line, re.I)
                                                     or re.search(r'shared/(CONVENTIONS|DESIGN)',
                                                                  line)):
                        cited.append(f'{f.relative_to(ROOT)}:{n}: {line.strip()}')
    assert not cited, '\n'.join(cited)
    sections = anchors(ROOT / 'docs' / 'CONVENTIONS.md')
    assert {'errors', 'diagnostics', 'parameters', 'can-transport'} <= sections
