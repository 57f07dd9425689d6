"""How a coordinator loop waits after a failing step: exponentially longer (`BASE_S`, doubling,
at most `CAP_S`), with one log line per wait and none of a traceback for an error that is the
operator's to fix (Redis unreachable), so a lost Redis is a line every few seconds, not a
traceback four times a second. A step that succeeds again resets it (and says so)."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass

from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import TimeoutError as RedisTimeoutError

log = logging.getLogger("umevo.coordinator")

BASE_S = 0.5
CAP_S = 30.0
REDIS_ERRORS = (RedisConnectionError, RedisTimeoutError)


def shown_url(url: str) -> str:
    """``url`` with its password replaced by ``***``, for logs."""
    return re.sub(r"(//[^/@:]*:)[^/@]*@", r"\1***@", url)


def redis_problem(url: str | None, exc: Exception) -> str:
    """What is wrong with Redis and the fix, in one line without the wait."""
    where = f"Redis at {shown_url(url)} (UMEVO_REDIS_URL)" if url else "Redis"
    return (
        f"cannot reach {where}: {_one_line(exc).rstrip('.')}; nothing is dispatched until it "
        "answers. Fix: start redis-server there, or correct UMEVO_REDIS_URL (unset, the server "
        "evaluates in local processes)"
    )


@dataclass
class Backoff:
    """The wait after each consecutive failure of a loop's step, and its log lines."""

    redis_url: str | None = None
    failures: int = 0

    def failed(self, exc: Exception) -> float:
        """Log this failure in one line (a traceback only for the first of an unexpected kind)
        and return how long to wait before the next step."""
        wait_s = min(CAP_S, BASE_S * 2**self.failures)
        self.failures += 1
        if isinstance(exc, REDIS_ERRORS):
            log.error(
                "%s; retrying in %.1f s (failure %d)",
                redis_problem(self.redis_url, exc),
                wait_s,
                self.failures,
            )
        else:
            log.error(
                "coordinator step failed (%s: %s); retrying in %.1f s (failure %d)",
                type(exc).__name__,
                _one_line(exc),
                wait_s,
                self.failures,
                exc_info=exc if self.failures == 1 else None,
            )
        return wait_s

    def succeeded(self) -> None:
        if self.failures:
            log.warning("coordinator steps work again after %d failure(s)", self.failures)
        self.failures = 0


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
