"""The documentation's promises: every Python snippet in README.md and docs/*.md runs as written, every
relative link and image points at a file that exists, and the README stays a short front page."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

_FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)
_LINK = re.compile(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _name(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def _snippets() -> list[tuple[str, int, str]]:
    out = []
    for page in PAGES:
        for index, match in enumerate(_FENCE.finditer(page.read_text())):
            out.append((_name(page), index, match.group(1)))
    return out


SNIPPETS = _snippets()


def test_there_are_snippets_to_run():
    pages = {name for name, _, _ in SNIPPETS}
    assert {"docs/environment.md", "docs/training.md"} <= pages


@pytest.mark.parametrize(("page", "index", "code"), SNIPPETS, ids=[f"{p}[{i}]" for p, i, _ in SNIPPETS])
def test_python_snippet_runs(page, index, code, monkeypatch):
    if "torchrl" in code:  # the one optional library a snippet uses
        pytest.importorskip("torchrl", reason="torchrl is not installed (pip install -e '.[integrations]')")
    monkeypatch.chdir(ROOT)
    exec(compile(code, f"{page} (python block {index})", "exec"), {"__name__": "__docs__"})


def test_readme_is_a_short_front_page():
    size = len((ROOT / "README.md").read_bytes())
    assert size < 10_000, f"README.md is {size} bytes; move detail into docs/"


def _relative_targets(page: Path) -> list[str]:
    text = page.read_text()
    text = re.sub(r"^```.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)  # no links inside code blocks
    targets = []
    for target in _LINK.findall(text):
        if target.startswith(("http://", "https://", "mailto:", "#")):
            continue
        targets.append(target.split("#", 1)[0])
    return targets


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_relative_links_exist(page):
    targets = _relative_targets(page)
    missing = [t for t in targets if not (page.parent / t).exists()]
    assert not missing, f"{_name(page)} links to files that do not exist: {missing}"


def _anchors(page: Path) -> set[str]:
    """GitHub's anchors for a page's headings: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.DOTALL | re.MULTILINE)
    headings = re.findall(r"^#{1,6}[ \t]+(.+?)[ \t]*$", text, flags=re.MULTILINE)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings}


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_anchors_name_a_heading(page):
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.DOTALL | re.MULTILINE)
    bad = []
    for target in _LINK.findall(text):
        path, sep, anchor = target.partition("#")
        if not sep or target.startswith(("http://", "https://")):
            continue
        linked = page if not path else page.parent / path
        if linked.suffix == ".md" and linked.exists() and anchor not in _anchors(linked):
            bad.append(target)
    assert not bad, f"{_name(page)} links to anchors no heading makes: {bad}"


def test_readme_links_to_every_docs_page():
    linked = {(ROOT / t).resolve() for t in _relative_targets(ROOT / "README.md")}
    pages = {p.resolve() for p in PAGES[1:]}
    assert pages <= linked, f"not linked from README.md: {sorted(p.name for p in pages - linked)}"


def test_the_documentation_site_builds_without_warnings(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs is not installed (pip install -e '.[docs]')")
    pytest.importorskip("mkdocstrings", reason="mkdocstrings is not installed (pip install -e '.[docs]')")
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, env={**__import__("os").environ,
                                                                          "PYTHONPATH": str(ROOT / "src")})
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "site" / "api" / "index.html").exists()
