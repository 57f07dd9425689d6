"""provenance.json's compute time: a study run across sessions counts only when a run was open."""

from __future__ import annotations

from types import SimpleNamespace

from server.cli.study import busy_s


def _run(start: str, end: str | None) -> SimpleNamespace:
    day = "2026-12-22T"
    return SimpleNamespace(
        started_at=f"{day}{start}+00:00", finished_at=f"{day}{end}+00:00" if end else None
    )


def test_overlapping_runs_count_once_and_the_gap_between_sessions_not_at_all() -> None:
    runs = [
        _run("08:00:00", "08:10:00"),
        _run("08:05:00", "08:20:00"),  # overlaps the first: 08:00-08:20 is 20 min
        _run("08:20:00", "08:30:00"),  # touches it: 08:00-08:30
        _run("11:00:00", "11:15:00"),  # the next session, after a 2.5 h gap
    ]
    assert busy_s(runs) == 45 * 60


def test_a_run_contained_in_another_adds_nothing_and_unfinished_runs_are_left_out() -> None:
    runs = [_run("09:00:00", "10:00:00"), _run("09:10:00", "09:20:00"), _run("09:30:00", None)]
    assert busy_s(runs) == 3600


def test_no_timed_run_gives_no_figure() -> None:
    assert busy_s([SimpleNamespace(started_at=None, finished_at=None)]) is None
