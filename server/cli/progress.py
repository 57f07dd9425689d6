"""The progress bar of `umevo run` and `umevo watch`: generations done, the best so far, the
time spent running (never the time paused or queued) and an estimate of the time left.

The bar is drawn from what the caller last read of the experiment, and `ExperimentBar.show`
is called once more with the final read, so it ends on the true final generation count and
best fitness (a run a fitness threshold stopped early ends full, at its own count).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from types import TracebackType

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn


def clock(seconds: float) -> str:
    """'0:01:05' for 65 s (hours grow past 9: '12:00:00')."""
    whole = max(0, round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


class RunningClock:
    """Seconds an experiment has spent running, from the statuses read at each poll.

    The time between two reads counts only when the earlier read saw it running, so a pause
    stops the clock. ``already_s`` is the running time before the first read (e.g. the sum of
    the stored generations' wall_s when following a run that started earlier).
    """

    def __init__(self, already_s: float = 0.0, now: Callable[[], float] = time.monotonic):
        self._now = now
        self._elapsed_s = already_s
        self._last: float | None = None
        self._running = False

    def observe(self, status: str) -> None:
        now = self._now()
        if self._running and self._last is not None:
            self._elapsed_s += now - self._last
        self._last = now
        self._running = status == "running"

    @property
    def elapsed_s(self) -> float:
        return self._elapsed_s

    def eta_s(self, done: int, total: int) -> float | None:
        """Time left at the pace so far (running seconds per generation); None before the
        first generation has completed."""
        if done <= 0:
            return None
        return max(0.0, self._elapsed_s / done * max(0, total - done))


def describe_time(running: RunningClock, done: int, total: int, status: str) -> str:
    """'0:00:42 elapsed, ETA 0:01:10', as the bar's last column shows it."""
    text = f"{clock(running.elapsed_s)} elapsed"
    if status in ("completed", "cancelled", "failed"):
        return text
    eta = running.eta_s(done, total)
    if status == "paused":
        return f"{text}, paused"
    return f"{text}, ETA {'-:--:--' if eta is None else clock(eta)}"


class ExperimentBar:
    """A rich progress bar for one experiment; a context manager, like rich's Progress."""

    def __init__(
        self,
        console: Console,
        description: str,
        total: int,
        *,
        running: RunningClock | None = None,
        show_status: bool = False,
        disable: bool = False,
    ) -> None:
        columns = [
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("best {task.fields[best]}"),
        ]
        if show_status:
            columns.append(TextColumn("{task.fields[status]}"))
        columns.append(TextColumn("{task.fields[time]}"))
        self.running = running or RunningClock()
        self._progress = Progress(*columns, console=console, disable=disable)
        self._total = total
        self._task: TaskID = self._progress.add_task(
            description, total=total, best="-", status="", time=""
        )

    def __enter__(self) -> ExperimentBar:
        self._progress.__enter__()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._progress.__exit__(kind, value, traceback)

    def show(self, done: int, best: float | None, status: str) -> None:
        """Draw the experiment as just read: ``done`` completed generations, ``best`` fitness
        so far (m), ``status``. A completed run ends full even when it stopped early."""
        self.running.observe(status)
        total = done if status == "completed" else self._total
        self._progress.update(
            self._task,
            completed=done,
            total=total,
            best="-" if best is None else f"{best:.3f} m",
            status=status,
            time=describe_time(self.running, done, total, status),
        )
