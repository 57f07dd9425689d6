"""numba's cache is kept per version of core's source, so an edited kernel never runs stale."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from core import jit_cache
from core.evaluation import advance2
from core.jit_cache import PREFIX, source_digest, versioned_folder

CALLER = """
from numba import njit
from kernels.callee import step

@njit(cache=True)
def run(x):
    return step(x)
"""
RUN = """
import os, sys
sys.path.insert(0, {root!r})
if {versioned}:
    from core.jit_cache import source_digest, versioned_folder
    os.environ["NUMBA_CACHE_DIR"] = versioned_folder({base!r}, source_digest({package!r}))
else:
    os.environ["NUMBA_CACHE_DIR"] = {base!r}
from kernels.caller import run
print(run(1.0))
"""


def _package(root: Path, step: str) -> Path:
    package = root / "kernels"
    package.mkdir(exist_ok=True)
    (package / "__init__.py").write_text("")
    (package / "caller.py").write_text(CALLER)
    callee = f"from numba import njit\n\n@njit(cache=True)\ndef step(x):\n    return {step}\n"
    (package / "callee.py").write_text(callee)
    return package


def _run(root: Path, base: Path, versioned: bool) -> float:
    code = RUN.format(
        root=str(root), base=str(base), package=str(root / "kernels"), versioned=versioned
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env
    )
    assert out.returncode == 0, out.stderr
    return float(out.stdout.strip())


def test_plain_numba_runs_a_stale_callee_and_the_versioned_cache_does_not(tmp_path: Path) -> None:
    for versioned in (False, True):
        root = tmp_path / f"versioned_{versioned}"
        root.mkdir()
        _package(root, "x + 1.0")
        assert _run(root, root / "cache", versioned) == 2.0
        _package(root, "x + 10.0")  # the callee's file alone changes
        # numba checks the caller's file only: without versioning it loads the old code
        assert _run(root, root / "cache", versioned) == (11.0 if versioned else 2.0)


def test_the_digest_changes_with_any_source_file_and_only_with_them(tmp_path: Path) -> None:
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "a.py").write_text("A = 1\n")
    (tmp_path / "b.py").write_text("B = 1\n")
    first = source_digest(tmp_path)
    (tmp_path / "notes.txt").write_text("not source")
    assert source_digest(tmp_path) == first
    (tmp_path / "sim" / "a.py").write_text("A = 2\n")
    assert source_digest(tmp_path) != first


def test_a_versioned_folder_is_kept_as_it_is_by_child_processes() -> None:
    folder = versioned_folder("/var/cache/umevo/numba", "ab" * 32)
    assert folder == "/var/cache/umevo/numba/" + PREFIX + "ab" * 8
    assert versioned_folder(folder, "cd" * 32) == folder


def test_core_kernels_cache_in_the_folder_of_this_source() -> None:
    folder = versioned_folder(os.environ["NUMBA_CACHE_DIR"], source_digest(jit_cache.CORE))
    assert os.environ["NUMBA_CACHE_DIR"] == folder
    cache_path = advance2.advance_robot._cache._cache_path  # numba internals, not API
    assert Path(cache_path).resolve().is_relative_to(Path(folder).resolve())
