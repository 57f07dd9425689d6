"""Under pytest-xdist, fail the session when a collected test was never reported: a run of
the suite that silently ran fewer tests than it collected must not pass (a plugin of
`tests/conftest.py`; on the controller only, and not with -x, which stops early on purpose)."""

from __future__ import annotations

import pytest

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
