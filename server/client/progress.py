"""The progress displays of :meth:`Client.wait`: one line per change (``progress=True``),
which reads the same in a terminal, a log and a notebook cell, or a bar with an ETA
(``progress="bar"``: tqdm's, a widget in a notebook, text elsewhere)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TextIO

from tqdm.auto import tqdm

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


#: Statuses after which an experiment computes nothing more: the bar is closed.
ENDED = ("completed", "failed", "cancelled")


def bar(stream: TextIO | None = None) -> ProgressCallback:
    """A callback drawing a bar of completed generations with the best fitness beside it.

    The bar's total follows the experiment's (an extension raises it), it ends on the
    experiment's final count and best (never a stale 99/100), and closes once it has ended.
    """
    drawn: list[Any] = []

    def show(experiment: dict[str, Any]) -> None:
        if not drawn:
            drawn.append(
                tqdm(
                    total=experiment["generations"],
                    desc=experiment["id"],
                    unit="gen",
                    file=stream or sys.stderr,
                    dynamic_ncols=True,
                )
            )
        progress = drawn[0]
        if progress.disable:  # closed: a poll after the end changes nothing
            return
        progress.total = experiment["generations"]
        progress.n = experiment["current_generation"]
        best = experiment.get("best_fitness")
        progress.set_postfix_str(
            f"{experiment['status']}, best {'-' if best is None else f'{best:.3f}'}",
            refresh=False,
        )
        progress.refresh()
        if experiment["status"] in ENDED:
            progress.close()

    return show
