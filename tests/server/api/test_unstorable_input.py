"""No input gets a 500 on either backend: ids, names and numbers that PostgreSQL (or Python)
cannot take are refused at the boundary with a 404 or a 422 that says what was wrong.

Each case failed before the boundary checks: a NUL in a path or a spec's name was a 500 on
Postgres, an integer of more than 4,300 digits a 500 on ``/experiments/validate``.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import quote

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server.app import create_app
from server.settings import Settings
from server.storage.migrate import upgrade
from tests.server.storage.conftest import (  # noqa: F401
    fresh_postgres_database,
    postgres_admin,
)

TOKEN = "t0k"
AUTH = {"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"}
SMALL = {"ga": {"population_size": 4, "generations": 2}, "evaluation": {"steps": 10, "copies": 1}}


@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def api(request: pytest.FixtureRequest) -> Iterator[TestClient]:
    """An app on SQLite or on a fresh, migrated Postgres database, for the whole module."""
    values: dict[str, Any] = {
        "data_dir": Path(tempfile.mkdtemp(prefix="umevo-text-")),
        "api_token": TOKEN,
        "workers": 1,
    }
    if request.param == "sqlite":
        database: Any = contextlib.nullcontext(None)
    else:
        database = fresh_postgres_database(request.getfixturevalue("postgres_admin"))
    with database as database_url:
        if database_url is not None:
            upgrade(database_url)
            values["database_url"] = database_url
        app = create_app(settings=Settings(**values), coordinator_factory=None)
        with TestClient(app, raise_server_exceptions=False) as client:
            yield client


def post_spec(api: TestClient, spec: dict[str, Any], route: str = "/experiments") -> Any:
    return api.post(route, content=json.dumps(spec), headers=AUTH)


@pytest.mark.parametrize(
    "path",
    [
        "/experiments/ab%00c",
        "/experiments/ab%00c/generations",
        "/experiments/%00/best",
        "/experiments/x%01y/replay",
    ],
)
def test_a_nul_or_control_character_in_an_id_is_a_404(api: TestClient, path: str) -> None:
    response = api.get(path)
    assert response.status_code == 404, response.text
    assert "control character U+00" in response.json()["detail"][0]["message"]


def test_a_nul_in_a_query_parameter_is_a_422_naming_it(api: TestClient) -> None:
    response = api.get("/experiments?status=%00")
    assert response.status_code == 422
    assert response.json()["detail"][0]["field"] == "status"


@pytest.mark.parametrize("route", ["/experiments", "/experiments/validate"])
@pytest.mark.parametrize("name", ["a\x00b", "tab\there", "line\nbreak"])
def test_a_control_character_in_a_spec_name_is_a_422_on_submit_and_validate(
    api: TestClient, route: str, name: str
) -> None:
    before = api.get("/experiments").json()["total"]
    response = post_spec(api, {"name": name, **SMALL}, route)
    assert response.status_code == 422, response.text
    item = response.json()["detail"][0]
    assert item["field"] == "name"
    assert "control character" in item["message"]
    assert api.get("/experiments").json()["total"] == before  # nothing was stored


def test_a_nul_in_a_yaml_spec_name_is_a_422(api: TestClient) -> None:
    response = api.post("/experiments/validate", content=b'name: "a\\0b"\n')
    assert response.status_code == 422, response.text
    assert response.json()["detail"][0]["field"] == "name"


@pytest.mark.parametrize("route", ["/experiments", "/experiments/validate"])
def test_an_integer_beyond_pythons_digit_limit_is_a_422_naming_the_field(
    api: TestClient, route: str
) -> None:
    body = '{"ga": {"population_size": ' + "9" * 5000 + "}}"
    response = api.post(route, content=body, headers=AUTH)
    assert response.status_code == 422, response.text
    item = response.json()["detail"][0]
    assert "5000 digits" in item["message"]
    if route == "/experiments":
        assert item["field"] == "ga.population_size"


def test_an_integer_beyond_the_digit_limit_in_a_yaml_spec_names_its_line(api: TestClient) -> None:
    text = "name: big\nseed: " + "9" * 5000 + "\n"
    response = api.post("/experiments/validate", content=text.encode())
    assert response.status_code == 422, response.text
    assert "line 2" in response.json()["detail"][0]["message"]


# -- properties: whatever the id, name or number, never a 5xx ----------------------------------

_PROPERTY = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


# A "/" (even quoted) or a dot segment is a path separator to the server, not part of an id.
_IDS = st.text(min_size=1, max_size=40).filter(lambda s: "/" not in s and s not in {".", ".."})


@_PROPERTY
@given(ident=_IDS)
def test_any_id_is_answered_without_a_server_error(api: TestClient, ident: str) -> None:
    response = api.get(f"/experiments/{quote(ident, safe='')}")
    assert response.status_code in {404, 422}, (ident, response.text)


@_PROPERTY
@given(name=st.text(max_size=130))
def test_any_name_is_stored_exactly_or_refused_with_a_422(api: TestClient, name: str) -> None:
    response = post_spec(api, {"name": name, **SMALL})
    assert response.status_code in {201, 422}, (name, response.text)
    if response.status_code == 201:
        stored = api.get(f"/experiments/{response.json()['id']}").json()
        assert stored["name"] == name


@_PROPERTY
@given(
    field=st.sampled_from(["seed", "ga.population_size", "ga.generations", "evaluation.steps"]),
    number=st.one_of(
        st.integers(), st.integers(min_value=-(10**40), max_value=10**40), st.floats()
    ),
)
def test_any_number_in_a_field_is_accepted_or_a_422_never_a_500(
    api: TestClient, field: str, number: float
) -> None:
    spec: dict[str, Any] = json.loads(json.dumps(SMALL))
    *parents, leaf = field.split(".")
    target = spec
    for parent in parents:
        target = target.setdefault(parent, {})
    target[leaf] = number
    body = json.dumps(spec)  # NaN and Infinity go out as their non-JSON literals
    for route in ("/experiments/validate", "/experiments"):
        response = api.post(route, content=body, headers=AUTH)
        assert response.status_code in {200, 201, 422}, (field, number, response.text)
