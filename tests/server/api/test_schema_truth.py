"""The OpenAPI schema says what the server does (each found by schemathesis --checks all)."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient

from tests.server.api.conftest import AUTH


def _operation(client: TestClient, path: str, method: str) -> dict:
    operation: dict = client.get("/openapi.json").json()["paths"][path][method]
    return operation


def test_open_reads_declare_no_auth_and_writes_do(client: TestClient) -> None:
    assert "security" not in _operation(client, "/experiments", "get")
    assert "security" not in _operation(client, "/experiments/validate", "post")
    assert "security" not in _operation(client, "/workers", "get")
    assert "401" not in _operation(client, "/experiments", "get")["responses"]
    assert _operation(client, "/experiments", "post")["security"] == [{"HTTPBearer": []}]
    assert _operation(client, "/experiments/{experiment_id}/pause", "post")["security"]


def test_reads_behind_the_token_declare_the_same_scheme_as_writes(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client(auth_reads=True)
    assert _operation(client, "/experiments", "get")["security"] == [{"HTTPBearer": []}]
    schemes = client.get("/openapi.json").json()["components"]["securitySchemes"]
    assert list(schemes) == ["HTTPBearer"]
    assert client.get("/experiments").status_code == 401


def test_the_png_routes_errors_are_declared_as_json(client: TestClient) -> None:
    responses = _operation(client, "/experiments/{experiment_id}/replay/arena.png", "get")[
        "responses"
    ]
    assert list(responses["200"]["content"]) == ["image/png"]
    assert list(responses["404"]["content"]) == ["application/json"]
    response = client.get("/experiments/nope/replay/arena.png")
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/json"


def test_bodies_that_cannot_be_parsed_are_a_declared_400(client: TestClient) -> None:
    assert "400" in _operation(client, "/experiments", "post")["responses"]
    response = client.post(
        "/experiments",
        content=b"name=x",
        headers={**AUTH, "Content-Type": "application/x-www-form-urlencoded"},
    )
    assert response.status_code in {400, 422}


def test_a_wrong_method_lists_every_method_of_the_path_in_allow(client: TestClient) -> None:
    response = client.options("/experiments")
    assert response.status_code == 405
    assert set(response.headers["allow"].split(", ")) >= {"GET", "POST"}
    assert "use GET" in response.json()["detail"][0]["fix"]


def test_an_unknown_query_parameter_is_a_422_with_the_closest_known_one(
    client: TestClient,
) -> None:
    response = client.get("/experiments?stauts=running")
    assert response.status_code == 422
    item = response.json()["detail"][0]
    assert item["field"] == "stauts"
    assert "did you mean 'status'?" in item["message"]
    assert client.get("/experiments?status=running&limit=5").status_code == 200


def test_a_wrong_method_on_a_path_outside_the_schema_still_lists_allow(
    client: TestClient,
) -> None:
    # The dashboard, the docs pages and /openapi.json are not in the schema; their 405s
    # answered an empty Allow and "use ;" (RFC 9110 requires the methods the path serves).
    for path in ("/dashboard/app.js", "/docs", "/openapi.json", "/"):
        response = client.post(path, headers=AUTH, follow_redirects=False)
        assert response.status_code == 405, path
        assert "GET" in response.headers["allow"].split(", "), path
        assert response.json()["detail"][0]["fix"].startswith("use GET"), path
