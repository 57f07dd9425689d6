"""Retrying a whole transaction when the database connection fails transiently.

The wrapped function must open and commit its own transaction, so that a retry re-runs all of
it on a fresh connection; because every storage write is idempotent, re-running a transaction
whose COMMIT did reach the server (but whose reply was lost) is harmless.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable
from typing import ParamSpec, TypeVar, overload

from sqlalchemy.exc import DBAPIError, OperationalError

P = ParamSpec("P")
R = TypeVar("R")

logger = logging.getLogger(__name__)

DEFAULT_ATTEMPTS = 4
DEFAULT_BASE_DELAY_S = 0.05
DEFAULT_MAX_DELAY_S = 1.0


def is_transient(exc: BaseException) -> bool:
    """True for a dropped/invalidated connection or an operational error (lock, failover)."""
    if isinstance(exc, DBAPIError) and exc.connection_invalidated:
        return True
    return isinstance(exc, OperationalError)


@overload
def retrying(fn: Callable[P, R], /) -> Callable[P, R]: ...


@overload
def retrying(
    *,
    attempts: int = DEFAULT_ATTEMPTS,
    base_delay_s: float = DEFAULT_BASE_DELAY_S,
    max_delay_s: float = DEFAULT_MAX_DELAY_S,
    sleep: Callable[[float], None] | None = None,
) -> Callable[[Callable[P, R]], Callable[P, R]]: ...


def retrying(
    fn: Callable[P, R] | None = None,
    /,
    *,
    attempts: int = DEFAULT_ATTEMPTS,
    base_delay_s: float = DEFAULT_BASE_DELAY_S,
    max_delay_s: float = DEFAULT_MAX_DELAY_S,
    sleep: Callable[[float], None] | None = None,
) -> Callable[P, R] | Callable[[Callable[P, R]], Callable[P, R]]:
    """Call the function up to ``attempts`` times while it raises a transient database error.

    The delay doubles from ``base_delay_s`` up to ``max_delay_s``; the last error is re-raised.
    Use as ``@retrying`` or ``@retrying(attempts=..., sleep=...)``.
    """
    if attempts < 1:
        raise ValueError(f"attempts={attempts} must be at least 1")

    def decorate(func: Callable[P, R]) -> Callable[P, R]:
        name = getattr(func, "__qualname__", repr(func))

        @functools.wraps(func)
        def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
            for attempt in range(1, attempts + 1):
                try:
                    return func(*args, **kwargs)
                except DBAPIError as exc:
                    if attempt == attempts or not is_transient(exc):
                        raise
                    delay_s = min(max_delay_s, base_delay_s * 2 ** (attempt - 1))
                    logger.warning(
                        "%s: transient database error (attempt %d of %d), retrying in %.2f s: %s",
                        name,
                        attempt,
                        attempts,
                        delay_s,
                        exc.orig if exc.orig is not None else exc,
                    )
                    (sleep or time.sleep)(delay_s)
            raise AssertionError("unreachable")  # pragma: no cover

        return wrapper

    return decorate(fn) if fn is not None else decorate
