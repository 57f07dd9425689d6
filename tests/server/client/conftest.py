"""The API fixtures (a fresh app per test, a seeded generation) for the client's tests, and
`api`: a Client over the test app with the token."""

import pytest
from fastapi.testclient import TestClient

from server.client import Client
from tests.server.api.conftest import AUTH, client, make_client, seeded  # noqa: F401


@pytest.fixture
def api(client: TestClient) -> Client:  # noqa: F811
    client.headers.update(AUTH)
    return Client(client)
