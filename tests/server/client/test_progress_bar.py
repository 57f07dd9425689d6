"""`Client.wait(progress="bar")`: a bar of generations with its ETA that ends on the final
count and best, for a notebook (tqdm's widget there) or a terminal."""

from __future__ import annotations

import io
from typing import Any

import pytest

from server.client import Client, ExperimentFailed
from server.client.progress import bar
from tests.server.api.conftest import tiny_spec


def _experiment(generation: int, total: int, status: str, best: float | None) -> dict[str, Any]:
    return {
        "id": "exp-1",
        "status": status,
        "current_generation": generation,
        "generations": total,
        "best_fitness": best,
    }


def test_the_bar_ends_on_the_final_count_and_best_not_a_stale_one() -> None:
    out = io.StringIO()
    show = bar(out)
    show(_experiment(0, 10, "queued", None))
    show(_experiment(4, 10, "running", 1.5))
    show(_experiment(10, 10, "completed", 2.25))
    drawn = out.getvalue()
    show(_experiment(10, 10, "completed", 2.25))  # a poll after the end draws nothing more
    assert out.getvalue() == drawn
    final = drawn.rstrip("\n").split("\r")[-1]
    assert "10/10" in final and "completed, best 2.250" in final
    assert "4/10" in out.getvalue() and "best 1.500" in out.getvalue()


def test_the_bar_follows_an_extension_of_the_total() -> None:
    out = io.StringIO()
    show = bar(out)
    show(_experiment(5, 5, "running", 1.0))
    show(_experiment(6, 8, "running", 1.1))
    assert "6/8" in out.getvalue().split("\r")[-1]


def test_wait_with_a_bar_draws_the_experiment_and_raises_when_it_ends_cancelled(
    api: Client,
    capsys: pytest.CaptureFixture[str],
) -> None:
    experiment = api.submit(tiny_spec())
    api.cancel(experiment["id"])
    with pytest.raises(ExperimentFailed, match="ended cancelled"):
        api.wait(experiment["id"], progress="bar")
    err = capsys.readouterr().err
    assert experiment["id"] in err and "0/5" in err and "cancelled, best -" in err
