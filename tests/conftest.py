"""Every test that reaches PostgreSQL or Redis carries the marker of that service, whether its
module says so or not, so that ``pytest -m "redis or postgres"`` selects all of them (README,
Running the tests): a test is marked by the service fixtures it uses."""

from __future__ import annotations

import pytest

#: Fixtures that reach the service, directly or through the fixtures they use.
SERVICE_FIXTURES = {
    "postgres": {"postgres_admin", "empty_database_url_postgres"},
    "redis": {"redis_sandbox", "module_redis_sandbox", "redis_url", "cluster"},
}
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


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        for marker in service_markers(item) - {m.name for m in item.iter_markers()}:
            item.add_marker(marker)
