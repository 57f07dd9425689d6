"""ReadCache on its own: one build for concurrent misses, a kept answer valid for one write
epoch and TTL_S from its build's start, errors and oversize answers never kept, bytes bounded."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

import pytest

from server.api.read_cache import ReadCache

T = TypeVar("T")


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Epoch:
    def __init__(self) -> None:
        self.value = 0

    def __call__(self) -> int:
        return self.value


class Builds:
    """A build that counts its calls and answers b'n' for its n-th call."""

    def __init__(self, body: bytes | None = None) -> None:
        self.calls = 0
        self.body = body

    def __call__(self) -> bytes:
        self.calls += 1
        return self.body if self.body is not None else str(self.calls).encode()


def run(coroutine: Callable[[], Coroutine[Any, Any, T]]) -> T:
    return asyncio.run(coroutine())


def test_two_concurrent_misses_of_one_key_share_one_build() -> None:
    started, release = threading.Event(), threading.Event()
    calls = []

    def slow() -> bytes:
        calls.append(1)
        started.set()
        assert release.wait(5)
        return b'{"answer":1}'

    async def two_readers() -> list[bytes]:
        cache = ReadCache(lambda: 0)
        first = asyncio.ensure_future(cache.get("k", slow))
        second = asyncio.ensure_future(cache.get("k", slow))
        await asyncio.to_thread(started.wait, 5)
        await asyncio.sleep(0.01)  # the second reader is waiting too
        release.set()
        answers = await asyncio.gather(first, second)
        return [*answers, await cache.get("k", slow)]  # and then kept

    assert run(two_readers) == [b'{"answer":1}'] * 3
    assert len(calls) == 1


def test_a_reader_that_goes_away_does_not_cancel_the_build_others_wait_for() -> None:
    release = threading.Event()
    builds = Builds()

    def slow() -> bytes:
        assert release.wait(5)
        return builds()

    async def one_leaves() -> tuple[bytes, bool]:
        cache = ReadCache(lambda: 0)
        leaving = asyncio.ensure_future(cache.get("k", slow))
        staying = asyncio.ensure_future(cache.get("k", slow))
        await asyncio.sleep(0.01)
        leaving.cancel()
        release.set()
        answer = await staying
        return answer, leaving.cancelled()

    assert run(one_leaves) == (b"1", True)
    assert builds.calls == 1


def test_a_moved_write_epoch_forces_a_rebuild_and_the_old_answer_is_not_served_again() -> None:
    epoch, builds = Epoch(), Builds()

    async def reads() -> list[bytes]:
        cache = ReadCache(epoch)
        first = [await cache.get("k", builds), await cache.get("k", builds)]
        epoch.value += 1
        return [*first, await cache.get("k", builds), await cache.get("k", builds)]

    assert run(reads) == [b"1", b"1", b"2", b"2"]


def test_an_answer_whose_build_began_before_a_write_is_not_served_after_it() -> None:
    epoch, builds = Epoch(), Builds()

    def build_while_a_write_ends() -> bytes:
        body = builds()
        epoch.value += 1  # the write commits after this build read its rows
        return body

    async def reads() -> list[bytes]:
        cache = ReadCache(epoch)
        return [await cache.get("k", build_while_a_write_ends), await cache.get("k", builds)]

    assert run(reads) == [b"1", b"2"]


def test_a_kept_answer_expires_ttl_after_its_build_began() -> None:
    clock, builds = Clock(), Builds()

    def build_taking_0_2_s() -> bytes:
        clock.now += 0.2
        return builds()

    async def reads() -> list[bytes]:
        cache = ReadCache(lambda: 0, ttl_s=0.5, clock=clock)
        answers = [await cache.get("k", build_taking_0_2_s)]  # began at 100.0, ended at 100.2
        clock.now = 100.49
        answers.append(await cache.get("k", build_taking_0_2_s))
        clock.now = 100.5
        answers.append(await cache.get("k", build_taking_0_2_s))
        return answers

    assert run(reads) == [b"1", b"1", b"2"]


def test_an_answer_built_for_longer_than_the_ttl_is_not_kept() -> None:
    clock, builds = Clock(), Builds()

    def build_taking_0_6_s() -> bytes:
        clock.now += 0.6
        return builds()

    async def reads() -> list[bytes]:
        cache = ReadCache(lambda: 0, ttl_s=0.5, clock=clock)
        return [await cache.get("k", build_taking_0_6_s), await cache.get("k", builds)]

    assert run(reads) == [b"1", b"2"]


def test_a_reader_does_not_join_a_build_that_began_a_ttl_or_more_ago() -> None:
    clock, release = Clock(), threading.Event()
    builds = Builds()

    def stuck() -> bytes:
        assert release.wait(5)
        return b"old"

    async def late_reader() -> list[bytes]:
        cache = ReadCache(lambda: 0, ttl_s=0.5, clock=clock)
        early = asyncio.ensure_future(cache.get("k", stuck))
        await asyncio.sleep(0.01)
        clock.now += 0.5
        late = await cache.get("k", builds)  # its own build, not the stuck one
        release.set()
        return [await early, late, await cache.get("k", builds)]

    # The late build is kept; the stuck one's end does not drop or replace it.
    assert run(late_reader) == [b"old", b"1", b"1"]


def test_an_error_reaches_every_waiting_reader_and_is_not_kept() -> None:
    release = threading.Event()
    calls = []

    def failing_then_working() -> bytes:
        calls.append(1)
        if len(calls) == 1:
            assert release.wait(5)
            raise LookupError("no such experiment")
        return b"ok"

    async def reads() -> tuple[list[BaseException | bytes], bytes]:
        cache = ReadCache(lambda: 0)
        waiting = [asyncio.ensure_future(cache.get("k", failing_then_working)) for _ in range(3)]
        await asyncio.sleep(0.01)
        release.set()
        errors = await asyncio.gather(*waiting, return_exceptions=True)
        return errors, await cache.get("k", failing_then_working)

    errors, after = run(reads)
    assert [type(e) for e in errors] == [LookupError] * 3
    assert str(errors[0]) == "no such experiment"
    assert after == b"ok"
    assert len(calls) == 2


def test_an_answer_larger_than_the_byte_bound_is_answered_but_not_kept() -> None:
    builds = Builds(b"x" * 11)

    async def reads() -> tuple[list[bytes], int]:
        cache = ReadCache(lambda: 0, max_bytes=10)
        answers = [await cache.get("big", builds), await cache.get("big", builds)]
        return answers, cache.kept_bytes

    answers, kept = run(reads)
    assert answers == [b"x" * 11] * 2
    assert builds.calls == 2
    assert kept == 0


@pytest.mark.parametrize("count", [2, 5])
def test_kept_bytes_stay_within_the_bound_dropping_the_oldest_answers(count: int) -> None:
    builds = {f"k{i}": Builds(b"y" * 4) for i in range(count)}

    async def reads() -> tuple[int, list[int]]:
        cache = ReadCache(lambda: 0, max_bytes=10)
        for key, build in builds.items():
            await cache.get(key, build)
        kept = cache.kept_bytes
        for key, build in reversed(builds.items()):  # newest first: the last two are kept
            await cache.get(key, build)
        return kept, [b.calls for b in builds.values()]

    kept, calls = run(reads)
    assert kept == min(count, 2) * 4
    assert calls[-2:] == [1, 1]
    assert calls[:-2] == [2] * (count - 2)
