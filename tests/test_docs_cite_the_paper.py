"""A clone has no ../shared/paper/: the documents a person reads cite the paper by its title,
never by a path outside the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TITLE = (
    "An investigation of the properties of the utility manifold method for behavioral organization"
)


def _documents() -> list[Path]:
    listed = subprocess.run(
        ["git", "ls-files", "*.md", "examples/*"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return [REPO / name for name in listed]


def test_no_document_points_at_the_paper_outside_the_repository() -> None:
    documents = _documents()
    assert any(path.name == "README.md" for path in documents)
    pointing = [
        str(path.relative_to(REPO))
        for path in documents
        if path.is_file() and re.search(r"shared/paper", path.read_text(errors="replace"))
    ]
    assert pointing == [], f"cite the paper by its title, not a path a clone lacks: {pointing}"


def test_the_readme_cites_the_paper_by_its_title() -> None:
    text = " ".join((REPO / "README.md").read_text().split())
    assert f"*{TITLE}*" in text
