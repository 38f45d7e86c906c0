"""The documentation stays navigable: every relative link resolves, the README stays short, no issue numbers.

The README and the pages under docs/ link to each other, to config/ and to the measured results in
benchmarks/results/. A moved or renamed file breaks such a link silently; this test names it. A link
with a fragment (``page.md#a-heading``) must also name a heading of that page, by GitHub's anchor rule.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted([ROOT / "README.md", ROOT / "config" / "README.md", *(ROOT / "docs").glob("*.md"),
                *(ROOT / "benchmarks" / "results").glob("*.md")])
README_MAX_LINES = 200

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")  # [text](target) and ![alt](target)
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
ISSUE_REF = re.compile(r"[Ii]ssue ?#?[0-9]+" + r"|(?<![&\w/])#[0-9]{1,4}\b")  # split so this file passes


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """The anchors of every markdown heading of a page (outside code blocks)."""
    text = FENCE.sub("", page.read_text())
    return {anchor(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M)}


def relative_links(page: Path) -> list[str]:
    """Every link target of a page that is not a URL, a mail address or an in-page anchor."""
    text = FENCE.sub("", page.read_text())
    targets = [m.group(1) for m in LINK.finditer(text)]
    return [t for t in targets if not re.match(r"^(https?:|mailto:|#)", t)]


def broken_links(page: Path) -> list[str]:
    """The relative links of a page whose file, or whose heading, does not exist."""
    bad = []
    for target in relative_links(page):
        path, _, fragment = target.partition("#")
        dest = (page.parent / path).resolve()
        if not dest.exists():
            bad.append(f"{target} (no such file)")
        elif fragment and dest.suffix == ".md" and fragment not in anchors(dest):
            bad.append(f"{target} (no such heading)")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page: Path) -> None:
    assert broken_links(page) == [], page.relative_to(ROOT)


def test_the_link_check_can_fail(tmp_path: Path) -> None:
    (tmp_path / "there.md").write_text("# A heading\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](there.md) [ok](there.md#a-heading) [web](https://example.org)\n"
                    "[gone](missing.md) [bad](there.md#no-heading)\n```\n[in code](ignored.md)\n```\n")
    assert broken_links(page) == ["missing.md (no such file)", "there.md#no-heading (no such heading)"]


def test_readme_is_short_and_links_the_docs() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) < README_MAX_LINES
    for command in ("make demo", "make test", "make test-fast"):
        assert command in text
    docs = {p.name for p in (ROOT / "docs").glob("*.md")}
    linked = {Path(t.partition("#")[0]).name for t in relative_links(ROOT / "README.md") if t.startswith("docs/")}
    assert docs - linked == set(), "docs pages the README does not link"


def test_no_issue_numbers_in_the_docs_or_the_code() -> None:
    files = [*PAGES, *(ROOT / "notebooks").glob("*.ipynb")]
    for folder, pattern in (("src", "*.py"), ("test", "*.py"), ("benchmarks", "*.py"), ("config", "*.yaml"),
                            ("examples", "*.py")):
        files += (ROOT / folder).rglob(pattern)
    hits = [f"{f.relative_to(ROOT)}: {m.group(0)}" for f in files if f.is_file()
            for m in ISSUE_REF.finditer(f.read_text(errors="replace"))]
    assert hits == []
