"""Ctrl-C in `umevo run` as a terminal sends it (SIGINT to the run's whole process group),
then `umevo run SPEC --resume`: every process of the run ends, the experiment is paused, one
line says what is stored and how to go on, and going on gives the uninterrupted run bit for
bit. Each command is the real one, a subprocess, as a person runs it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from server.storage import ExperimentStatus, SqlStorage, sqlite_url_for
from tests.e2e.support import SPEC as E2E_SPEC
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.serving import REPO

SPEC = {
    "name": "interrupt-me",
    "seed": 5,
    "evaluation": {"copies": 2, "steps": 2000},
    "ga": {"population_size": 20, "generations": 60},
}
SPEC_YAML = (
    "name: interrupt-me\nseed: 5\nevaluation: {copies: 2, steps: 2000}\n"
    "ga: {population_size: 20, generations: 60}\n"
)
START_TIMEOUT_S = 600.0  # a loaded machine's pool imports for minutes before its first batch


def umevo(args: list[str], data_dir: Path, **kwargs: object) -> subprocess.Popen[str]:
    env = dict(os.environ) | {"UMEVO_DATA_DIR": str(data_dir), "PYTHONPATH": str(REPO)}
    for name in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL"):
        env.pop(name, None)
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=REPO,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        **kwargs,  # type: ignore[call-overload]
    )


def group_members(pgid: int) -> set[int]:
    """The live processes of process group ``pgid`` (from /proc; zombies count as gone)."""
    members = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "
        if int(fields[2]) == pgid and fields[0] != "Z":
            members.add(int(entry.name))
    return members


def stored_generations(data_dir: Path) -> int:
    database = data_dir / "umevo.sqlite"
    if not database.exists():
        return 0
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    try:
        page = storage.list_experiments()
        return page.items[0].current_generation if page.items else 0
    except Exception:  # the schema is still being created
        return 0
    finally:
        storage.close()


@dataclass
class Interrupted:
    data_dir: Path
    spec_path: Path
    returncode: int
    stdout: str
    stderr: str
    members_before: set[int]
    survivors: set[int]
    status: ExperimentStatus
    current_generation: int


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> Interrupted:
    """`umevo run` with two local processes, in its own process group as a terminal's
    foreground job is, SIGINTed as a group once a generation is stored."""
    root = tmp_path_factory.mktemp("interrupt")
    spec_path = root / "interrupt-me.yaml"
    spec_path.write_text(SPEC_YAML)
    data_dir = root / "data"
    run = umevo(
        ["run", str(spec_path), "--workers", "2", "--out", str(root / "out")],
        data_dir,
        start_new_session=True,
    )
    deadline = time.monotonic() + START_TIMEOUT_S
    while stored_generations(data_dir) < 1:
        assert run.poll() is None, f"umevo run ended early: {run.communicate()}"
        assert time.monotonic() < deadline, "no generation was stored in time"
        time.sleep(0.05)
    members_before = group_members(run.pid)
    os.killpg(run.pid, signal.SIGINT)
    stdout, stderr = run.communicate(timeout=120)
    deadline = time.monotonic() + 30
    while group_members(run.pid) and time.monotonic() < deadline:
        time.sleep(0.1)  # the forkserver notices its parent is gone within moments
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    record = storage.list_experiments().items[0]
    storage.close()
    return Interrupted(
        data_dir=data_dir,
        spec_path=spec_path,
        returncode=run.returncode,
        stdout=stdout,
        stderr=stderr,
        members_before=members_before,
        survivors=group_members(run.pid),
        status=record.status,
        current_generation=record.current_generation,
    )


def test_ctrl_c_to_the_process_group_ends_every_process_and_says_how_to_go_on(
    interrupted: Interrupted,
) -> None:
    assert len(interrupted.members_before) >= 3, "the run had no pool processes to end"
    assert interrupted.survivors == set(), "processes of the run outlived it"
    assert interrupted.returncode == 130
    assert "Traceback" not in interrupted.stderr + interrupted.stdout
    assert "KeyboardInterrupt" not in interrupted.stderr + interrupted.stdout
    k = interrupted.current_generation
    assert 1 <= k < 60, "the run ended before the interrupt"
    stored = "generation 0" if k == 1 else f"generations 0..{k - 1}"
    assert interrupted.stderr.strip().splitlines() == [
        f"umevo: interrupted; experiment {_id(interrupted)} is paused with {stored} stored "
        f"({k}/60); go on with: umevo run {interrupted.spec_path} --resume"
    ], interrupted.stderr
    assert interrupted.status == ExperimentStatus.PAUSED


def test_resume_goes_on_to_the_uninterrupted_run_bit_for_bit(interrupted: Interrupted) -> None:
    resumed = umevo(
        ["run", str(interrupted.spec_path), "--resume", "--workers", "1", "--json"],
        interrupted.data_dir,
    )
    stdout, stderr = resumed.communicate(timeout=START_TIMEOUT_S)
    assert resumed.returncode == 0, stderr
    experiment_id = _id(interrupted)
    assert json.loads(stdout)["experiment_id"] == experiment_id
    assert (
        f"resuming experiment {experiment_id} (running) at generation "
        f"{interrupted.current_generation} of 60"
    ) in stderr
    storage = SqlStorage.from_url(sqlite_url_for(interrupted.data_dir))
    try:
        assert storage.list_experiments().total == 1, "--resume started a new experiment"
        assert storage.get_experiment(experiment_id).status == ExperimentStatus.COMPLETED
        assert_same_run(stored_run(storage, experiment_id), reference_run(SPEC))
    finally:
        storage.close()


def _id(interrupted: Interrupted) -> str:
    storage = SqlStorage.from_url(sqlite_url_for(interrupted.data_dir))
    try:
        return storage.list_experiments().items[0].id
    finally:
        storage.close()


TINY_YAML = (
    "name: e2e\nseed: 3\nga: {population_size: 8, generations: 4}\n"
    "evaluation: {copies: 2, steps: 120, battery_life_s: 1.5}\n"
)


def test_resume_with_more_generations_extends_a_finished_run_to_the_longer_run_bit_for_bit(
    tmp_path: Path,
) -> None:
    spec_path = tmp_path / "e2e.yaml"
    spec_path.write_text(TINY_YAML)
    data_dir = tmp_path / "data"
    first = umevo(["run", str(spec_path), "--workers", "1", "--json"], data_dir)
    _, stderr = first.communicate(timeout=START_TIMEOUT_S)
    assert first.returncode == 0, stderr
    again = umevo(
        ["run", str(spec_path), "--resume", "--generations", "7", "--workers", "1", "--json"],
        data_dir,
    )
    stdout, stderr = again.communicate(timeout=START_TIMEOUT_S)
    assert again.returncode == 0, stderr
    experiment_id = json.loads(stdout)["experiment_id"]
    assert f"resuming experiment {experiment_id} (running) at generation 4 of 7" in stderr
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    try:
        record = storage.get_experiment(experiment_id)
        assert (record.status, record.spec["ga"]["generations"]) == (
            ExperimentStatus.COMPLETED,
            7,
        )
        want = {**E2E_SPEC, "ga": {**E2E_SPEC["ga"], "generations": 7}}
        assert_same_run(stored_run(storage, experiment_id), reference_run(want))
    finally:
        storage.close()


def test_resume_refuses_a_spec_that_differs_from_the_stored_one_naming_the_fields(
    tmp_path: Path,
) -> None:
    data_dir = tmp_path / "data"
    spec_path = tmp_path / "e2e.yaml"
    spec_path.write_text(TINY_YAML)
    first = umevo(["run", str(spec_path), "--workers", "1", "--json"], data_dir)
    _, stderr = first.communicate(timeout=START_TIMEOUT_S)
    assert first.returncode == 0, stderr
    spec_path.write_text(TINY_YAML.replace("seed: 3", "seed: 4").replace("steps: 120", "steps: 99"))
    again = umevo(["run", str(spec_path), "--resume", "--generations", "7"], data_dir)
    _, stderr = again.communicate(timeout=START_TIMEOUT_S)
    assert again.returncode == 2
    line = stderr.strip().splitlines()[-1]
    assert line.startswith(f"umevo: {spec_path} is not the spec of the stored experiment exp-")
    assert "evaluation.steps (stored 120, SPEC 99); seed (stored 3, SPEC 4)" in line
    assert "Traceback" not in stderr
    missing = umevo(["run", str(spec_path), "--resume"], tmp_path / "elsewhere")
    _, stderr = missing.communicate(timeout=START_TIMEOUT_S)
    assert missing.returncode == 2
    assert "no experiment named 'e2e' is stored in this data directory" in stderr
