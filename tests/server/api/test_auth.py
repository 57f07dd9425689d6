"""Bearer-token checks on writes (and on reads with auth_reads); the generated token file."""

from __future__ import annotations

import stat
from collections.abc import Callable
from pathlib import Path

from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings
from tests.server.api.conftest import AUTH, submit, tiny_spec


def test_write_without_token_is_401_with_bearer_challenge(client: TestClient) -> None:
    response = client.post("/experiments", json=tiny_spec())
    assert response.status_code == 401
    assert response.headers["www-authenticate"] == "Bearer"
    assert "Authorization: Bearer" in response.json()["detail"][0]["fix"]
    assert client.get("/experiments").json()["total"] == 0


def test_write_with_wrong_token_is_401(client: TestClient) -> None:
    for header in ["Bearer wrong", "Basic dDBrOg==", "Bearer t0k0"]:
        response = client.post("/experiments", json=tiny_spec(), headers={"Authorization": header})
        assert response.status_code == 401, header
        assert response.headers["www-authenticate"] == "Bearer"
    experiment_id = submit(client)
    response = client.post(
        f"/experiments/{experiment_id}/cancel", headers={"Authorization": "Bearer nope"}
    )
    assert response.status_code == 401
    assert client.get(f"/experiments/{experiment_id}").json()["status"] == "queued"


def test_reads_are_open_by_default(client: TestClient) -> None:
    experiment_id = submit(client)
    for path in ["/experiments", f"/experiments/{experiment_id}", "/metrics", "/workers"]:
        assert client.get(path).status_code == 200, path


def test_auth_reads_closes_reads_but_not_health(make_client: Callable[..., TestClient]) -> None:
    client = make_client(auth_reads=True)
    experiment_id = submit(client)
    for path in [
        "/experiments",
        f"/experiments/{experiment_id}",
        "/metrics",
        "/workers",
        f"/experiments/{experiment_id}/generations",
    ]:
        response = client.get(path)
        assert response.status_code == 401, path
        assert response.headers["www-authenticate"] == "Bearer"
        assert client.get(path, headers=AUTH).status_code == 200, path
    assert client.get("/health").status_code == 200


def test_token_is_generated_once_into_data_dir(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path / "data", api_token=None)
    with TestClient(create_app(settings=settings)) as client:
        token_file = tmp_path / "data" / "api-token"
        token = token_file.read_text().strip()
        assert len(token) >= 32
        assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
        assert submit(client, headers={"Authorization": f"Bearer {token}"})
        assert client.post("/experiments", json=tiny_spec()).status_code == 401
    with TestClient(create_app(settings=settings)) as client:  # a restart keeps the token
        assert token_file.read_text().strip() == token
        assert submit(client, headers={"Authorization": f"Bearer {token}"})


def test_stranger_gets_401_before_any_validation(client: TestClient) -> None:
    body = '{"evaluation": {"dt_s": NaN}, "status": "running"}'
    response = client.post(
        "/experiments", content=body, headers={"Content-Type": "application/json"}
    )
    assert response.status_code == 401
