"""The documentation's links: every relative link of README.md, docs/ and examples/ names a
file of the repository, and every #anchor a heading of the file it points into."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = sorted([REPO / "README.md", *(REPO / "docs").glob("*.md"),
                *(REPO / "examples").rglob("*.md")])
LINK = re.compile(r"\]\(([^)\s]+)\)")


def anchors(page: Path) -> set:
    """GitHub's heading ids: lower case, punctuation dropped, spaces to hyphens."""
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
            for h in re.findall(r"^#+ (.+)$", page.read_text(), re.M)}


def links(page: Path) -> list:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)   # code is no link
    return [target for target in LINK.findall(text)
            if not re.match(r"[a-z]+:", target)]                    # http:, mailto:


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(page):
    broken = []
    for target in links(page):
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(target)
    assert not broken, broken


def test_code_and_tests_point_into_docs_not_readme_sections():
    """The README is an entry point; the reference it once held is in docs/."""
    stale = [f"{p.relative_to(REPO)}:{n}" for p in sorted([*(REPO / "muscle_ros").rglob("*.py"),
                                                          *(REPO / "test").glob("*.py")])
             for n, line in enumerate(p.read_text().splitlines(), 1)
             if re.search(r"README(\.md)?( §|\)|'s)", line)]
    assert not stale, stale
