"""Many-row statements run through the DB-API's ``executemany``.

SQLAlchemy's Core executes a list of parameter dicts by building and converting every row's
parameters in Python (``construct_params``, each column's bind processor, per row): for the
hundred-odd rows a generation writes, that was most of what storing them cost beyond the
database's own work. `ManyRows` compiles a Core statement once per dialect, driver and
paramstyle, and hands the rows to the driver as tuples, converted only by the bind
processors of the columns that have one (on SQLite: datetimes and blobs), and values the
same for every row converted once. The database receives exactly the parameters SQLAlchemy
would have sent (`tests/server/storage/test_driver.py`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, Dialect
from sqlalchemy.sql.dml import UpdateBase

Processor = Callable[[Any], Any]


@dataclass(frozen=True)
class _Compiled:
    sql: str
    positional: bool
    order: tuple[int, ...] | None  # row positions in the SQL's placeholder order (None: as is)
    processors: tuple[tuple[int, Processor], ...]  # (row position, bind processor)
    constant_processors: Mapping[str, Processor]


class ManyRows:
    """An INSERT or UPDATE of many rows: each row gives the values of ``row_names`` in that
    order, and ``execute``'s ``constants`` the values of ``constant_names``, which are the
    same for every row. Both name the statement's ``bindparam``s, which must be all of them.
    """

    def __init__(
        self,
        statement: UpdateBase,
        row_names: Sequence[str],
        constant_names: Sequence[str] = (),
    ) -> None:
        self.statement = statement
        self._row_names = tuple(row_names)
        self._constant_names = tuple(constant_names)
        self._names = self._row_names + self._constant_names
        # The SQL's placeholders and the bind processors of the column types stored here
        # depend on the dialect, its driver and its paramstyle (an engine may set another):
        # keyed by those, not by the dialect object, which would keep every engine's alive.
        self._compiled: dict[tuple[str, str, str], _Compiled] = {}

    def execute(
        self,
        connection: Connection,
        rows: Sequence[Sequence[Any]],
        constants: Mapping[str, Any] | None = None,
    ) -> int:
        """Run the statement once per row, in the connection's transaction; the number of
        rows it changed."""
        if not rows:
            return 0
        dialect = connection.dialect
        compiled = self._compiled.get(_key(dialect)) or self._compile(dialect)
        suffix = tuple(
            _processed(compiled.constant_processors.get(name), (constants or {})[name])
            for name in self._constant_names
        )
        parameters: list[Any] = []
        width = len(self._row_names)
        for row in rows:
            if len(row) != width:
                raise ValueError(f"a row of {len(row)} values; give one per {self._row_names}")
            values = list(row)
            for position, process in compiled.processors:
                values[position] = process(values[position])
            full: Any = (*values, *suffix)
            if compiled.order is not None:
                full = tuple(full[i] for i in compiled.order)
            if not compiled.positional:
                full = dict(zip(self._names, full, strict=True))
            parameters.append(full)
        return int(connection.exec_driver_sql(compiled.sql, parameters).rowcount)

    def _compile(self, dialect: Dialect) -> _Compiled:
        compiled = self.statement.compile(dialect=dialect)
        binds = compiled.binds
        if set(binds) != set(self._names):
            raise ValueError(
                f"the statement binds {sorted(binds)}; ManyRows was given {sorted(self._names)}"
            )
        processors = {
            name: processor
            for name in self._names
            if (processor := binds[name].type.dialect_impl(dialect).bind_processor(dialect))
        }
        order: tuple[int, ...] | None = None
        if compiled.positional:
            order = tuple(self._names.index(name) for name in compiled.positiontup or ())
            if order == tuple(range(len(self._names))):
                order = None
        result = _Compiled(
            sql=str(compiled),
            positional=compiled.positional,
            order=order,
            processors=tuple(
                (position, processors[name])
                for position, name in enumerate(self._row_names)
                if name in processors
            ),
            constant_processors={
                name: processors[name] for name in self._constant_names if name in processors
            },
        )
        self._compiled[_key(dialect)] = result
        return result


def _key(dialect: Dialect) -> tuple[str, str, str]:
    return dialect.name, dialect.driver, dialect.paramstyle


def _processed(processor: Processor | None, value: Any) -> Any:
    return value if processor is None else processor(value)
