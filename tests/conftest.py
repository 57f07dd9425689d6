"""Every test that reaches PostgreSQL or Redis carries the marker of that service, whether its
module says so or not, so that ``pytest -m "redis or postgres"`` selects all of them (README,
Running the tests): a test is marked by the service fixtures it uses.

The suite runs on pytest-xdist workers (``make test``: ``-n auto --dist loadgroup
--no-loadscope-reorder``), and each test carries one ``xdist_group``, the unit xdist hands to a
worker:

- the tests that empty (FLUSHDB) a Redis database of their own share one group, by their
  fixtures, so that they run one after another and never empty a database under another test
  (``tests/services.py`` names the databases);
- the tests of the session-scoped tiny study share one, so that it is run once, not per worker;
- every other test is in its module's group, so that a module-scoped fixture (a server, a
  study) is set up once, as in one process.

One group per test: xdist makes a test of two groups a third group, run beside both. Under
xdist the modules with ``slow`` tests are handed out first, so no worker ends on one alone."""

from __future__ import annotations

import pytest

#: Under pytest-xdist: numba's cache filled once before the first tests; no test left unrun.
pytest_plugins = ("tests.warm_kernels", "tests.xdist_count")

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
#: Session-scoped fixtures too costly to set up on every worker, each with its group.
SESSION_GROUPS = {"tiny_study": "tiny-study"}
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


def xdist_group(item: pytest.Item) -> str:
    """The one xdist group of ``item``: by the fixtures it uses, else its module."""
    fixtures = set(getattr(item, "fixturenames", ()))
    if FLUSHING_FIXTURES & fixtures:
        return FLUSHING_GROUP
    for fixture, group in SESSION_GROUPS.items():
        if fixture in fixtures:
            return group
    return item.nodeid.split("::", 1)[0]


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        for marker in service_markers(item) - {m.name for m in item.iter_markers()}:
            item.add_marker(marker)
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(name=xdist_group(item)))
    if hasattr(config, "workerinput"):  # an xdist worker: the controller hands groups out
        slow = {xdist_group(item) for item in items if item.get_closest_marker("slow")}
        items.sort(key=lambda item: xdist_group(item) not in slow)  # in this order (stable)
