"""Every collected test runs, under pytest-xdist too (a plugin of `tests/conftest.py`).

- Two tests with one node id are a usage error at collection: xdist hands tests out by node
  id, so all but the first of them would never run, and nothing would say so. (pytest 9.2
  gave schemathesis's 23 operations of each fuzz test one id; pyproject.toml pins below it.)
- Under xdist, the session fails when a collected test was never reported: a run of the
  suite that silently ran fewer tests than it collected must not pass (on the controller
  only, and not with -x, which stops early on purpose).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

import pytest


def duplicate_node_ids(node_ids: Iterable[str]) -> dict[str, int]:
    """The node ids that more than one test has, with how many have each."""
    return {node_id: n for node_id, n in Counter(node_ids).items() if n > 1}


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    duplicates = duplicate_node_ids(item.nodeid for item in items)
    if duplicates:
        shown = ", ".join(f"{node_id} ({n} tests)" for node_id, n in list(duplicates.items())[:5])
        raise pytest.UsageError(
            f"{len(duplicates)} node ids are shared by several tests, e.g. {shown}: under "
            "pytest-xdist only one test of each would run. Give each test its own id (for "
            "a plugin's tests, a pytest version that keeps their names in their ids)."
        )


_collected: set[str] = set()
_reported: set[str] = set()


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_node_collection_finished(node: object, ids: list[str]) -> None:
    _collected.update(ids)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call" or not report.passed:
        _reported.add(report.nodeid)


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    config = session.config
    if config.pluginmanager.get_plugin("dsession") is None or config.option.maxfail:
        return
    missing = sorted(_collected - _reported)
    if not missing or session.shouldstop:
        return
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(
            f"{len(missing)} of {len(_collected)} collected tests were never run by the "
            f"xdist workers, e.g. {missing[:10]}; the session fails. Run them with -n 0.",
            red=True,
        )
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
