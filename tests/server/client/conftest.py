"""The API fixtures (a fresh app per test, a seeded generation) for the client's tests."""

from tests.server.api.conftest import client, make_client, seeded  # noqa: F401
