"""`umevo study paper --server URL`: the study submitted to a running `umevo serve` over HTTP
(a tiny budget, so the test is about the path, not the science)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from core.study import plan
from server.cli.main import main
from server.study.report import DATA, REPORT

REPO = Path(__file__).resolve().parents[2]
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def server(tmp_path: Path) -> Iterator[str]:
    port = _free_port()
    env = os.environ | {
        "UMEVO_DATA_DIR": str(tmp_path / "server"),
        "UMEVO_API_TOKEN": TOKEN,
        "UMEVO_WORKERS": "2",
    }
    for variable in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL"):
        env.pop(variable, None)
    log = (tmp_path / "serve.log").open("wb")
    process = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--port", str(port)],
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            if httpx.get(f"{url}/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        assert process.poll() is None, f"umevo serve exited: {(tmp_path / 'serve.log').read_text()}"
        assert time.monotonic() < deadline, "timed out waiting for umevo serve to start"
        time.sleep(0.1)
    try:
        yield url
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=30)


def test_study_through_a_remote_server_stores_every_run_there_and_reuses_them(
    server: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(plan.BUDGETS, "reduced", TINY)
    out = tmp_path / "report"
    args = ["study", "paper", "--server", server, "--token", TOKEN, "--out", str(out)]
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
    assert "## 6. Results" in (out / REPORT).read_text()

    again = tmp_path / "again"
    assert main([*args[:-1], str(again)]) == 0  # a second run submits nothing new
    assert httpx.get(f"{server}/experiments").json()["total"] == len(runs)
    assert json.loads((again / DATA).read_text()) == data


def test_study_reports_an_unreachable_server_with_exit_code_3(
    capsys: pytest.CaptureFixture[str],
) -> None:
    url = f"http://127.0.0.1:{_free_port()}"
    assert main(["study", "paper", "--server", url, "--token", TOKEN]) == 3
    assert "cannot reach the umevo server" in capsys.readouterr().err
