"""Health, workers, OpenAPI, CORS, the coordinator hook and the 500 handler."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from rq import Worker

from server.app import create_app
from server.settings import Settings
from server.storage import SqlStorage, migrate, sqlite_url_for
from server.storage.records import VERIFICATION_FAILED
from tests.server.api.conftest import AUTH, TOKEN, storage_of, submit
from tests.worker.support import RedisSandbox, redis_sandbox  # noqa: F401

UNREACHABLE_REDIS = "redis://127.0.0.1:1/0"


def test_health_ok(client: TestClient) -> None:
    response = client.get("/health")
    assert response.status_code == 200
    assert response.json() == {
        "status": "ok",
        "database": {"ok": True, "error": None},
        "redis": None,
    }


def test_health_503_names_unreachable_redis(make_client: Callable[..., TestClient]) -> None:
    client = make_client(redis_url=UNREACHABLE_REDIS)
    response = client.get("/health")
    assert response.status_code == 503
    body = response.json()
    assert body["status"] == "unavailable"
    assert body["database"]["ok"] is True
    assert body["redis"]["ok"] is False and "unreachable" in body["redis"]["error"]


def test_workers_local_pool(client: TestClient) -> None:
    assert client.get("/workers").json() == {
        "kind": "local",
        "processes": 2,
        "queue": None,
        "workers": [],
        "quarantined": [],
    }


def test_workers_503_without_redis(make_client: Callable[..., TestClient]) -> None:
    response = make_client(redis_url=UNREACHABLE_REDIS).get("/workers")
    assert response.status_code == 503
    assert "UMEVO_REDIS_URL" in response.json()["detail"][0]["fix"]


def test_quarantined_workers_are_listed_in_workers_with_their_reason(client: TestClient) -> None:
    experiment_id = submit(client)
    storage = storage_of(client)
    storage.start_generation(experiment_id, 0, seed=1, chromosomes=[[0.0]] * 2, batch_size=1)
    reason = f"{VERIFICATION_FAILED}: individual 0: the result claims fitness=75.0"
    storage.quarantine_worker(experiment_id, "mallory:1", 0, 0, reason)

    body = client.get("/workers").json()
    assert [
        (q["worker"], q["experiment_id"], q["generation"], q["batch"]) for q in body["quarantined"]
    ] == [("mallory:1", experiment_id, 0, 0)]
    assert body["quarantined"][0]["reason"] == reason


def test_a_live_rq_worker_whose_results_are_refused_is_flagged_with_the_reason(
    make_client: Callable[..., TestClient],
    redis_sandbox: RedisSandbox,  # noqa: F811
) -> None:
    # A result names its worker hostname:pid; an RQ worker registers both.
    worker = Worker(
        [redis_sandbox.queue],
        connection=redis_sandbox.connection,
        name=redis_sandbox.worker_name("liar"),
    )
    worker.register_birth()
    try:
        client = make_client(redis_url=redis_sandbox.url)
        experiment_id = submit(client)
        reason = f"{VERIFICATION_FAILED}: individual 4: the result claims fitness=75.0"
        claimed = f"{worker.hostname}:{worker.pid}"
        storage_of(client).quarantine_worker(experiment_id, claimed, 3, 1, reason)
        body = client.get("/workers").json()
    finally:
        worker.register_death()
    assert body["kind"] == "rq"
    (listed,) = [w for w in body["workers"] if w["name"] == worker.name]
    assert listed["quarantined"] is True
    assert listed["quarantine_reason"] == f"{experiment_id} generation 3: {reason}"
    assert [q["worker"] for q in body["quarantined"]] == [claimed]


def test_openapi_lists_every_route_with_documented_responses(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    paths = schema["paths"]
    expected = {
        ("post", "/experiments"),
        ("get", "/experiments"),
        ("get", "/experiments/{experiment_id}"),
        ("post", "/experiments/{experiment_id}/cancel"),
        ("post", "/experiments/{experiment_id}/pause"),
        ("post", "/experiments/{experiment_id}/resume"),
        ("post", "/experiments/{experiment_id}/extend"),
        ("get", "/experiments/{experiment_id}/generations"),
        ("get", "/experiments/{experiment_id}/generations/{generation}/individuals"),
        ("get", "/experiments/{experiment_id}/best"),
        ("get", "/experiments/{experiment_id}/replay"),
        ("get", "/experiments/{experiment_id}/replay/arena.png"),
        ("get", "/experiments/{experiment_id}/arena"),
        ("post", "/experiments/validate"),
        ("patch", "/experiments/{experiment_id}"),
        ("delete", "/experiments/{experiment_id}"),
        ("post", "/sweeps"),
        ("post", "/sweeps/validate"),
        ("get", "/sweeps"),
        ("get", "/sweeps/{sweep_id}"),
        ("get", "/health"),
        ("get", "/workers"),
        ("get", "/metrics"),
    }
    listed = {(method, path) for path, item in paths.items() for method in item}
    assert listed == expected
    for method, path in expected:
        status = (
            "201" if (method, path) in {("post", "/experiments"), ("post", "/sweeps")} else "200"
        )
        assert paths[path][method]["responses"][status]["content"], (method, path)
    body = paths["/experiments"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    assert body["$ref"].endswith("/ExperimentSpec")
    assert "ErrorResponse" in schema["components"]["schemas"]
    assert (
        "image/png"
        in paths["/experiments/{experiment_id}/replay/arena.png"]["get"]["responses"]["200"][
            "content"
        ]
    )
    assert schema["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"


def test_cors_only_when_origins_are_set(
    make_client: Callable[..., TestClient], tmp_path: Path
) -> None:
    origin = {"Origin": "https://lab.example"}
    plain = make_client()
    assert "access-control-allow-origin" not in plain.get("/health", headers=origin).headers
    with TestClient(
        create_app(
            Settings(data_dir=tmp_path / "c", api_token=TOKEN, cors_origins=["https://lab.example"])
        )
    ) as client:
        response = client.get("/health", headers=origin)
        assert response.headers["access-control-allow-origin"] == "https://lab.example"


def test_coordinator_is_started_and_stopped(tmp_path: Path) -> None:
    calls: list[Any] = []

    class Coordinator:
        def stop(self) -> None:
            calls.append("stop")

    def factory(storage: Any, settings: Settings) -> Coordinator:
        calls.append(("start", type(storage).__name__, settings.data_dir))
        return Coordinator()

    settings = Settings(data_dir=tmp_path, api_token=TOKEN)
    with TestClient(create_app(settings, coordinator_factory=factory)) as client:
        assert calls == [("start", "SqlStorage", tmp_path)]
        assert client.get("/health").status_code == 200
    assert calls[-1] == "stop"


def test_given_storage_is_used(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path)
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    storage.create_experiment({"name": "outside"}, seed=1, name="outside")
    settings = Settings(data_dir=tmp_path / "unused", api_token=TOKEN)
    with TestClient(create_app(settings, storage=storage)) as client:
        assert client.get("/experiments").json()["items"][0]["name"] == "outside"
    assert storage.list_experiments().total == 1  # still open: the app did not own it


def test_unexpected_error_is_500_without_internals(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path)
    migrate.upgrade(url)

    class Broken(SqlStorage):
        def list_experiments(self, **kwargs: Any) -> Any:
            raise RuntimeError("secret connection string postgres://u:pw@db")

    settings = Settings(data_dir=tmp_path, api_token=TOKEN)
    app = create_app(settings, storage=Broken.from_url(url))
    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/experiments", headers=AUTH)
    assert response.status_code == 500
    assert response.json()["code"] == "internal_error"
    assert "secret" not in response.text and "pw" not in response.text
