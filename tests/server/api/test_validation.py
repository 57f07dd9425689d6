"""Refused specs: 422 naming the field, the value, the bound and the fix; nothing stored."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.server.api.conftest import AUTH, tiny_spec

JSON = {**AUTH, "Content-Type": "application/json"}


def assert_nothing_stored(client: TestClient) -> None:
    assert client.get("/experiments").json()["total"] == 0


def refused(client: TestClient, response: Any, field: str, *words: str) -> dict[str, Any]:
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["code"] == "invalid_request"
    items = {item["field"]: item for item in body["detail"]}
    assert field in items, items
    item = items[field]
    for word in words:
        assert word in item["message"], (word, item)
    assert item["fix"], item
    assert_nothing_stored(client)
    return item


@pytest.mark.parametrize(
    ("spec", "field", "words"),
    [
        (tiny_spec(ga={"generations": 10**9}), "ga.generations", ("1000000000", "20000")),
        (tiny_spec(ga={"population_size": 10**7}), "ga.population_size", ("10000000", "10000")),
        (
            tiny_spec(organiser={"behaviours": ["B1.1", "B9.9"]}),
            "organiser.behaviours",
            ("B9.9", "B1.1"),
        ),
        (
            tiny_spec(organiser={"behaviours": ["B2.1", "B3.1"]}),
            "organiser.behaviours",
            ("no task behaviour", "add B1.1"),
        ),
        (tiny_spec(evaluation={"dt_s": -0.02}), "evaluation.dt_s", ("-0.02", "0.001")),
        (tiny_spec(evaluation={"steps": "many"}), "evaluation.steps", ('"many"', "whole number")),
        (tiny_spec(evaluation={"steps": 2.5}), "evaluation.steps", ("2.5", "whole number")),
        (tiny_spec(ga=[1, 2]), "ga", ("JSON object",)),
        (tiny_spec(status="running"), "status", ("running", "not a spec field")),
        (tiny_spec(evaluation={"copies": 9}), "evaluation.copies", ("9", "robot start")),
        (tiny_spec(ga={"population_size": 4, "elitism": 4}), "ga.elitism", ("4", "at most 3")),
        (tiny_spec(search={"algorithm": "cma"}), "search.algorithm", ("cma", "cma-es")),
        (
            tiny_spec(search={"algorithm": "cma-es", "cma": {"sigma0": 50}}),
            "search.cma.sigma0",
            ("50", "10"),
        ),
        (
            tiny_spec(
                search={"algorithm": "cma-es", "cma": {"covariance": "full"}},
                organiser={"degree": 3},
            ),
            "search.cma.covariance",
            ("1374", "500", "separable"),
        ),
        (
            tiny_spec(search={"algorithm": "cma-es"}, ga={"initial_chromosomes": [[0.0] * 282]}),
            "ga.initial_chromosomes",
            ("cma-es", "remove"),
        ),
    ],
)
def test_bad_spec_is_refused_naming_field_value_and_bound(
    client: TestClient, spec: dict[str, Any], field: str, words: tuple[str, ...]
) -> None:
    refused(client, client.post("/experiments", json=spec, headers=AUTH), field, *words)


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_json_literal_is_refused(client: TestClient, literal: str) -> None:
    body = '{"name": "x", "evaluation": {"battery_life_s": LITERAL}}'.replace("LITERAL", literal)
    response = client.post("/experiments", content=body, headers=JSON)
    item = refused(client, response, "evaluation.battery_life_s", literal, "finite")
    assert item["value"] == literal


def test_every_problem_is_reported_at_once(client: TestClient) -> None:
    spec = tiny_spec(evaluation={"dt_s": -1, "steps": 0}, colour="red")
    response = client.post("/experiments", json=spec, headers=AUTH)
    fields = {item["field"] for item in response.json()["detail"]}
    assert fields == {"evaluation.dt_s", "evaluation.steps", "colour"}


def test_invalid_json_is_refused(client: TestClient) -> None:
    response = client.post("/experiments", content='{"name": ', headers=JSON)
    assert response.status_code == 422
    assert "not valid JSON" in response.json()["detail"][0]["message"]
    assert_nothing_stored(client)


@pytest.mark.parametrize(
    ("overrides", "spec", "field", "env"),
    [
        (
            {"max_generations": 100},
            tiny_spec(ga={"generations": 1000}),
            "ga.generations",
            "UMEVO_MAX_GENERATIONS",
        ),
        ({"max_population": 3}, tiny_spec(), "ga.population_size", "UMEVO_MAX_POPULATION"),
        ({"max_copies": 1}, tiny_spec(), "evaluation.copies", "UMEVO_MAX_COPIES"),
        ({"max_steps": 10}, tiny_spec(), "evaluation.steps", "UMEVO_MAX_STEPS"),
        ({"max_robot_steps": 1999}, tiny_spec(), "robot_steps", "UMEVO_MAX_ROBOT_STEPS"),
    ],
)
def test_server_limits_name_the_setting_to_raise(
    make_client: Callable[..., TestClient],
    overrides: dict[str, int],
    spec: dict[str, Any],
    field: str,
    env: str,
) -> None:
    client = make_client(**overrides)
    item = refused(
        client,
        client.post("/experiments", json=spec, headers=AUTH),
        field,
        env,
        "exceeds the limit",
    )
    assert isinstance(item["value"], int)


def test_generations_message_matches_the_style_guide(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client(max_generations=20_000 - 1)
    response = client.post("/experiments", json=tiny_spec(ga={"generations": 20_000}), headers=AUTH)
    assert response.json()["detail"][0]["message"] == (
        "ga.generations=20000 exceeds the limit 19999; lower it or raise "
        "UMEVO_MAX_GENERATIONS on the server"
    )


def test_oversized_body_is_413(make_client: Callable[..., TestClient]) -> None:
    client = make_client(max_body_bytes=2_000)
    spec = tiny_spec(name="x" * 3_000)
    response = client.post("/experiments", json=spec, headers=AUTH)
    assert response.status_code == 413
    body = response.json()
    assert body["code"] == "payload_too_large"
    assert "2000" in body["detail"][0]["message"]
    assert "UMEVO_MAX_BODY_BYTES" in body["detail"][0]["fix"]
    assert_nothing_stored(client)


def test_oversized_body_without_content_length_is_413(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client(max_body_bytes=2_000)

    def chunks() -> Any:  # a generator body is sent chunked, with no Content-Length
        yield b'{"name": "'
        for _ in range(10):
            yield b"x" * 500
        yield b'"}'

    response = client.post("/experiments", content=chunks(), headers=JSON)
    assert response.status_code == 413
    assert "more than 2000 bytes" in response.json()["detail"][0]["message"]
    assert_nothing_stored(client)


def test_body_under_the_limit_passes(make_client: Callable[..., TestClient]) -> None:
    client = make_client(max_body_bytes=2_000)
    response = client.post("/experiments", json=tiny_spec(name="x" * 100), headers=AUTH)
    assert response.status_code == 201


def test_validate_reports_the_estimated_compute(make_client: Callable[..., TestClient]) -> None:
    client = make_client(robot_steps_per_core_s=2.0e6)
    text = "ga: {population_size: 100, generations: 500}\nevaluation: {copies: 5, steps: 2000}\n"
    response = client.post("/experiments/validate", content=text)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["robot_steps"] == 100 * 500 * 5 * 2000
    assert body["robot_steps_per_core_s"] == 2.0e6
    assert body["cpu_core_hours"] == pytest.approx(100 * 500 * 5 * 2000 / 2.0e6 / 3600)


def test_a_misspelt_field_is_answered_with_the_closest_name(client: TestClient) -> None:
    response = client.post("/experiments", json=tiny_spec(ga={"generatons": 5}), headers=JSON)
    item = refused(client, response, "ga.generatons", "did you mean `generations`?")
    assert item["fix"] == "rename ga.generatons to ga.generations"
