"""Answers of the dashboard's reads, kept until the data under them may have changed.

A polling dashboard (or benchmarks/api_latency.py's 50 clients) asks the same few reads many
times between two writes; building one answer costs a few queries, a pydantic model and its
JSON (a thread-pool hop and milliseconds of CPU), handing back a kept one a small fraction of
that. A kept answer is served while both hold:

- the storage's :meth:`~server.storage.base.Storage.write_epoch` is still the value read
  before the answer was built. Every write through this process's storage moves it (the
  embedded coordinator's results and generations, the API's own submissions and status
  changes), so a read that follows a write here always sees it;
- its build began less than :data:`TTL_S` ago: the bound on how late a write by another
  process (a separate ``umevo coordinator``, a second server on the same database) shows.

Concurrent misses of one key share one build (run in the thread pool, as a plain ``def``
route would be), unless it began :data:`TTL_S` or more ago; an error is raised to every
request waiting on it and never kept. The kept bodies are bounded in bytes
(:data:`MAX_BYTES`, the oldest dropped first).
"""

from __future__ import annotations

import asyncio
import functools
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass

from fastapi import Response
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

#: Longest a kept answer is served, from the start of its build (seconds): how late another
#: process's write may show.
TTL_S = 0.5
#: Bytes of kept answers at most; a larger answer is built for each read, never kept.
MAX_BYTES = 32 * 2**20

_Slot = tuple[Hashable, int]  # (key, write epoch)


@dataclass(frozen=True)
class _Build:
    started: float  # the clock when it began: its answer shows every write ended before
    future: asyncio.Future[bytes]


@dataclass(frozen=True)
class _Kept:
    body: bytes
    expires: float


class ReadCache:
    """Kept JSON bodies by key, valid for one write epoch and ``ttl_s`` from their build.

    Used from the event loop only (no lock); the builds run in the thread pool.
    """

    def __init__(
        self,
        epoch: Callable[[], int],
        *,
        ttl_s: float = TTL_S,
        max_bytes: int = MAX_BYTES,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._epoch = epoch
        self._ttl_s = ttl_s
        self._max_bytes = max_bytes
        self._clock = clock
        # By (key, epoch): an answer of an older epoch is never served again, and ages out.
        self._kept: dict[_Slot, _Kept] = {}  # oldest first
        self._bytes = 0
        self._building: dict[_Slot, _Build] = {}

    async def get(self, key: Hashable, build: Callable[[], bytes]) -> bytes:
        """The kept body for ``key``, or ``build()``'s (run in the thread pool, then kept)."""
        slot = (key, self._epoch())  # before building: a write that ends meanwhile moves it
        now = self._clock()
        kept = self._kept.get(slot)
        if kept is not None and now < kept.expires:
            return kept.body
        flight = self._building.get(slot)
        if flight is None or now >= flight.started + self._ttl_s:
            flight = _Build(now, asyncio.ensure_future(run_in_threadpool(build)))
            self._building[slot] = flight
            flight.future.add_done_callback(functools.partial(self._built, slot, flight))
        # Shielded: a client that disconnects cancels its own wait, not the others' build.
        return await asyncio.shield(flight.future)

    def _built(self, slot: _Slot, flight: _Build, done: asyncio.Future[bytes]) -> None:
        if self._building.get(slot) is flight:  # (a newer build may have taken its place)
            del self._building[slot]
        if done.cancelled() or done.exception() is not None:  # (retrieved: no warning)
            return
        self._keep(slot, _Kept(done.result(), flight.started + self._ttl_s))

    def _keep(self, slot: _Slot, kept: _Kept) -> None:
        now = self._clock()
        for old in [s for s, k in self._kept.items() if k.expires <= now]:
            self._drop(old)
        current = self._kept.get(slot)
        if current is not None and current.expires >= kept.expires:
            return  # a build begun later ended first: its answer is the fresher
        if now >= kept.expires or len(kept.body) > self._max_bytes:
            return
        if current is not None:
            self._drop(slot)
        while self._bytes + len(kept.body) > self._max_bytes:
            self._drop(next(iter(self._kept)))
        self._kept[slot] = kept
        self._bytes += len(kept.body)

    def _drop(self, slot: _Slot) -> None:
        self._bytes -= len(self._kept.pop(slot).body)

    @property
    def kept_bytes(self) -> int:
        """Bytes of the bodies kept now (at most ``max_bytes``)."""
        return self._bytes


def json_bytes(model: BaseModel) -> bytes:
    """The model as the JSON body FastAPI would send for it as a route's ``response_model``."""
    return model.__pydantic_serializer__.to_json(model, by_alias=True)


class JSONBytes(Response):
    """An answer whose body is already encoded JSON (no second validation or encoding)."""

    media_type = "application/json"
