"""`freeze_startup_heap`: start-up objects leave the collector's scans; new garbage does not."""

from __future__ import annotations

import gc
import weakref
from collections.abc import Iterator

import pytest

from server.heap import freeze_startup_heap


class _Node:
    def __init__(self) -> None:
        self.other: _Node | None = None


@pytest.fixture
def unfrozen_afterwards() -> Iterator[None]:
    yield
    gc.unfreeze()


@pytest.mark.usefixtures("unfrozen_afterwards")
def test_freezing_exempts_what_survived_start_up_and_still_collects_new_cycles() -> None:
    kept = _Node()  # lives through the freeze, as imported modules and caches do

    frozen = freeze_startup_heap()

    # Frozen objects that die later leave the permanent generation (a frame or a temporary
    # of another thread of this test process, say): the count may only have fallen since.
    after = gc.get_freeze_count()
    assert 0 < after <= frozen < after + 1000
    assert all(kept is not obj for obj in gc.get_objects())  # no longer scanned
    a, b = _Node(), _Node()
    a.other, b.other = b, a  # a reference cycle made after the freeze
    probe = weakref.ref(a)
    del a, b
    gc.collect()
    assert probe() is None
