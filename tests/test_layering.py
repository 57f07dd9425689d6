"""The layers import downwards only: core <- server <- its CLI (server/cli, the top layer,
which also starts workers: `umevo worker`); worker uses core and server's execution layer.
Every import of every module counts, also those inside functions (a "late" import is still a
dependency), relative ones, and ``importlib.import_module("...")`` with a literal."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.serving import REPO

CLI = "server.cli"
# (modules under this package, except under this one, may not import this package, because)
RULES = [
    ("core", None, "server", "core is pure computation, below the service"),
    ("core", None, "worker", "core is pure computation, below the workers"),
    ("server", CLI, "worker", "the server reaches workers through Redis, never by import"),
    ("server", CLI, CLI, "only the CLI may import the CLI: it is the top layer"),
]


def module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, root: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in the file, wherever it stands."""
    package = module_name(path, root).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[: len(package) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
            found.append((node.lineno, base))
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            found.append((node.lineno, node.args[0].value))
    return found


def is_within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def violations(root: Path = REPO) -> list[str]:
    problems = []
    for top in ("core", "server", "worker"):
        for path in sorted((root / top).rglob("*.py")):
            name = module_name(path, root)
            for line, imported in imported_modules(path, root):
                where = f"{path.relative_to(root)}:{line} imports {imported}"
                for lower, exempt, higher, why in RULES:
                    if (
                        is_within(name, lower)
                        and not (exempt and is_within(name, exempt))
                        and is_within(imported, higher)
                    ):
                        problems.append(f"{where}: {why}")
    return sorted(set(problems))


def test_no_module_imports_a_layer_above_its_own() -> None:
    problems = violations()
    assert not problems, "imports against the layering:\n" + "\n".join(problems)


@pytest.mark.parametrize(
    ("module", "source", "broken"),
    [
        ("core/x.py", "def f():\n    from server.settings import get_settings\n", True),
        ("server/x.py", "import worker.jobs\n", True),
        ("server/study/x.py", "from server.cli.remote import make_client\n", True),
        ("server/study/x.py", "from ..cli import remote\n", True),
        ("server/x.py", "import importlib\nimportlib.import_module('worker.jobs')\n", True),
        ("server/cli/x.py", "from server.cli.remote import make_client\n", False),
        ("server/cli/x.py", "def f():\n    from worker.worker import run_worker\n", False),
        ("worker/x.py", "from server.execution.messages import EvaluationJob\n", False),
    ],
)
def test_the_check_sees_imports_inside_functions_and_relative_ones(
    tmp_path: Path, module: str, source: str, broken: bool
) -> None:
    path = tmp_path / module
    path.parent.mkdir(parents=True)
    path.write_text(source)
    for top in ("core", "server", "worker"):
        (tmp_path / top).mkdir(exist_ok=True)
    assert bool(violations(tmp_path)) is broken
