"""The Docker build context leaves out the virtualenv, the data directory, the git history and
every cache, and keeps everything the Dockerfile copies (.dockerignore, read as Docker does)."""

from __future__ import annotations

import re
import subprocess

import pytest

from tests.deploy.test_dockerfile import REPO, instructions


def patterns() -> list[re.Pattern[str]]:
    """.dockerignore's patterns as regular expressions over paths relative to the context
    (Go's filepath.Match, with '**' for any number of folders)."""
    compiled = []
    for line in (REPO / ".dockerignore").read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        assert not line.startswith("!"), "exceptions are not read by this test"
        regex = ""
        for token in re.split(r"(\*\*/|\*|\?|\[[^]]*\])", line.strip("/")):
            if token == "**/":
                regex += "(?:.*/)?"
            elif token == "*":
                regex += "[^/]*"
            elif token == "?":
                regex += "[^/]"
            elif token.startswith("["):
                regex += token
            else:
                regex += re.escape(token)
        compiled.append(re.compile(regex + r"\Z"))
    return compiled


def in_context(path: str) -> bool:
    """Docker leaves a path out when it, or a folder it is in, matches a pattern."""
    parts = path.split("/")
    prefixes = ["/".join(parts[: k + 1]) for k in range(len(parts))]
    return not any(p.match(prefix) for p in patterns() for prefix in prefixes)


@pytest.mark.parametrize(
    "path",
    [
        ".venv/lib/python3.11/site-packages/numpy/__init__.py",
        ".git/HEAD",
        "data/umevo.sqlite",
        "data/api-token",
        "out/demo/best-arena.png",
        "core/sim/__pycache__/drive.cpython-311.pyc",
        "core/evaluation/__pycache__/rollout.rollout-60.py311.nbi",
        ".pytest_cache/v/cache/lastfailed",
        ".mypy_cache/3.11/core/spec.meta.json",
        ".ruff_cache/CACHEDIR.TAG",
        "umevo.egg-info/PKG-INFO",
        "docs/results/full/runs/basic__I__seed-1.json",
        "docs/results/edition-2/full/runs/basic__I__seed-1.json",
    ],
)
def test_the_virtualenv_data_git_history_and_caches_stay_out_of_the_build_context(
    path: str,
) -> None:
    assert not in_context(path)


def test_every_file_the_dockerfile_copies_is_in_the_build_context() -> None:
    sources = [
        source
        for step in instructions()
        if step.keyword == "COPY"
        for source in step.argument.split()[:-1]
    ]
    assert {"pyproject.toml", "core", "server", "worker", "migrations"} <= set(sources)
    tracked = subprocess.run(
        ["git", "ls-files", "--", *sources],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert len(tracked) > 100
    left_out = [path for path in tracked if not in_context(path)]
    assert left_out == [], f".dockerignore leaves out files the image needs: {left_out[:10]}"
