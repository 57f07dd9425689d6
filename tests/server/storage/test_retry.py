"""The transaction retry helper, without a database."""

from __future__ import annotations

import pytest
from sqlalchemy.exc import DBAPIError, IntegrityError, OperationalError

from server.storage.retry import is_transient, retrying


def invalidated() -> DBAPIError:
    return DBAPIError("SELECT 1", {}, Exception("connection reset"), connection_invalidated=True)


class Flaky:
    """Raises the given errors on successive calls, then returns "ok"."""

    def __init__(self, *errors: Exception) -> None:
        self.errors = list(errors)
        self.calls = 0

    def __call__(self) -> str:
        self.calls += 1
        if self.errors:
            raise self.errors.pop(0)
        return "ok"


def test_retry_helper_retries_on_an_invalidated_connection() -> None:
    delays: list[float] = []
    flaky = Flaky(invalidated())

    assert retrying(sleep=delays.append)(flaky)() == "ok"
    assert flaky.calls == 2
    assert delays == [0.05]


def test_retry_helper_backs_off_and_gives_up_after_the_bounded_attempts() -> None:
    delays: list[float] = []
    flaky = Flaky(
        *(OperationalError("UPDATE", {}, Exception("database is locked")) for _ in range(5))
    )

    with pytest.raises(OperationalError, match="database is locked"):
        retrying(attempts=3, base_delay_s=0.1, sleep=delays.append)(flaky)()
    assert flaky.calls == 3
    assert delays == [0.1, 0.2]


def test_retry_helper_does_not_retry_errors_that_are_not_transient() -> None:
    delays: list[float] = []
    flaky = Flaky(IntegrityError("INSERT", {}, Exception("duplicate key")))

    with pytest.raises(IntegrityError):
        retrying(sleep=delays.append)(flaky)()
    assert (flaky.calls, delays) == (1, [])
    assert not is_transient(ValueError("not a database error"))


def test_retry_helper_works_as_a_bare_decorator(monkeypatch: pytest.MonkeyPatch) -> None:
    delays: list[float] = []
    monkeypatch.setattr("server.storage.retry.time.sleep", delays.append)
    flaky = Flaky(invalidated(), invalidated())

    @retrying
    def call() -> str:
        return flaky()

    assert call() == "ok"
    assert call.__name__ == "call"
    assert delays == [0.05, 0.1]
