"""The Dockerfile's structure, checked without a Docker engine, and its numba warm step run
here: it must leave compiled kernels in NUMBA_CACHE_DIR."""

from __future__ import annotations

import inspect
import os
import re
import shlex
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from worker.jobs import warm_up

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Instruction:
    keyword: str
    argument: str


def instructions() -> list[Instruction]:
    """The Dockerfile's instructions, continuation lines joined and comments dropped."""
    found: list[Instruction] = []
    pending = ""
    for line in (REPO / "Dockerfile").read_text().splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if stripped.endswith("\\"):
            pending += stripped[:-1] + " "
            continue
        keyword, _, argument = (pending + stripped).partition(" ")
        found.append(Instruction(keyword.upper(), argument.strip()))
        pending = ""
    return found


def _index(steps: list[Instruction], keyword: str, pattern: str) -> int:
    for i, step in enumerate(steps):
        if step.keyword == keyword and re.search(pattern, step.argument):
            return i
    pytest.fail(f"no {keyword} matching {pattern!r} in the Dockerfile")


def _warm_step(steps: list[Instruction]) -> str:
    return steps[_index(steps, "RUN", r"warm_up|evaluate")].argument


def test_dependencies_are_installed_before_the_source_is_copied() -> None:
    steps = instructions()
    first_copy = _index(steps, "COPY", r".")
    assert steps[first_copy].argument.split() == ["pyproject.toml", "./"]
    dependencies = _index(steps, "RUN", r"pip install")
    assert "--no-deps" not in steps[dependencies].argument
    source = _index(steps, "COPY", r"^core\b")
    assert first_copy < dependencies < source
    package = _index(steps, "RUN", r"pip install .*--no-deps")
    assert package > source
    for copied in ("server", "worker", "migrations"):
        assert _index(steps, "COPY", rf"^{copied}\b") < package, copied


def test_the_dependency_layer_installs_exactly_the_pyproject_dependencies(tmp_path: Path) -> None:
    steps = instructions()
    listing = steps[_index(steps, "RUN", r"tomllib")].argument.split("&&")[0].strip()
    assert listing.startswith("python ") and listing.endswith("> /tmp/requirements.txt")
    target = tmp_path / "requirements.txt"
    command = shlex.quote(sys.executable) + listing.removeprefix("python").removesuffix(
        "/tmp/requirements.txt"
    )
    subprocess.run(["sh", "-c", command + shlex.quote(str(target))], cwd=REPO, check=True)
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    assert target.read_text().split("\n")[:-1] == declared


def test_processes_run_as_a_non_root_user() -> None:
    steps = instructions()
    users = [i for i, step in enumerate(steps) if step.keyword == "USER"]
    assert users, "no USER instruction"
    user = steps[users[-1]].argument
    assert user not in ("root", "0") and not user.startswith(("root:", "0:"))
    cmd = _index(steps, "CMD", r".")
    assert users[-1] < _index(steps, "RUN", r"warm_up") < cmd


def test_numba_cache_dir_is_set_and_owned_by_the_user() -> None:
    steps = instructions()
    env = " ".join(step.argument for step in steps if step.keyword == "ENV")
    match = re.search(r"NUMBA_CACHE_DIR=(\S+)", env)
    assert match, env
    cache = match.group(1)
    user = steps[_index(steps, "USER", r".")].argument
    chown = steps[_index(steps, "RUN", r"chown")].argument
    assert re.search(rf"chown -R {user}:{user} .*{re.escape(str(Path(cache).parent))}", chown)


def test_the_warm_step_calls_an_evaluation_not_an_import() -> None:
    warm = _warm_step(instructions())
    assert warm == 'python -c "from worker.jobs import warm_up; warm_up()"'
    assert "evaluate(" in inspect.getsource(warm_up)


@pytest.mark.slow
def test_the_warm_step_leaves_compiled_kernels_in_numba_cache_dir(tmp_path: Path) -> None:
    cache = tmp_path / "numba"
    cache.mkdir()
    env = os.environ | {
        "NUMBA_CACHE_DIR": str(cache),
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
    }
    env.setdefault("PYTHONPATH", str(REPO))
    finished = subprocess.run(
        ["sh", "-c", _warm_step(instructions())],
        cwd=REPO,
        env=env,
        capture_output=True,
        timeout=600,
    )
    assert finished.returncode == 0, finished.stderr.decode()
    indexes = list(cache.rglob("*.nbi"))
    compiled = list(cache.rglob("*.nbc"))
    assert compiled and indexes, sorted(p.name for p in cache.rglob("*"))
    assert any("rollout" in p.name for p in compiled)
