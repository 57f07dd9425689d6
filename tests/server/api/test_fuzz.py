"""Fuzz every route from the app's own OpenAPI schema with schemathesis and **every** check:
no 5xx, and the schema tells the truth (status codes, content types, auth, Allow headers,
what is accepted and what is refused), with reads open and with reads behind the token.

One thing JSON Schema cannot state is configured rather than checked: a spec can match the
schema and still break a rule across fields (more copies than the arena's robot starts, a
genome above its limit) or a server limit; both routes that take a spec document that 422.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi import FastAPI
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.config import SchemathesisConfig

from server.app import create_app
from server.settings import Settings

TOKEN = "fuzz-token"
# A schema-valid spec may still be refused as documented: above a server limit (422), costly
# and unconfirmed (428: Confirm-Compute), or above its token's quota (429).
_SPEC_ACCEPTANCE = '["2xx", "401", "403", "404", "409", "422", "428", "429"]'
_CONFIG = SchemathesisConfig.from_str(
    "".join(
        f"""
[[operations]]
include-path = "{path}"
include-method = "POST"
checks.positive_data_acceptance.expected-statuses = {_SPEC_ACCEPTANCE}
"""
        for path in ("/experiments", "/experiments/validate")
    )
)


def _app(auth_reads: bool) -> FastAPI:
    data_dir = Path(tempfile.mkdtemp(prefix="umevo-fuzz-"))
    return create_app(
        settings=Settings(data_dir=data_dir, api_token=TOKEN, workers=1, auth_reads=auth_reads)
    )


OPEN_READS = _app(auth_reads=False)
CLOSED_READS = _app(auth_reads=True)
open_schema = schemathesis.openapi.from_asgi("/openapi.json", OPEN_READS, config=_CONFIG)
closed_schema = schemathesis.openapi.from_asgi("/openapi.json", CLOSED_READS, config=_CONFIG)


@pytest.fixture(scope="module", autouse=True)
def running_apps() -> Iterator[None]:
    """Run both apps' lifespans (storage, migrations), each with an experiment to find."""
    with TestClient(OPEN_READS) as open_client, TestClient(CLOSED_READS) as closed_client:
        for client in (open_client, closed_client):
            client.post(
                "/experiments",
                json={
                    "name": "fuzz",
                    "ga": {"population_size": 4, "generations": 2},
                    "evaluation": {"steps": 20, "copies": 1},
                },
                headers={"Authorization": f"Bearer {TOKEN}"},
            )
        yield


@open_schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_every_check_passes_with_open_reads(case):
    case.call_and_validate(headers={"Authorization": f"Bearer {TOKEN}"})


@closed_schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_every_check_passes_with_reads_behind_the_token(case):
    case.call_and_validate(headers={"Authorization": f"Bearer {TOKEN}"})
