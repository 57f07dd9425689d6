"""Every test that reaches PostgreSQL or Redis carries the marker of that service, whether its
module says so or not, so that ``pytest -m "redis or postgres"`` selects all of them (README,
Running the tests): a test is marked by the service fixtures it uses.

The suite runs on pytest-xdist workers (``make test``: ``-n auto --dist loadgroup``). The tests
that empty (FLUSHDB) a Redis database of their own share one ``xdist_group``, given by their
fixtures too, so that they run one after another on one worker and never empty a database
under another test (``tests/services.py`` names the databases). One group for all of them:
xdist would make a test in two groups a third group, run beside both."""

from __future__ import annotations

import pytest

#: Under pytest-xdist, numba's cache is filled once before the workers' first tests.
pytest_plugins = ("tests.warm_kernels",)

#: Fixtures that reach the service, directly or through the fixtures they use.
SERVICE_FIXTURES = {
    "postgres": {"postgres_admin", "empty_database_url_postgres"},
    "redis": {"redis_sandbox", "module_redis_sandbox", "redis_url", "cluster"},
}
#: Fixtures whose tests empty (FLUSHDB) a Redis database of their own (FAULT_REDIS_URL:
#: tests/reliability/conftest.py; ATTACK_REDIS_URL: test_identity_attack.py).
FLUSHING_FIXTURES = {"cluster", "attack_redis"}
#: The xdist group of every test that uses one of them.
FLUSHING_GROUP = "redis-flushdb"
#: Parameters whose value names the backend a test runs on.
BACKEND_PARAMS = ("backend",)


def service_markers(item: pytest.Item) -> set[str]:
    """The services ``item`` reaches: by its fixtures and by its backend parameter."""
    fixtures = set(getattr(item, "fixturenames", ()))
    found = {marker for marker, names in SERVICE_FIXTURES.items() if fixtures & names}
    callspec = getattr(item, "callspec", None)
    if callspec is not None:
        found |= {
            str(callspec.params[name])
            for name in BACKEND_PARAMS
            if callspec.params.get(name) == "postgres"
        }
    return found


def empties_redis(item: pytest.Item) -> bool:
    """Whether ``item`` empties a Redis database of its own, by the fixtures it uses."""
    return bool(FLUSHING_FIXTURES & set(getattr(item, "fixturenames", ())))


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        for marker in service_markers(item) - {m.name for m in item.iter_markers()}:
            item.add_marker(marker)
        if empties_redis(item):
            item.add_marker(pytest.mark.xdist_group(name=FLUSHING_GROUP))
