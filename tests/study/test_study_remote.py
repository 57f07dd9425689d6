"""`umevo study paper --server URL`: the study submitted to a running `umevo serve` over HTTP
(a tiny budget, so the test is about the path, not the science)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from core.study import plan
from server.cli.main import main
from server.study.report import DATA, REPORT
from tests.serving import free_port, serving

TOKEN = "study-token"
TINY = plan.Budget(
    name="reduced",
    population=4,
    copies=2,
    steps=60,
    battery_life_s=1.0,
    basic_generations=2,
    basic_seeds=(1,),
    generality_generations=2,
    generality_seeds=(1,),
    validation_episodes=2,
    random_organisers=4,
)

pytestmark = pytest.mark.slow


@pytest.fixture
def server(tmp_path: Path) -> Iterator[str]:
    env = {"UMEVO_API_TOKEN": TOKEN, "UMEVO_WORKERS": "2"}
    with serving(tmp_path / "server", tmp_path / "serve.log", env) as url:
        yield url


def test_study_through_a_remote_server_stores_every_run_there_and_reuses_them(
    server: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(plan.BUDGETS, "reduced", TINY)
    out = tmp_path / "report"
    second = ["study", "paper", "--edition", "2"]  # TINY is the second edition's reduced budget
    args = [*second, "--server", server, "--token", TOKEN, "--out", str(out)]
    assert main(args) == 0
    data = json.loads((out / DATA).read_text())
    runs = plan.study_plan(TINY)
    assert set(data["runs"]) == {run.key for run in runs}
    listed = httpx.get(f"{server}/experiments", params={"limit": 200}).json()
    assert listed["total"] == len(runs)
    on_server = {item["id"]: item for item in listed["items"]}
    for key, numbers in data["runs"].items():
        experiment = on_server[numbers["experiment_id"]]
        assert experiment["status"] == "completed"
        assert experiment["name"] == f"study-reduced/{key}"
        assert experiment["best_fitness"] == numbers["best_fitness"]
    report = (out / REPORT).read_text()
    assert "## Results" in report and "## Conclusion" in report

    again = tmp_path / "again"
    assert main([*args[:-1], str(again)]) == 0  # a second run submits nothing new
    assert httpx.get(f"{server}/experiments").json()["total"] == len(runs)
    assert json.loads((again / DATA).read_text()) == data


def test_study_reports_an_unreachable_server_with_exit_code_3(
    capsys: pytest.CaptureFixture[str],
) -> None:
    url = f"http://127.0.0.1:{free_port()}"
    assert main(["study", "paper", "--server", url, "--token", TOKEN]) == 3
    assert "cannot reach the umevo server" in capsys.readouterr().err
