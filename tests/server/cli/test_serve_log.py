"""What a real `umevo serve`'s log tells its operator: that it resumes an experiment a killed
`umevo run` left running, and one line per experiment event."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path
from typing import Any

import httpx

from server.storage import ExperimentStatus, SqlStorage, sqlite_url_for
from tests.server.cli.test_run_resume import SPEC_YAML, START_TIMEOUT_S, stored_generations, umevo
from tests.serving import free_port, serving, start_serve, stop

TOKEN = "log-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
ENV = {"UMEVO_WORKERS": "1", "UMEVO_API_TOKEN": TOKEN}


def wait_for(url: str, experiment_id: str, status: str) -> dict[str, Any]:
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        body: dict[str, Any] = httpx.get(f"{url}/experiments/{experiment_id}").json()
        if body["status"] == status:
            return body
        assert time.monotonic() < deadline, f"{experiment_id} is still {body['status']}"
        time.sleep(0.2)


def events(log: str, experiment_id: str) -> list[str]:
    """The experiment's event lines, as 'EVENT generation=G' (uvicorn's level prefix off)."""
    found = re.findall(rf"experiment (\w+) id={experiment_id} (generation=\d+)", log)
    return [f"{event} {generation}" for event, generation in found]


def test_serve_says_in_one_line_that_it_resumes_what_a_killed_run_left_running(
    tmp_path: Path,
) -> None:
    spec_path = tmp_path / "interrupt-me.yaml"
    spec_path.write_text(SPEC_YAML)
    data_dir = tmp_path / "data"
    run = umevo(["run", str(spec_path), "--workers", "1"], data_dir, start_new_session=True)
    deadline = time.monotonic() + START_TIMEOUT_S
    while stored_generations(data_dir) < 1:
        assert run.poll() is None and time.monotonic() < deadline, run.communicate()
        time.sleep(0.05)
    os.killpg(run.pid, signal.SIGKILL)
    run.communicate(timeout=60)
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    record = storage.list_experiments().items[0]
    storage.close()
    assert record.status == ExperimentStatus.RUNNING  # what a killed run leaves
    log_path = tmp_path / "serve.log"
    with serving(data_dir, log_path, ENV) as url:
        wait_for(url, record.id, "completed")
    log = log_path.read_text()
    lines = [line for line in log.splitlines() if "left running" in line]
    assert len(lines) == 1, log
    assert re.search(
        rf"experiment {record.id} \('interrupt-me'\) was left running at generation "
        rf"{record.current_generation} \(its last coordinator \S+:{run.pid}:\w+ has ended\): "
        "this coordinator resumes it",
        lines[0],
    ), lines[0]
    assert f"experiment completed id={record.id} generation=60" in log


def test_the_server_log_has_one_line_per_experiment_event(tmp_path: Path) -> None:
    tiny = {
        "name": "events",
        "seed": 1,
        "evaluation": {"steps": 50, "copies": 1},
        "ga": {"population_size": 4, "generations": 3},
    }
    long = {**tiny, "ga": {"population_size": 4, "generations": 20_000}}
    log_path = tmp_path / "serve.log"
    with serving(tmp_path / "data", log_path, ENV) as url:
        short_id = httpx.post(f"{url}/experiments", json=tiny, headers=AUTH).json()["id"]
        wait_for(url, short_id, "completed")
        extended = httpx.post(
            f"{url}/experiments/{short_id}/extend", json={"generations": 5}, headers=AUTH
        )
        assert extended.status_code == 200, extended.text
        wait_for(url, short_id, "completed")
        long_id = httpx.post(f"{url}/experiments", json=long, headers=AUTH).json()["id"]
        for action in ("pause", "resume", "cancel"):
            answer = httpx.post(f"{url}/experiments/{long_id}/{action}", headers=AUTH)
            assert answer.status_code == 200, answer.text
    log = log_path.read_text()
    assert events(log, short_id) == [
        "submitted generation=0",
        "started generation=0",
        "completed generation=3",
        "extended generation=3",
        "completed generation=5",
    ], log
    steered = [e.split()[0] for e in events(log, long_id) if not e.startswith("started")]
    assert steered == ["submitted", "paused", "resumed", "cancelled"], log


def test_a_server_told_to_use_an_unreachable_redis_logs_one_line_per_growing_back_off(
    tmp_path: Path,
) -> None:
    url = f"redis://:secret@127.0.0.1:{free_port()}/0"  # nothing listens there
    log_path = tmp_path / "serve.log"
    server = start_serve(tmp_path / "data", free_port(), log_path, {"UMEVO_REDIS_URL": url})
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while log_path.read_text().count("retrying in") < 4:
            assert server.poll() is None, log_path.read_text()
            assert time.monotonic() < deadline, log_path.read_text()
            time.sleep(0.2)
    finally:
        stop(server)
    log = log_path.read_text()
    lines = [line for line in log.splitlines() if "retrying in" in line]
    shown = url.replace(":secret@", ":***@")
    for n, (line, wait) in enumerate(zip(lines, ["0.5", "1.0", "2.0", "4.0"], strict=False), 1):
        assert f"cannot reach Redis at {shown} (UMEVO_REDIS_URL): " in line
        assert "Fix: start redis-server there, or correct UMEVO_REDIS_URL" in line
        assert line.endswith(f"retrying in {wait} s (failure {n})"), line
    assert "Traceback" not in log and "secret" not in log
