"""Fuzz every route from the app's own OpenAPI schema with schemathesis: whatever arrives, the
server answers without a 5xx (bad input is a 4xx, never a crash)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from server.app import create_app
from server.settings import Settings

TOKEN = "fuzz-token"
_DATA_DIR = Path(tempfile.mkdtemp(prefix="umevo-fuzz-"))
APP = create_app(settings=Settings(data_dir=_DATA_DIR, api_token=TOKEN, workers=1))
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def running_app():
    """Run the app's lifespan (storage, migrations) for the whole module."""
    with TestClient(APP) as client:
        # Something to find: an experiment, so that id-taking routes also hit real rows.
        client.post(
            "/experiments",
            json={
                "name": "fuzz",
                "ga": {"population_size": 4, "generations": 2},
                "evaluation": {"steps": 20, "copies": 1},
            },
            headers={"Authorization": f"Bearer {TOKEN}"},
        )
        yield client


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_route_answers_with_a_server_error(case):
    case.call_and_validate(
        headers={"Authorization": f"Bearer {TOKEN}"}, checks=[not_a_server_error]
    )
