"""The attack of the third red team, with real processes: `umevo serve` dispatching to RQ on
Redis, an honest `umevo worker` and a forging one (`tests.reliability.forger`), each with a
worker identity the operator issued (`umevo worker-token create`). The forger is honest on
its first batch, then raises values 3 % below the experiment's best or lowers them 20 %, from
generation 2 also claims a new best (always re-evaluated: it is caught before the run ends,
whatever the draws), and after its quarantine tries other names. The run must end
bit-identical to the honest reference, and every stored fitness must replay."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from redis import Redis

from server.storage import ExperimentStatus, SqlStorage, migrate
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED
from server.storage.trust_records import UNAUTHENTICATED
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.services import ATTACK_REDIS_URL, ATTACK_REDIS_URL_ENV, redis_connection
from tests.serving import REPO, free_port, start_serve, stop, wait_until_serving

pytestmark = pytest.mark.redis

# ATTACK_REDIS_URL is a Redis database of its own: the server pops the shared results list
# of its database.
ATTACK_SPEC: dict[str, Any] = {
    "name": "attack",
    "seed": 11,
    "ga": {"population_size": 8, "generations": 6},
    "evaluation": {"copies": 2, "steps": 600, "battery_life_s": 1e6},
}


def _umevo(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=REPO,
        env=os.environ | env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _issue(database_url: str, name: str) -> str:
    """The operator's step: a token for a new identity, as `umevo worker-token create` prints."""
    done = _umevo({"UMEVO_DATABASE_URL": database_url}, "worker-token", "create", name)
    assert done.returncode == 0, done.stderr
    found = re.search(r"UMEVO_WORKER_TOKEN=(\S+) umevo worker", done.stdout)
    assert found is not None, done.stdout
    return found.group(1)


def _spawn(args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    variables = os.environ | env
    variables.pop("UMEVO_DATABASE_URL", None)  # workers need only Redis
    with log.open("wb") as out:
        return subprocess.Popen(
            [sys.executable, *args],
            cwd=REPO,
            env=variables,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


@pytest.fixture
def attack_redis() -> Iterator[Redis]:
    connection = redis_connection(ATTACK_REDIS_URL, ATTACK_REDIS_URL_ENV, socket_timeout=5)
    connection.flushdb()
    yield connection
    connection.flushdb()


# Holding results for the boundary (write-behind) must not let a forger's values past its
# rollback: the attack is run both ways.
@pytest.mark.parametrize("write_behind_s", [0.0, 0.5])
def test_a_forger_with_its_own_identity_cannot_change_the_run_or_take_another_name(
    attack_redis: Redis, tmp_path: Path, write_behind_s: float
) -> None:
    url = f"sqlite:///{tmp_path / 'attack.sqlite'}"
    migrate.upgrade(url)
    honest_token, mallory_token = _issue(url, "honest"), _issue(url, "mallory")
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(ATTACK_SPEC, ATTACK_SPEC["seed"], ATTACK_SPEC["name"])
    queue = f"umevo-attack-{uuid.uuid4().hex[:8]}"
    port = free_port()
    server_url = f"http://127.0.0.1:{port}"
    worker_env = {"UMEVO_REDIS_URL": ATTACK_REDIS_URL, "UMEVO_QUEUE": queue}
    serve_log, forger_log, honest_log = (
        tmp_path / f"{n}.log" for n in ("serve", "forger", "honest")
    )
    serve = start_serve(
        tmp_path / "data",
        port,
        serve_log,
        worker_env
        | {
            "UMEVO_DATABASE_URL": url,
            "UMEVO_BATCH_SIZE": "2",
            "UMEVO_TASK_TIMEOUT_S": "2",
            # One batch of probation: the forger's lies after it are checked only by draws,
            # bests and elites, so some may be stored before it is caught (then rolled back).
            "UMEVO_VERIFY_PROBATION_BATCHES": "1",
            "UMEVO_WRITE_BEHIND_S": str(write_behind_s),
        },
    )
    processes: list[subprocess.Popen[bytes]] = []
    try:
        wait_until_serving(server_url, serve, serve_log)
        processes.append(
            _spawn(
                ["-m", "tests.reliability.forger", server_url, experiment.id, "mallory"],
                worker_env | {"UMEVO_WORKER_TOKEN": mallory_token},
                forger_log,
            )
        )
        time.sleep(1.0)  # the forger first, so that it takes a share of the early batches
        processes.append(
            _spawn(
                ["-m", "server.cli.main", "worker", "--name", f"{queue}-honest"],
                worker_env | {"UMEVO_WORKER_TOKEN": honest_token},
                honest_log,
            )
        )
        deadline = time.monotonic() + 150
        while storage.get_experiment(experiment.id).status != ExperimentStatus.COMPLETED:
            logs = {p: p.read_text()[-2000:] for p in (serve_log, forger_log, honest_log)}
            assert time.monotonic() < deadline, f"the run did not complete: {logs}"
            assert storage.get_experiment(experiment.id).status != ExperimentStatus.FAILED, logs
            time.sleep(0.2)
        shown = httpx.get(f"{server_url}/experiments/{experiment.id}").json()
        workers = httpx.get(f"{server_url}/workers").json()
        replays = [
            httpx.get(
                f"{server_url}/experiments/{experiment.id}/replay",
                params={"generation": g, "individual": i, "stride": 600},
                timeout=60,
            ).json()
            for g in range(ATTACK_SPEC["ga"]["generations"])
            for i in (0, 7)
        ]
    finally:
        for process in processes:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
        stop(serve)

    forged = forger_log.read_text()
    assert "forged batch" in forged, forged[-2000:]  # the attack really ran
    reference = reference_run(ATTACK_SPEC)
    assert_same_run(stored_run(storage, experiment.id), reference)
    assert shown["best_fitness"] == max(float(f.max()) for _, f in reference)
    assert all(r["reproduces_stored_fitness"] is True for r in replays), replays
    # Caught under its own identity, and nothing it sent afterwards was taken.
    (mallory,) = [i for i in storage.worker_identities() if i.name == "mallory"]
    assert mallory.state == "quarantined"
    assert mallory.quarantine_reason is not None
    assert VERIFICATION_FAILED in mallory.quarantine_reason
    assert any(q["worker"] == "mallory" for q in workers["quarantined"])
    reasons = [r.reason for r in storage.rejected_results(experiment.id, limit=1000)]
    assert any(r.startswith(VERIFICATION_FAILED) for r in reasons) or shown["rollbacks"]
    if "disguise" in forged:  # its later results, under other names, were refused
        assert any(r.startswith((UNAUTHENTICATED, QUARANTINED_WORKER)) for r in reasons)
    stored_by = {
        i.worker for g in range(len(reference)) for i in storage.get_individuals(experiment.id, g)
    }
    assert stored_by <= {"honest", "mallory"}  # no other name was ever believed
    # Whatever of mallory's was stored unverified went with a rollback naming it.
    assert all(r["identity"] == "mallory" for r in shown["rollbacks"])
    rollbacks = [(r["from_generation"], r["reached_generation"]) for r in shown["rollbacks"]]
    print(
        f"\nforger: {forged.count('forged batch')} forged batches, "
        f"{forged.count('disguise')} disguises; rollbacks (from, reached): {rollbacks}; "
        f"refused results: {len(reasons)}"
    )
    storage.close()
