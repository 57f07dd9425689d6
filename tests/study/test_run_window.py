"""The study submits its runs through a window (server.study.runner.submit_and_wait): at most
`max_running` unfinished at once, in order, the next as one ends, so an interrupted study has
completed (and kept) runs instead of many half-done ones."""

from __future__ import annotations

from typing import Any

import pytest

from core.study import plan
from server.client import ErrorItem, QuotaExceeded
from server.study.runner import StudyError, _Pace, poll_pause_s, submit_and_wait

RUNS = plan.study_plan(plan.BUDGETS["reduced"])[:7]


class FakeServer:
    """Each submitted experiment completes after `polls` looks at it; records what is
    unfinished at each submission."""

    def __init__(self, polls: int = 3, fail: str | None = None, quota: int | None = None) -> None:
        self.polls, self.fail, self.quota = polls, fail, quota
        self.looks: dict[str, int] = {}
        self.order: list[str] = []
        self.unfinished_at_submit: list[int] = []
        self.confirmed: list[bool] = []
        self.refused = 0

    def submit(self, spec: dict[str, Any], key: str, *, confirm: bool = False) -> dict[str, str]:
        unfinished = sum(n < self.polls for n in self.looks.values())
        if self.quota is not None and unfinished >= self.quota:
            self.refused += 1
            raise QuotaExceeded(429, "quota_exceeded", [ErrorItem("UMEVO_QUOTA_EXPERIMENTS", "")])
        self.confirmed.append(confirm)
        self.unfinished_at_submit.append(unfinished)
        experiment_id = f"exp-{len(self.order)}"
        self.order.append(key)
        self.looks[experiment_id] = 0
        return {"id": experiment_id}

    def experiment(self, experiment_id: str) -> dict[str, Any]:
        self.looks[experiment_id] += 1
        done = self.looks[experiment_id] >= self.polls
        status = "completed" if done else "running"
        if done and self.fail == experiment_id:
            status = "failed"
        return {"status": status, "current_generation": 1, "generations": 2, "error": "boom"}


@pytest.mark.parametrize("max_running", [1, 3])
def test_at_most_max_running_runs_are_unfinished_and_all_are_submitted_in_order(
    max_running: int,
) -> None:
    server = FakeServer()
    ended: list[tuple[str, str]] = []
    progress: list[int] = []
    submit_and_wait(
        server,  # type: ignore[arg-type]
        RUNS,
        lambda done, total, runs_done: progress.append(runs_done),
        on_done=lambda key, eid: ended.append((key, eid)),
        max_running=max_running,
        poll_interval_s=0.0,
    )
    assert server.order == [run.idempotency_key() for run in RUNS]
    assert max(server.unfinished_at_submit) == max_running - 1  # the window was full, never over
    assert [key for key, _ in ended] == [run.key for run in RUNS]  # they end one after another
    assert progress[-1] == len(RUNS) and progress == sorted(progress)


def test_without_a_window_every_run_is_submitted_at_once() -> None:
    server = FakeServer()
    submit_and_wait(server, RUNS, poll_interval_s=0.0)  # type: ignore[arg-type]
    assert server.unfinished_at_submit == list(range(len(RUNS)))


def test_a_failed_run_stops_the_study_naming_it() -> None:
    server = FakeServer(fail="exp-1")
    with pytest.raises(StudyError, match=f"run {RUNS[1].key} .* ended failed: boom"):
        submit_and_wait(server, RUNS, max_running=2, poll_interval_s=0.0)  # type: ignore[arg-type]
    assert len(server.order) < len(RUNS)  # the rest were never submitted


def test_a_window_below_one_is_refused() -> None:
    with pytest.raises(ValueError, match="max_running=0 must be at least 1"):
        submit_and_wait(FakeServer(), RUNS, max_running=0)  # type: ignore[arg-type]


def test_looks_wait_half_the_time_until_the_soonest_expected_end_within_bounds() -> None:
    assert poll_pause_s([100.0, 300.0], base_s=1.0, longest_s=10.0) == 10.0  # far away: longest
    assert poll_pause_s([300.0, 6.0], base_s=1.0, longest_s=10.0) == 3.0  # half the soonest
    assert poll_pause_s([0.4], base_s=1.0, longest_s=10.0) == 1.0  # never below the base
    assert poll_pause_s([100.0, None], base_s=1.0, longest_s=10.0) == 1.0  # a run not yet timed
    assert poll_pause_s([], base_s=1.0, longest_s=10.0) == 1.0


def test_a_runs_expected_end_follows_its_rate_since_it_was_first_seen() -> None:
    pace = _Pace(since_s=100.0, since_generation=10)
    assert pace.seconds_left(110.0, 20, 200) == pytest.approx(180.0)  # 1 generation/s, 180 left
    assert pace.seconds_left(110.0, 10, 200) is None  # no progress yet


def test_runs_refused_for_the_tokens_quota_wait_for_one_of_theirs_to_end_and_all_are_run() -> None:
    server = FakeServer(quota=2)
    submit_and_wait(server, RUNS, poll_interval_s=0.0)  # type: ignore[arg-type]
    assert server.order == [run.idempotency_key() for run in RUNS]
    assert max(server.unfinished_at_submit) == 1  # never above the server's quota of 2
    assert server.refused >= 1  # the quota was met, and waited out
    assert all(server.confirmed)  # the study's runs are confirmed: it printed its cost first


def test_a_quota_full_of_other_work_stops_the_study_with_the_servers_answer() -> None:
    server = FakeServer(quota=0)
    with pytest.raises(QuotaExceeded):
        submit_and_wait(server, RUNS, poll_interval_s=0.0)  # type: ignore[arg-type]
    assert server.order == []
