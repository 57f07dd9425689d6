"""The simple progress display of :meth:`Client.wait`: one line per change, so it reads the
same in a terminal, a log and a notebook cell."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TextIO

ProgressCallback = Callable[[dict[str, Any]], None]


def describe(experiment: dict[str, Any]) -> str:
    """``exp-… running: 3/10 generations, best 1.234``."""
    best = experiment.get("best_fitness")
    shown = "-" if best is None else f"{best:.3f}"
    return (
        f"{experiment['id']} {experiment['status']}: {experiment['current_generation']}/"
        f"{experiment['generations']} generations, best {shown}"
    )


def printer(stream: TextIO | None = None) -> ProgressCallback:
    """A callback printing :func:`describe` of each poll that differs from the one before."""
    last: list[str] = []

    def show(experiment: dict[str, Any]) -> None:
        line = describe(experiment)
        if last != [line]:
            last[:] = [line]
            print(line, file=stream or sys.stderr, flush=True)

    return show
