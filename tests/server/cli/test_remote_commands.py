"""`umevo pause | resume | cancel | results | watch` as a person meets them: the real `umevo`
command, a subprocess, against a real embedded `umevo serve`, asserting on what it prints."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from core.spec import ExperimentSpec
from server.cli.summary import dominant_term_lines
from tests.server.api.conftest import tiny_spec
from tests.serving import REPO, free_port, start_serve, stop, wait_until_serving

pytestmark = pytest.mark.slow

TOKEN = "cli-steer-token"
LONG = tiny_spec(name="long", ga={"population_size": 4, "generations": 20000})
SHORT = tiny_spec(name="short", evaluation={"steps": 120, "copies": 3})


@dataclass(frozen=True)
class Served:
    url: str
    http: httpx.Client


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    home = tmp_path_factory.mktemp("served")
    port = free_port()
    log = home / "serve.log"
    env = {"UMEVO_API_TOKEN": TOKEN, "UMEVO_WORKERS": "1"}
    process = start_serve(home / "data", port, log, env)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(url, process, log)
        auth = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=url, headers=auth, timeout=30) as http:
            yield Served(url, http)
    finally:
        stop(process)


def umevo(
    args: list[str], cwd: Path, token: str | None = TOKEN, timeout: float = 300
) -> subprocess.CompletedProcess[str]:
    variables = {
        k: v
        for k, v in os.environ.items()
        if k not in ("UMEVO_API_TOKEN", "UMEVO_DATA_DIR", "UMEVO_SERVER")
    }
    variables |= {"PYTHONPATH": str(REPO), "COLUMNS": "200"}
    if token is not None:
        variables["UMEVO_API_TOKEN"] = token
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=cwd,
        env=variables,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def submit(served: Served, spec: dict[str, Any]) -> str:
    response = served.http.post("/experiments", json=spec)
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def read(served: Served, experiment_id: str) -> dict[str, Any]:
    return dict(served.http.get(f"/experiments/{experiment_id}").json())


def wait_for_status(served: Served, experiment_id: str, *statuses: str) -> dict[str, Any]:
    deadline = time.monotonic() + 240
    while (experiment := read(served, experiment_id))["status"] not in statuses:
        assert time.monotonic() < deadline, f"{experiment_id} never became {statuses}"
        time.sleep(0.1)
    return experiment


def test_pause_resume_and_cancel_say_what_happened_and_what_next(
    served: Served, tmp_path: Path
) -> None:
    eid = submit(served, LONG)
    wait_for_status(served, eid, "running")

    paused = umevo(["pause", eid, "--server", served.url], tmp_path)
    assert paused.returncode == 0, paused.stderr
    assert re.fullmatch(
        rf"{eid} paused at \d+/20000 generations \(a generation being evaluated is finished "
        rf"first\); umevo resume {eid} continues it\n",
        paused.stdout,
    ), paused.stdout
    assert read(served, eid)["status"] == "paused"

    again = umevo(["pause", eid, "--server", served.url], tmp_path)
    assert again.returncode == 0 and f"{eid} is already paused" in again.stdout

    resumed = umevo(["resume", eid, "--server", served.url], tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{eid} running again from" in resumed.stdout
    assert f"umevo watch {eid}" in resumed.stdout
    assert read(served, eid)["status"] == "running"

    cancelled = umevo(["cancel", eid, "--server", served.url], tmp_path)
    assert cancelled.returncode == 0, cancelled.stderr
    assert re.match(rf"{eid} cancelled at \d+/20000 generations, for good", cancelled.stdout)
    assert f"umevo results {eid}" in cancelled.stdout
    assert read(served, eid)["status"] == "cancelled"


@pytest.mark.parametrize("action", ["pause", "resume", "cancel"])
def test_a_change_a_final_experiment_cannot_make_is_refused_naming_its_status(
    served: Served, tmp_path: Path, action: str
) -> None:
    eid = submit(served, tiny_spec(name=f"done-{action}"))
    wait_for_status(served, eid, "completed")
    done = umevo([action, eid, "--server", served.url], tmp_path)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.startswith(
        f"umevo: cannot {action} {eid}: it is completed (5/5 generations), which is final"
    ), done.stderr
    assert "submit its spec anew" in done.stderr and "Traceback" not in done.stderr
    assert read(served, eid)["status"] == "completed"


@pytest.mark.parametrize("action", ["pause", "resume", "cancel"])
def test_steering_an_unknown_id_names_the_command_that_lists_the_ids(
    served: Served, tmp_path: Path, action: str
) -> None:
    done = umevo([action, "exp-nope", "--server", served.url], tmp_path)
    assert done.returncode == 2
    assert "'exp-nope' not found" in done.stderr
    assert "umevo status lists the experiments" in done.stderr
    assert "Traceback" not in done.stderr


def test_steering_without_a_token_says_how_to_give_one_and_changes_nothing(
    served: Served, tmp_path: Path
) -> None:
    eid = submit(served, LONG)
    done = umevo(["pause", eid, "--server", served.url], tmp_path, token=None)
    assert done.returncode == 2
    assert "none was given" in done.stderr
    assert "--token" in done.stderr and "UMEVO_API_TOKEN" in done.stderr
    assert read(served, eid)["status"] in ("queued", "running")
    served.http.post(f"/experiments/{eid}/cancel")


def test_results_is_a_summary_with_the_best_copies_and_its_dominant_terms(
    served: Served, tmp_path: Path
) -> None:
    eid = submit(served, SHORT)
    experiment = wait_for_status(served, eid, "completed")
    best = served.http.get(f"/experiments/{eid}/best").json()
    pictures = tmp_path / "pictures"

    done = umevo(["results", eid, "--server", served.url, "--png", str(pictures)], tmp_path)
    assert done.returncode == 0, done.stderr
    text = done.stdout
    assert text.startswith(f"short ({eid}): completed, 5/5 generations, ")
    assert (
        f"best fitness {experiment['best_fitness']:.3f} m in generation {best['generation']}, "
        f"individual {best['index']}"
    ) in text
    assert re.search(
        rf"how the best organiser's 3 copies ended, replayed in generation "
        rf"{best['generation']}'s environment: ",
        text,
    )
    assert len(re.findall(r"^  copy \d: ", text, re.MULTILINE)) == 3
    # The same lines as `umevo run` prints for that organiser (one function makes both).
    spec = ExperimentSpec.model_validate(SHORT)
    for line in dominant_term_lines(spec, np.array(best["chromosome"])):
        assert f"{line}\n" in text
    for name in ["best-arena.png", *(f"best-timeline-copy{c}.png" for c in range(3))]:
        assert (pictures / name).stat().st_size > 0
        assert f"wrote {pictures / name}" in text
    assert "warning" not in text  # replayed here, the best scores its stored fitness
    assert "┃ generation" not in text  # no per-generation table unless asked
    assert f"umevo results {eid} --generations" in text

    table = umevo(["results", eid, "--server", served.url, "--generations"], tmp_path)
    assert table.returncode == 0, table.stderr
    rows = re.findall(r"^│\s*(\d+)\s*│", table.stdout, re.MULTILINE)
    assert rows == ["0", "1", "2", "3", "4"]
    assert "dominant terms of the best organiser" in table.stdout

    as_json = umevo(["results", eid, "--server", served.url, "--json"], tmp_path)
    shown = json.loads(as_json.stdout)
    assert len(shown["generations"]) == 5 and shown["best"]["index"] == best["index"]


def test_results_before_any_generation_completed_says_so(served: Served, tmp_path: Path) -> None:
    eid = submit(served, LONG)
    served.http.post(f"/experiments/{eid}/pause")
    experiment = read(served, eid)
    done = umevo(["results", eid, "--server", served.url], tmp_path)
    served.http.post(f"/experiments/{eid}/cancel")
    assert done.returncode == 0, done.stderr
    if experiment["current_generation"] == 0:
        assert "no generation has completed yet" in done.stdout
    else:  # it had started a generation before the pause: the best so far is shown
        assert "best fitness" in done.stdout


def test_watch_ends_on_the_final_generation_count_and_best(served: Served, tmp_path: Path) -> None:
    eid = submit(served, tiny_spec(name="watched", ga={"population_size": 4, "generations": 40}))
    served.http.post(f"/experiments/{eid}/pause")
    watcher = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "watch", eid, "--server", served.url,
         "--interval", "0.2"],
        cwd=tmp_path,
        env=os.environ | {"PYTHONPATH": str(REPO), "COLUMNS": "200"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    time.sleep(1.0)  # it follows the paused experiment a while (no assertion on time)
    served.http.post(f"/experiments/{eid}/resume")
    out, err = watcher.communicate(timeout=240)
    assert watcher.returncode == 0, err
    final = read(served, eid)
    assert final["status"] == "completed"
    bar = [line for line in out.splitlines() if line.startswith("watched")]
    assert bar, out
    assert re.search(
        rf" 40/40 best {final['best_fitness']:.3f} m completed \d+:\d\d:\d\d elapsed$", bar[-1]
    ), bar[-1]
    assert f"{eid} completed; best fitness {final['best_fitness']:.3f}" in out


def _status_elapsed(served: Served, eid: str, cwd: Path) -> str:
    shown = umevo(["status", eid, "--server", served.url], cwd)
    assert shown.returncode == 0, shown.stderr
    line = next(line for line in shown.stdout.splitlines() if line.startswith("elapsed"))
    return line.removeprefix("elapsed").strip()


def test_status_elapsed_is_the_time_running_and_stands_still_while_paused(
    served: Served, tmp_path: Path
) -> None:
    eid = submit(served, LONG)
    wait_for_status(served, eid, "running")
    while read(served, eid)["current_generation"] < 3:
        time.sleep(0.05)
    served.http.post(f"/experiments/{eid}/pause")
    time.sleep(1.0)  # the coordinator lets the paused experiment go (no assertion on time)
    before = _status_elapsed(served, eid, tmp_path)
    time.sleep(1.5)  # paused: the time passes, the experiment does not run
    after = _status_elapsed(served, eid, tmp_path)
    served.http.post(f"/experiments/{eid}/cancel")
    # What it shows: its generations' wall time, the time paused left out, and it says so.
    generations = served.http.get(f"/experiments/{eid}/generations?limit=20000").json()["items"]
    worked = sum(g["wall_s"] for g in generations if g["status"] == "complete")
    assert before == after == f"{worked:.1f} s running (time paused or queued not counted)"
