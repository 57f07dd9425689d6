"""`ManyRows` hands the driver exactly what SQLAlchemy's own executemany would hand it, and
changes as many rows."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime
from typing import Any

import numpy as np
import pytest
from sqlalchemy import Connection, bindparam, event, update

from server.storage import SqlStorage
from server.storage.models import Base
from server.storage.sql.driver import ManyRows
from server.storage.sql.individuals import INSERT_INDIVIDUALS, STORE_FITNESS

_INDIVIDUALS = Base.metadata.tables["individuals"]
SPEC: dict[str, Any] = {"ga": {"population": 10, "generations": 5}, "sim": {"arena": "box"}}


@pytest.fixture
def generation(storage: SqlStorage) -> dict[str, Any]:
    """The key of a stored generation of 10 individuals without results."""
    experiment = storage.create_experiment(SPEC, seed=1234, name="driver")
    storage.start_generation(experiment.id, 0, 7, np.zeros((10, 3)), batch_size=5)
    return {"b_experiment_id": experiment.id, "b_generation": 0}


@pytest.fixture
def connection(storage: SqlStorage) -> Iterator[Connection]:
    """A connection in a transaction that is rolled back: only what is sent is looked at."""
    with storage.engine.connect() as connection, connection.begin() as transaction:
        yield connection
        transaction.rollback()


def _sent(connection: Connection, run: Any) -> tuple[list[tuple[str, Any]], int]:
    """The (SQL, parameters) of every cursor call that ``run`` makes, and the row count it
    returns; what it changed is rolled back, so that each run starts from the same rows."""
    calls: list[tuple[str, Any]] = []

    def record(_conn: Any, _cursor: Any, sql: str, parameters: Any, *_: Any) -> None:
        rows = parameters if isinstance(parameters, list) else [parameters]
        calls.append((sql, [_comparable(row) for row in rows]))

    savepoint = connection.begin_nested()
    event.listen(connection, "before_cursor_execute", record)
    try:
        changed = run()
    finally:
        event.remove(connection, "before_cursor_execute", record)
        savepoint.rollback()
    return calls, changed


def _comparable(row: Any) -> Any:
    """A row's parameters, with driver wrappers (psycopg's ``Binary``, which compares by
    identity) replaced by the bytes they wrap."""

    def plain(value: Any) -> Any:
        return bytes(value.obj) if hasattr(value, "obj") else value

    if isinstance(row, dict):
        return {name: plain(value) for name, value in row.items()}
    return tuple(plain(value) for value in row)


def test_storing_results_sends_the_parameters_sqlalchemy_would_send(
    connection: Connection, generation: dict[str, Any]
) -> None:
    rows = [
        (3, 1.5, b"\x00\x01", '{"reason": ["battery"]}', None),
        (7, -2.25, None, None, '{"wander": 1.0}'),
    ]
    constants = {
        **generation,
        "b_evaluated_at": datetime(2030, 1, 2, 3, 4, 5, 6000, tzinfo=UTC),
        "b_worker": "host:1",
    }
    names = ("b_index", "b_fitness", "b_copy_fitness", "b_termination", "b_behaviour_share")
    as_dicts = [{**dict(zip(names, row, strict=True)), **constants} for row in rows]

    ours = _sent(connection, lambda: STORE_FITNESS.execute(connection, rows, constants))
    theirs = _sent(
        connection, lambda: connection.execute(STORE_FITNESS.statement, as_dicts).rowcount
    )

    assert ours == theirs
    assert len(ours[0]) == 1  # one executemany for every row
    assert ours[1] == 2  # the row count the idempotent result writes rely on


def test_storing_a_result_again_changes_no_row(
    connection: Connection, generation: dict[str, Any]
) -> None:
    constants = {**generation, "b_evaluated_at": datetime(2030, 1, 2, tzinfo=UTC), "b_worker": None}
    first = [(4, 1.0, None, None, None)]
    assert STORE_FITNESS.execute(connection, first, constants) == 1
    again = [(4, 2.0, None, None, None), (5, 3.0, None, None, None)]
    assert STORE_FITNESS.execute(connection, again, constants) == 1  # only index 5 is new


def test_inserting_individuals_sends_the_parameters_sqlalchemy_would_send(
    connection: Connection, generation: dict[str, Any]
) -> None:
    rows = [(10, b"\x00" * 24), (11, b"\x01" * 24)]
    as_dicts = [{"b_index": i, "b_chromosome": data, **generation} for i, data in rows]

    ours = _sent(connection, lambda: INSERT_INDIVIDUALS.execute(connection, rows, generation))
    # (SQLAlchemy keeps an INSERT's DBAPI row count only when asked to.)
    keep = {"preserve_rowcount": True}
    theirs = _sent(
        connection,
        lambda: (
            connection.execute(
                INSERT_INDIVIDUALS.statement, as_dicts, execution_options=keep
            ).rowcount
        ),
    )

    assert ours == theirs
    assert len(ours[0]) == 1
    assert ours[1] == 2


def test_a_statement_binding_other_names_than_given_is_refused(connection: Connection) -> None:
    statement = (
        update(_INDIVIDUALS)
        .where(_INDIVIDUALS.c["index"] == bindparam("b_index"))
        .values(worker=bindparam("b_worker"))
    )
    with pytest.raises(ValueError, match="b_worker"):
        ManyRows(statement, row_names=("b_index",)).execute(connection, [(1,)])


def test_a_row_of_the_wrong_width_is_refused(
    connection: Connection, generation: dict[str, Any]
) -> None:
    with pytest.raises(ValueError, match="a row of 3 values"):
        INSERT_INDIVIDUALS.execute(connection, [(10, b"", 1.0)], generation)


def test_no_rows_send_nothing(connection: Connection) -> None:
    assert _sent(connection, lambda: STORE_FITNESS.execute(connection, [], {})) == ([], 0)
