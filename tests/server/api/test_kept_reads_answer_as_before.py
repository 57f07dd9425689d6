"""Keeping the dashboard's reads (server/api/read_cache.py) changes no answer: errors are never
kept and are the same responses as an uncached route's, auth and query validation come first,
a kept body is the bytes FastAPI would send, and the schema documents the same models."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter

from core.spec import ExperimentSpec
from server.api.schemas import BestOut, ExperimentDetail, ExperimentPageOut, GenerationPage
from server.api.services import experiments as experiments_service
from server.api.services import results as results_service
from server.storage import SqlStorage
from tests.server.api.conftest import (
    AUTH,
    Seeded,
    hold_read_cache_clock,
    seed_generation,
    storage_of,
    submit,
    tiny_spec,
)

UNKNOWN = "exp-0123456789ab"
KEPT_ROUTES = ["/experiments/{id}", "/experiments/{id}/generations", "/experiments/{id}/best"]


@pytest.mark.parametrize("route", KEPT_ROUTES)
def test_an_unknown_experiments_404_is_not_kept(
    client: TestClient, other_process: SqlStorage, route: str
) -> None:
    hold_read_cache_clock(client)  # time stands still: only a kept 404 could come back
    url = route.format(id=UNKNOWN)
    assert client.get(url).status_code == 404
    assert client.get(url).status_code == 404
    other_process.create_experiment(tiny_spec(), seed=1, name="late", experiment_id=UNKNOWN)
    expected = 404 if route.endswith("/best") else 200  # (no best before a generation)
    assert client.get(url).status_code == expected


def test_no_best_yet_is_not_kept_once_another_process_stores_a_generation(
    client: TestClient, other_process: SqlStorage
) -> None:
    hold_read_cache_clock(client)
    spec = tiny_spec()
    experiment_id = submit(client, spec)
    assert client.get(f"/experiments/{experiment_id}/best").status_code == 404
    seed_generation(other_process, experiment_id, ExperimentSpec.model_validate(spec))
    assert client.get(f"/experiments/{experiment_id}/best").status_code == 200


@pytest.mark.parametrize("route", KEPT_ROUTES)
def test_a_kept_routes_404_is_the_same_response_as_an_uncached_routes(
    client: TestClient, route: str
) -> None:
    uncached = client.get(f"/experiments/{UNKNOWN}/arena")  # a plain route, never kept
    for _ in range(2):
        response = client.get(route.format(id=UNKNOWN))
        assert response.status_code == uncached.status_code == 404
        assert response.headers == uncached.headers
        assert response.content == uncached.content


@pytest.mark.parametrize(
    ("url", "field"),
    [
        ("/experiments?limit=0", "limit"),
        ("/experiments?offset=-1", "offset"),
        ("/experiments?status=bogus", "status"),
        ("/experiments?limti=3", "limti"),
        (f"/experiments/{'x' * 65}", "experiment_id"),
        (f"/experiments/{UNKNOWN}/generations?limit=20001", "limit"),
        (f"/experiments/{UNKNOWN}/generations?offset=x", "offset"),
        (f"/experiments/{UNKNOWN}/best?generation=1", "generation"),
        ("/workers?x=1", "x"),
    ],
)
def test_invalid_query_parameters_of_kept_routes_are_still_a_422_naming_the_field(
    client: TestClient, url: str, field: str
) -> None:
    response = client.get(url)
    assert response.status_code == 422
    body = response.json()
    assert body["code"] == "invalid_request"
    assert [item["field"] for item in body["detail"]] == [field]


def test_a_kept_answer_is_still_refused_without_a_valid_token(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client(auth_reads=True)
    hold_read_cache_clock(client)
    experiment_id = submit(client)
    urls = ["/experiments", f"/experiments/{experiment_id}", "/workers"]
    kept = {url: client.get(url, headers=AUTH).content for url in urls}
    for url in urls:
        for headers in [{}, {"Authorization": "Bearer wrong"}]:
            response = client.get(url, headers=headers)
            assert response.status_code == 401, (url, headers)
            assert response.headers["www-authenticate"] == "Bearer"
            assert response.json()["code"] == "unauthorized"
        assert client.get(url, headers=AUTH).content == kept[url]


def test_kept_bodies_are_the_bytes_fastapi_sends_for_the_response_model(
    client: TestClient, seeded: Seeded
) -> None:
    storage, experiment_id = storage_of(client), seeded.experiment_id
    expected = {
        "/experiments?limit=20": TypeAdapter(ExperimentPageOut).dump_json(
            experiments_service.page(storage, None, 20, 0)
        ),
        f"/experiments/{experiment_id}": TypeAdapter(ExperimentDetail).dump_json(
            experiments_service.get(storage, experiment_id)
        ),
        f"/experiments/{experiment_id}/generations": TypeAdapter(GenerationPage).dump_json(
            results_service.generations(storage, experiment_id, 1000, 0)
        ),
        f"/experiments/{experiment_id}/best": TypeAdapter(BestOut).dump_json(
            results_service.best(storage, experiment_id)
        ),
    }
    for url, body in expected.items():
        for _ in range(2):  # built, then kept
            response = client.get(url)
            assert response.status_code == 200
            assert response.headers["content-type"] == "application/json"
            assert response.headers["content-length"] == str(len(body))
            assert response.content == body, url


@pytest.mark.parametrize(
    ("path", "model"),
    [
        ("/experiments", "ExperimentPageOut"),
        ("/experiments/{experiment_id}", "ExperimentDetail"),
        ("/experiments/{experiment_id}/generations", "GenerationPage"),
        ("/experiments/{experiment_id}/best", "BestOut"),
        ("/workers", "WorkersOut"),
    ],
)
def test_the_schema_still_documents_each_kept_routes_models(
    client: TestClient, path: str, model: str
) -> None:
    responses = client.get("/openapi.json").json()["paths"][path]["get"]["responses"]
    ok = responses.pop("200")["content"]["application/json"]["schema"]
    assert ok == {"$ref": f"#/components/schemas/{model}"}
    assert responses, "the error responses are declared"
    for status, declared in responses.items():
        schema = declared["content"]["application/json"]["schema"]
        assert schema["$ref"].rsplit("/", 1)[1] in {"ErrorResponse", "HTTPValidationError"}, status
