"""End to end through HTTP: submit a spec to the real app with its embedded coordinator, wait
for it to finish, and check that what the API serves is the reference run, bit for bit."""

from __future__ import annotations

import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.coordinator.background import BackgroundCoordinator
from server.settings import Settings
from tests.e2e.support import SPEC, reference_run
from tests.e2e.test_determinism import _start_worker, _stop_workers

TOKEN = "e2e-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _wait_done(client: TestClient, experiment_id: str, timeout_s: float = 180.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body = client.get(f"/experiments/{experiment_id}").json()
        if body["status"] in ("completed", "failed", "cancelled"):
            return body
        time.sleep(0.1)
    pytest.fail(f"experiment {experiment_id} did not finish in {timeout_s} s")


def _served_run(client: TestClient, experiment_id: str) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for g in range(SPEC["ga"]["generations"]):
        page = client.get(
            f"/experiments/{experiment_id}/generations/{g}/individuals?limit=200"
        ).json()
        items = sorted(page["items"], key=lambda i: i["index"])
        out.append(
            (
                np.array([i["chromosome"] for i in items], dtype=np.float64),
                np.array([i["fitness"] for i in items], dtype=np.float64),
            )
        )
    return out


def _check_against_reference(client: TestClient, experiment_id: str) -> None:
    served = _served_run(client, experiment_id)
    for g, ((chromosomes, fitness), (ref_chromosomes, ref_fitness)) in enumerate(
        zip(served, reference_run(), strict=True)
    ):
        assert chromosomes.tobytes() == ref_chromosomes.tobytes(), f"generation {g}"
        assert fitness.tobytes() == ref_fitness.tobytes(), f"generation {g}"
    history = client.get(f"/experiments/{experiment_id}/generations").json()
    assert (
        len(history["items"] if isinstance(history, dict) else history) == SPEC["ga"]["generations"]
    )
    best = client.get(f"/experiments/{experiment_id}/best").json()
    assert best["fitness"] == max(float(f.max()) for _, f in served)
    replay = client.get(
        f"/experiments/{experiment_id}/replay",
        params={"generation": best["generation"], "individual": best["index"]},
    ).json()
    assert replay["reproduces_stored_fitness"] is True


def test_http_submission_with_embedded_coordinator_gives_the_reference_run(tmp_path: Path):
    settings = Settings(data_dir=tmp_path, api_token=TOKEN, workers=2, batch_size=3)
    app = create_app(settings=settings, coordinator_factory=BackgroundCoordinator)
    with TestClient(app) as client:
        created = client.post("/experiments", json=SPEC, headers=AUTH)
        assert created.status_code == 201, created.text
        final = _wait_done(client, created.json()["id"])
        assert final["status"] == "completed"
        _check_against_reference(client, final["id"])


@pytest.mark.redis
@pytest.mark.postgres
def test_http_with_postgres_redis_and_two_workers_gives_the_reference_run(
    tmp_path: Path, postgres_admin, redis_url, request
):
    database_url = request.getfixturevalue("empty_database_url_postgres")
    queue = f"umevo-http-{uuid.uuid4().hex[:8]}"
    logs = [tmp_path / f"worker-{k}.log" for k in range(2)]
    procs = [_start_worker(redis_url, queue, f"{queue}-w{k}", logs[k]) for k in range(2)]
    settings = Settings(
        data_dir=tmp_path,
        api_token=TOKEN,
        database_url=database_url,
        redis_url=redis_url,
        queue=queue,
        batch_size=3,
    )
    from server.storage import migrate

    migrate.upgrade(database_url)  # the operator's `umevo db upgrade`
    try:
        app = create_app(settings=settings, coordinator_factory=BackgroundCoordinator)
        with TestClient(app) as client:
            created = client.post("/experiments", json=SPEC, headers=AUTH)
            assert created.status_code == 201, created.text
            final = _wait_done(client, created.json()["id"])
            assert final["status"] == "completed"
            _check_against_reference(client, final["id"])
    finally:
        _stop_workers(procs, logs)
