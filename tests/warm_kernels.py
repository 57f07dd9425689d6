"""Fill numba's compile cache with the simulator's kernels while pytest-xdist's workers
collect, before any test runs (a plugin of `tests/conftest.py`), so that the workers, and the
servers, pools and workers the tests start, load the kernels instead of each compiling its own
copy at the same moment (about 20-30 s of CPU per process and kernel, cold).

    python -m tests.warm_kernels PART...

Each part is one group of kernels, run in a process of its own, the parts side by side. On a
warm cache (numba checks each kernel's source file) a part only loads the kernels, in seconds.
A part that fails is reported and otherwise ignored: the tests then compile, and fail, alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

QUARTET = ["B1.1", "B2.1", "B3.1", "B4.1"]


def _evaluate(evaluation: dict[str, object]) -> None:
    from core.evaluation.evaluate import evaluate
    from core.evaluation.organiser import genome_layout
    from core.spec import ExperimentSpec

    spec = ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": QUARTET},
            "evaluation": {"copies": 1, "steps": 4, **evaluation},
        }
    )
    evaluate(spec, np.zeros((1, genome_layout(spec.organiser).n_genes)), 0)


def _oracle() -> None:
    from core.evaluation.oracle import oracle_evaluate
    from core.spec import ExperimentSpec

    for avoid in ("arena", "robots"):
        spec = ExperimentSpec.model_validate(
            {
                "organiser": {"behaviours": QUARTET},
                "evaluation": {"copies": 1, "steps": 14, "obstacles_avoid": avoid},
            }
        )
        oracle_evaluate(spec, 0, every=7)


#: The groups, about equal in CPU when cold (measured: kernel 2 with both avoidance models
#: 30 s of CPU, kernel 1 and the oracle's look-ahead together 54 s).
PARTS: dict[str, Callable[[], None]] = {
    "kernel-2": lambda: (_evaluate({}), _evaluate({"obstacles_avoid": "robots"})),
    "kernel-1": lambda: _evaluate(
        {"kernel": 1, "charging": "at_rest", "task_credit": "own_motion"}
    ),
    "oracle": _oracle,
}


def main(argv: list[str]) -> int:
    unknown = [part for part in argv if part not in PARTS]
    if unknown or not argv:
        print(f"usage: python -m tests.warm_kernels {' '.join(PARTS)}", file=sys.stderr)
        return 2
    for part in argv:
        PARTS[part]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))


class _Warming:
    """The part processes the controller started, waited for once."""

    def __init__(self, config: pytest.Config) -> None:
        self.config = config
        path = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
        self.started = time.monotonic()
        self.processes = {
            part: subprocess.Popen(
                [sys.executable, "-m", "tests.warm_kernels", part],
                cwd=REPO,
                env=os.environ | {"PYTHONPATH": path},
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
            for part in PARTS
        }
        self.waited = False

    def wait(self) -> None:
        self.waited = True
        failed = []
        for part, process in self.processes.items():
            _, err = process.communicate()
            if process.returncode != 0:
                failed.append(f"{part} (exit {process.returncode}): {err.decode()[-400:]}")
        took = time.monotonic() - self.started
        line = (
            f"warming numba's cache failed, the tests compile alone: {'; '.join(failed)}"
            if failed
            else f"numba's cache warmed in {took:.0f} s ({', '.join(self.processes)})"
        )
        reporter = self.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line(line)


_warming: list[_Warming] = []


def pytest_sessionstart(session: pytest.Session) -> None:
    """On the xdist controller only (it has the `dsession` plugin): start the parts."""
    if session.config.pluginmanager.get_plugin("dsession") is not None:
        _warming.append(_Warming(session.config))


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_node_collection_finished(node: object, ids: list[str]) -> None:
    """Before the first test is scheduled (the workers collect meanwhile)."""
    for warming in _warming:
        if not warming.waited:
            warming.wait()
