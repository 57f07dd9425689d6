"""The Postgres side of `emulated_scale.py` and of the scaling model's database resource:
a fresh database, its writes counted (transactions committed, bytes added), and what the
server can take (`capacity`: transactions and bytes per second at saturation).

    python benchmarks/emulated_database.py capacity [--database-url URL] [--seconds 4]

`capacity` commits transactions of two sizes (one row of ~200 bytes, and of ~20 kB, the order
of a result and of a paper-size generation's boundary) from several connections at once into
a scratch table of the database, and fits the time the server takes per transaction,
t = a + b x bytes, from the two throughputs: 1 / a is its transaction rate, 1 / b its byte
rate (both with the server on this machine's cores, fsync on, as configured). Then
`bytes_written`: what a short real paper-size run writes per evaluated individual, in its
results' transactions and in its boundaries'. The database is a scratch one
(`umevo_capacity` by default), dropped and created again.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DEFAULT_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/umevo_emulated"


def _maintenance(url: str) -> Any:
    from sqlalchemy import create_engine
    from sqlalchemy.engine import make_url
    from sqlalchemy.pool import NullPool

    parsed = make_url(url)
    return create_engine(
        parsed.set(database="postgres"), isolation_level="AUTOCOMMIT", poolclass=NullPool
    )


def fresh_database(url: str) -> None:
    """Drop the database ``url`` names (its connections ended) and create it again."""
    from sqlalchemy import text
    from sqlalchemy.engine import make_url

    name = make_url(url).database
    if not name or not name.startswith("umevo_"):
        raise SystemExit(f"refusing to drop {name!r}: name a scratch database umevo_...")
    engine = _maintenance(url)
    with engine.connect() as connection:
        quoted = connection.dialect.identifier_preparer.quote_identifier(name)
        connection.execute(text(f"DROP DATABASE IF EXISTS {quoted} WITH (FORCE)"))
        connection.execute(text(f"CREATE DATABASE {quoted}"))
    engine.dispose()


class DatabaseWrites:
    """Transactions committed in the database and bytes it grew by, since construction."""

    def __init__(self, url: str) -> None:
        from sqlalchemy.engine import make_url

        self.url = url
        self.name = make_url(url).database
        self.started = time.time()
        self.first = self._read()

    def _read(self) -> tuple[int, int]:
        from sqlalchemy import text

        engine = _maintenance(self.url)
        with engine.connect() as connection:
            connection.execute(text("SELECT pg_stat_clear_snapshot()"))
            commits = connection.execute(
                text("SELECT xact_commit FROM pg_stat_database WHERE datname = :n"),
                {"n": self.name},
            ).scalar_one()
            size = connection.execute(
                text("SELECT pg_database_size(:n)"), {"n": self.name}
            ).scalar_one()
        engine.dispose()
        return int(commits), int(size)

    def since(self) -> dict[str, float]:
        time.sleep(0.6)  # the statistics collector's flush (PGSTAT_MIN_INTERVAL: 1 s at most)
        commits, size = self._read()
        seconds = time.time() - self.started
        transactions = commits - self.first[0]
        grown = size - self.first[1]
        return {
            "seconds": seconds,
            "transactions": transactions,
            "bytes": grown,
            "transactions_per_s": transactions / seconds,
            "bytes_per_s": grown / seconds,
        }


def capacity(url: str, seconds: float = 4.0, connections: int = 4) -> dict[str, Any]:
    """Transactions per second the server commits at saturation, for ~200-byte and ~20 kB
    transactions, and the fit t = a + b x bytes (see the module's docstring)."""
    from sqlalchemy import create_engine, text

    fresh_database(url)
    engine = create_engine(url, pool_size=connections)
    with engine.begin() as connection:
        connection.execute(text("DROP TABLE IF EXISTS umevo_capacity"))
        connection.execute(text("CREATE TABLE umevo_capacity (id bigserial, payload bytea)"))
    out: dict[str, Any] = {"connections": connections, "seconds": seconds}
    rates = {}
    for size in (200, 20_000):
        payload = os.urandom(size)
        counts = [0] * connections
        stop = threading.Event()

        def write(
            k: int,
            payload: bytes = payload,
            counts: list[int] = counts,
            stop: threading.Event = stop,
        ) -> None:
            with engine.connect() as connection:
                while not stop.is_set():
                    with connection.begin():
                        connection.execute(
                            text("INSERT INTO umevo_capacity (payload) VALUES (:p)"),
                            {"p": payload},
                        )
                    counts[k] += 1

        threads = [threading.Thread(target=write, args=(k,)) for k in range(connections)]
        started = time.perf_counter()
        for t in threads:
            t.start()
        time.sleep(seconds)
        stop.set()
        for t in threads:
            t.join()
        rates[size] = sum(counts) / (time.perf_counter() - started)
        out[f"transactions_per_s/{size}"] = rates[size]
    with engine.begin() as connection:
        connection.execute(text("DROP TABLE umevo_capacity"))
    engine.dispose()
    t_small, t_large = 1 / rates[200], 1 / rates[20_000]
    per_byte = max(0.0, (t_large - t_small) / (20_000 - 200))
    per_transaction = max(1e-6, t_small - 200 * per_byte)
    out["transaction_s"] = per_transaction
    out["byte_s"] = per_byte
    out["transactions_per_s"] = 1 / per_transaction
    out["bytes_per_s"] = 1 / per_byte if per_byte > 0 else float("inf")
    out["load_average"] = os.getloadavg()
    return out


def bytes_written(url: str, generations: int = 10, batch_size: int = 10) -> dict[str, Any]:
    """What a paper-size run writes into Postgres per evaluated individual, and where: a
    fresh database ``url`` names, one real run (the real coordinator, an inline local
    executor, ``batch_size`` chromosomes per result as on RQ workers) of ``generations``
    generations of 100 x 5 x 2000, every table's growth. Results: `result_chunks` and the
    tasks' rows; the boundary: the population, the generation and the GA state."""
    from sqlalchemy import create_engine, text

    from core.spec import ExperimentSpec
    from server.coordinator import Coordinator, CoordinatorConfig
    from server.execution.local import LocalExecutor
    from server.storage import SqlStorage, migrate

    fresh_database(url)
    migrate.upgrade(url)
    engine = create_engine(url)

    def sizes() -> dict[str, int]:
        query = text(
            "SELECT relname, pg_total_relation_size(relid) FROM pg_catalog.pg_statio_user_tables"
        )
        with engine.connect() as connection:
            return {str(r[0]): int(r[1]) for r in connection.execute(query)}

    spec = ExperimentSpec.model_validate(
        {
            "name": "bytes-written",
            "seed": 5,
            "ga": {"population_size": 100, "generations": generations},
            "evaluation": {"copies": 5, "steps": 2000},
        }
    )
    storage = SqlStorage.from_url(url)
    before = sizes()
    record = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    coordinator = Coordinator(storage, LocalExecutor(0), CoordinatorConfig(batch_size=batch_size))
    coordinator.run_until_done(record.id)
    coordinator.release_all()
    storage.close()
    after = sizes()
    engine.dispose()
    grown = {t: after[t] - before.get(t, 0) for t in after if after[t] != before.get(t, 0)}
    individuals = generations * 100
    results = sum(v for t, v in grown.items() if t in ("result_chunks", "evaluation_tasks"))
    # The experiment's own row (its spec, once per experiment) is left out of both.
    per_run = sum(v for t, v in grown.items() if t == "experiments")
    boundaries = sum(grown.values()) - results - per_run
    return {
        "tables_bytes": grown,
        "bytes_per_individual": (results + boundaries) / individuals,
        "result_bytes_per_chromosome": results / individuals,
        "boundary_bytes": boundaries / generations,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    cap = sub.add_parser("capacity", help="the server's transactions and bytes per second")
    cap.add_argument(
        "--database-url", default=DEFAULT_URL.replace("umevo_emulated", "umevo_capacity")
    )
    cap.add_argument("--seconds", type=float, default=4.0)
    args = parser.parse_args()
    figures = capacity(args.database_url, args.seconds)
    figures["written"] = bytes_written(args.database_url)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
