"""The guard that every collected test has its own node id (tests/xdist_count.py)."""

from __future__ import annotations

import pytest

from tests.xdist_count import duplicate_node_ids


def test_ids_shared_by_several_tests_are_found_with_their_counts() -> None:
    ids = ["a.py::t[GET /x]", "a.py::t", "a.py::t", "a.py::u", "a.py::t"]
    assert duplicate_node_ids(ids) == {"a.py::t": 3}


def test_distinct_ids_are_no_duplicates() -> None:
    assert duplicate_node_ids(["a.py::t[1]", "a.py::t[2]", "b.py::t[1]"]) == {}


def test_this_sessions_fuzz_tests_have_one_id_per_operation(request: pytest.FixtureRequest) -> None:
    # The regression: pytest 9.2 gave each schemathesis operation its test's bare id.
    fuzz = [
        item.nodeid
        for item in request.session.items
        if item.nodeid.startswith("tests/server/api/test_fuzz.py::")
    ]
    if not fuzz:
        pytest.skip("tests/server/api/test_fuzz.py is not in this session")
    assert len(fuzz) == len(set(fuzz)) > 2
    assert all("[" in node_id for node_id in fuzz)
