"""`umevo sweep FILE` here and against a server, and `umevo tag | note | archive | delete`,
run as a person runs them: real subprocesses, asserting on what they print."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx

from server.storage import SchemaNotReady, SqlStorage, sqlite_url_for
from tests.serving import REPO, serving

SWEEP = """\
name: grid
seed: 5
ga: {population_size: 4, generations: 3}
evaluation: {steps: 40, copies: 1}
sweep:
  grid:
    ga.elitism: [0, 1]
  seeds: [1, 2]
"""


def umevo(
    *args: str, tmp_path: Path, stdin: str = "", timeout_s: float = 300, **env: str
) -> subprocess.CompletedProcess[str]:
    variables = {k: v for k, v in os.environ.items() if not k.startswith("UMEVO_")}
    variables |= {"UMEVO_DATA_DIR": str(tmp_path / "data"), "UMEVO_WORKERS": "1", **env}
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=REPO,
        env=variables,
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def _file(tmp_path: Path, text: str = SWEEP) -> str:
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    return str(path)


def test_help_lists_sweep_tag_note_archive_and_delete(tmp_path: Path) -> None:
    shown = umevo("--help", tmp_path=tmp_path).stdout
    for command in ("sweep", "tag", "note", "archive", "delete"):
        assert f"\n    {command} " in shown, shown


def test_a_sweep_without_a_server_runs_its_grid_here_as_single_runs_would(
    tmp_path: Path,
) -> None:
    result = umevo("sweep", _file(tmp_path), "--json", tmp_path=tmp_path)

    assert result.returncode == 0, result.stderr
    assert "grid: 2 (ga.elitism) x 2 seeds = 4 experiments" in result.stderr
    assert "estimated compute: up to 1,920 robot-steps" in result.stderr
    summary = json.loads(result.stdout)
    rows = summary["experiments"]
    assert [(r["configuration"], r["seed"]) for r in rows] == [
        ({"ga.elitism": 0}, 1),
        ({"ga.elitism": 0}, 2),
        ({"ga.elitism": 1}, 1),
        ({"ga.elitism": 1}, 2),
    ]
    assert {r["status"] for r in rows} == {"completed"}
    storage = SqlStorage.from_url(sqlite_url_for(tmp_path / "data"))
    try:
        group = storage.get_group(summary["sweep_id"])
        assert [m.experiment_id for m in group.members] == [r["experiment_id"] for r in rows]
    finally:
        storage.close()
    # the third is exactly what `umevo run` makes of the same spec
    single = tmp_path / "single.yaml"
    single.write_text(
        "name: one\nseed: 1\nga: {population_size: 4, generations: 3, elitism: 1}\n"
        "evaluation: {steps: 40, copies: 1}\n"
    )
    run = umevo("run", str(single), "--json", "--out", str(tmp_path / "out"), tmp_path=tmp_path)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["best_fitness"] == rows[2]["best_fitness"]


def test_a_sweep_prints_a_table_by_configuration_and_where_it_is_stored(
    tmp_path: Path,
) -> None:
    result = umevo("sweep", _file(tmp_path), tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "median best" in result.stdout
    assert "ga.elitism=0" in result.stdout and "ga.elitism=1" in result.stdout
    assert "stored as sweep swp-" in result.stderr
    assert "#/sweeps/swp-" in result.stderr


def test_dry_run_lists_the_experiments_and_runs_nothing(tmp_path: Path) -> None:
    result = umevo("sweep", _file(tmp_path), "--dry-run", tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "grid elitism=0 seed 1",
        "grid elitism=0 seed 2",
        "grid elitism=1 seed 1",
        "grid elitism=1 seed 2",
    ]
    assert not (tmp_path / "data" / "umevo.sqlite").exists()


def test_a_bad_sweep_file_names_the_line_the_field_and_the_fix(tmp_path: Path) -> None:
    path = _file(tmp_path, SWEEP.replace("ga.elitism", "ga.elitsm"))
    result = umevo("sweep", path, tmp_path=tmp_path)
    assert result.returncode == 2
    assert f"umevo: {path} is not a valid sweep (1 problem):" in result.stderr
    assert (
        "line 7: sweep.grid.ga.elitsm: 'elitsm' is not a field of ga; did you mean ga.elitism?"
        in result.stderr
    )
    assert "Traceback" not in result.stderr


def test_a_grid_above_the_confirmation_threshold_needs_yes(tmp_path: Path) -> None:
    result = umevo("sweep", _file(tmp_path), tmp_path=tmp_path, UMEVO_ROBOT_STEPS_PER_CORE_S="0.1")
    assert result.returncode == 2
    assert "over its 4 experiments: more than UMEVO_CONFIRM_CORE_HOURS=1" in result.stderr
    assert f"umevo sweep {tmp_path / 'sweep.yaml'} --yes" in result.stderr
    assert not (tmp_path / "data" / "umevo.sqlite").exists()


def test_a_sweep_goes_to_a_server_and_its_experiments_are_labelled_and_deleted(
    tmp_path: Path,
) -> None:
    data = tmp_path / "server-data"
    with serving(data, tmp_path / "serve.log", {"UMEVO_WORKERS": "1"}) as url:
        token = (data / "api-token").read_text().strip()
        remote = {"UMEVO_SERVER": url, "UMEVO_API_TOKEN": token}
        submitted = umevo("sweep", _file(tmp_path), tmp_path=tmp_path, **remote)
        assert submitted.returncode == 0, submitted.stderr
        sweep_id = submitted.stdout.strip()
        assert sweep_id.startswith("swp-")
        assert f"submitted 4 experiments as sweep {sweep_id}" in submitted.stderr
        # The same file submitted again is the same sweep, not four more experiments.
        resubmitted = umevo("sweep", _file(tmp_path), tmp_path=tmp_path, **remote)
        assert resubmitted.returncode == 0, resubmitted.stderr
        assert resubmitted.stdout.strip() == sweep_id
        assert httpx.get(f"{url}/experiments").json()["total"] == 4
        sweep = httpx.get(f"{url}/sweeps/{sweep_id}").json()
        experiment_id = sweep["members"][0]["experiment"]["id"]

        tagged = umevo("tag", experiment_id, "baseline", "elitism:0", tmp_path=tmp_path, **remote)
        assert tagged.returncode == 0, tagged.stderr
        assert f"{experiment_id}: baseline, elitism:0; not archived; no note" in tagged.stdout
        noted = umevo("note", experiment_id, "the first", tmp_path=tmp_path, **remote)
        assert "note: 'the first'" in noted.stdout
        archived = umevo("archive", experiment_id, tmp_path=tmp_path, **remote)
        assert f"{experiment_id}: baseline, elitism:0; archived;" in archived.stdout
        assert experiment_id not in httpx.get(f"{url}/experiments").text
        bad = umevo("tag", experiment_id, "no spaces", tmp_path=tmp_path, **remote)
        assert bad.returncode == 2
        assert "'no spaces' is not a tag" in bad.stderr

        httpx.post(
            f"{url}/experiments/{experiment_id}/cancel",
            headers={"Authorization": f"Bearer {token}"},
        )
        kept = umevo("delete", experiment_id, tmp_path=tmp_path, stdin="n\n", **remote)
        assert kept.returncode == 1
        assert f"Delete experiment {experiment_id} ('grid elitism=0 seed 1', " in kept.stderr
        assert "was not deleted" in kept.stderr
        assert httpx.get(f"{url}/experiments/{experiment_id}").status_code == 200
        gone = umevo("delete", experiment_id, tmp_path=tmp_path, stdin="y\n", **remote)
        assert gone.returncode == 0, gone.stderr
        assert f"deleted experiment {experiment_id}" in gone.stdout
        assert httpx.get(f"{url}/experiments/{experiment_id}").status_code == 404
        again = umevo("delete", experiment_id, "--yes", tmp_path=tmp_path, **remote)
        assert again.returncode == 2
        assert "umevo status lists the experiments" in again.stderr


def _interrupt(tmp_path: Path, text: str) -> subprocess.CompletedProcess[str]:
    """`umevo sweep FILE --yes` stopped by a terminal's Ctrl-C once a generation is stored."""
    variables = {k: v for k, v in os.environ.items() if not k.startswith("UMEVO_")}
    variables |= {"UMEVO_DATA_DIR": str(tmp_path / "data"), "UMEVO_WORKERS": "1"}
    args = [sys.executable, "-m", "server.cli.main", "sweep", _file(tmp_path, text), "--yes"]
    process = subprocess.Popen(
        args,
        cwd=REPO,
        env=variables,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        database = tmp_path / "data" / "umevo.sqlite"
        while process.poll() is None:  # until the first experiment has stored a generation
            if database.exists():
                storage = SqlStorage.from_url(sqlite_url_for(tmp_path / "data"))
                try:
                    if any(e.current_generation for e in storage.list_experiments().items):
                        break
                except SchemaNotReady:  # the command is still migrating the new database
                    pass
                finally:
                    storage.close()
        os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches the group
        out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    return subprocess.CompletedProcess(args, process.returncode, out, err)


def test_ctrl_c_pauses_the_sweeps_unfinished_experiments_and_says_how_to_go_on(
    tmp_path: Path,
) -> None:
    stopped = _interrupt(tmp_path, SWEEP.replace("generations: 3", "generations: 5000"))
    err = stopped.stderr
    assert stopped.returncode == 130, err
    assert "Traceback" not in err
    [line] = [line for line in err.splitlines() if line.startswith("umevo: ")]
    assert line.startswith("umevo: interrupted; sweep swp-")
    assert "has 0 of 4 experiments completed and 4 paused" in line
    assert f"run the same command again (umevo sweep {tmp_path / 'sweep.yaml'}:" in line
    assert "umevo resume ID" in line
    storage = SqlStorage.from_url(sqlite_url_for(tmp_path / "data"))
    try:
        assert {e.status.value for e in storage.list_experiments().items} == {"paused"}
    finally:
        storage.close()


def test_the_same_sweep_file_run_again_goes_on_where_it_was_interrupted_to_the_same_results(
    tmp_path: Path,
) -> None:
    text = SWEEP.replace("generations: 3", "generations: 150")
    interrupted = tmp_path / "interrupted"
    interrupted.mkdir()
    stopped = _interrupt(interrupted, text)
    assert stopped.returncode == 130, stopped.stderr
    [sweep_id] = {w for w in stopped.stderr.split() if w.startswith("swp-")}

    again = umevo("sweep", _file(interrupted, text), "--json", tmp_path=interrupted)
    assert again.returncode == 0, again.stderr
    assert f"going on with sweep {sweep_id}, stored from this file before: 0 of 4 " in again.stderr
    assert "4 paused resumed where they stopped" in again.stderr
    went_on = json.loads(again.stdout)
    assert went_on["sweep_id"] == sweep_id
    assert {row["status"] for row in went_on["experiments"]} == {"completed"}

    # Once more: nothing is run again, the stored sweep is the answer.
    third = umevo("sweep", _file(interrupted, text), "--json", tmp_path=interrupted)
    assert third.returncode == 0, third.stderr
    assert "4 of 4 experiments completed (kept as they are), 0 paused resumed" in third.stderr
    assert json.loads(third.stdout)["experiments"] == went_on["experiments"]

    # The same results as the sweep run once without a stop, in another data directory.
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    whole = umevo("sweep", _file(fresh, text), "--json", tmp_path=fresh)
    assert whole.returncode == 0, whole.stderr
    assert "going on" not in whole.stderr
    assert json.loads(whole.stdout)["experiments"] == went_on["experiments"]
