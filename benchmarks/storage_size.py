"""Bytes a run leaves in its database, per evaluated individual, on SQLite and Postgres.

    python benchmarks/storage_size.py [--data-dir DIR] [--spec FILE] [--postgres URL] [--json]

Runs ``umevo run SPEC`` (default ``examples/paper-basic.yaml``: Table I, 500 generations of
100, a few minutes on two cores) into a fresh data directory, or measures the finished run
already in ``--data-dir``, and reports the SQLite file's size (with its write-ahead log, if
any) over the individuals evaluated. With ``--postgres URL`` (a server where the user may
create databases), the same run's writes are replayed into a new database there through the
storage API, in the order and batches the run made them (each generation started with its
chromosomes, each batch's results in one write, the generation completed), and the growth
of that database over the individuals is reported too; the database is dropped afterwards.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path
from typing import Any

from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.pool import NullPool

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from server.storage import (  # noqa: E402
    BestSoFar,
    EvaluationRecord,
    ExperimentStatus,
    GenerationStats,
    SqlStorage,
    migrate,
    sqlite_url_for,
)


def run_experiment(spec: Path, data_dir: Path) -> None:
    """The spec run end to end by the CLI, as a user runs it, into ``data_dir``."""
    command = [sys.executable, "-m", "server.cli.main", "run", str(spec), "--json", "--yes"]
    env = {"UMEVO_DATA_DIR": str(data_dir), "PATH": "/usr/bin:/bin"}
    subprocess.run(command, check=True, env=env, cwd=REPO, stdout=subprocess.DEVNULL)


def sqlite_figures(data_dir: Path) -> dict[str, Any]:
    database = data_dir / "umevo.sqlite"
    files = [database, database.with_name(database.name + "-wal")]
    size = sum(f.stat().st_size for f in files if f.exists())
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    try:
        individuals = _evaluated(storage)
        blobs = _blob_bytes(storage)
    finally:
        storage.close()
    return {
        "bytes": size,
        "evaluated_individuals": individuals,
        "bytes_per_individual": size / individuals,
        "blob_bytes_per_individual": {k: v / individuals for k, v in blobs.items()},
    }


def _evaluated(storage: SqlStorage) -> int:
    with storage.engine.connect() as connection:
        return int(connection.execute(text("SELECT sum(evaluations) FROM generations")).scalar())


def _blob_bytes(storage: SqlStorage) -> dict[str, int]:
    with storage.engine.connect() as connection:
        return {
            table: int(connection.execute(text(f"SELECT sum(length(data)) FROM {table}")).scalar())
            for table in ("populations", "result_chunks")
        }


def postgres_figures(source: Path, admin_url: str) -> dict[str, Any]:
    """The run in ``source`` written again into a new Postgres database: its growth."""
    name = f"umevo_size_{uuid.uuid4().hex[:8]}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    url = make_url(admin_url).set(database=name).render_as_string(hide_password=False)
    try:
        migrate.upgrade(url)
        empty = _database_size(url)
        target = SqlStorage.from_url(url)
        origin = SqlStorage.from_url(sqlite_url_for(source))
        try:
            individuals = replay_writes(origin, target)
        finally:
            origin.close()
            target.close()
        grown = _database_size(url) - empty
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()
    return {
        "bytes": grown,
        "evaluated_individuals": individuals,
        "bytes_per_individual": grown / individuals,
    }


def _database_size(url: str) -> int:
    engine = create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as connection:
            connection.execute(text("CHECKPOINT"))
            return int(
                connection.execute(text("SELECT pg_database_size(current_database())")).scalar()
            )
    finally:
        engine.dispose()


def replay_writes(origin: SqlStorage, target: SqlStorage) -> int:
    """Every experiment of ``origin`` written into ``target`` as a run writes it; the number
    of evaluated individuals written."""
    written = 0
    for experiment in origin.list_experiments(limit=1000).items:
        copy = target.create_experiment(experiment.spec, experiment.seed, experiment.name)
        target.set_status(copy.id, ExperimentStatus.RUNNING)
        best: BestSoFar | None = None
        for generation in origin.generation_history(experiment.id):
            g = generation.generation
            tasks = origin.tasks_for_generation(experiment.id, g)
            batch_size = tasks[0].stop_index - tasks[0].first_index
            chromosomes = origin.get_chromosomes(experiment.id, g)
            target.start_generation(copy.id, g, generation.seed, chromosomes, batch_size)
            individuals = origin.get_individuals(experiment.id, g)
            for task in tasks:
                batch = individuals[task.first_index : task.stop_index]
                records = [
                    EvaluationRecord(
                        index=i.index,
                        fitness=i.fitness,
                        copy_fitness=i.copy_fitness,
                        termination=i.termination,
                        behaviour_share=i.behaviour_share,
                    )
                    for i in batch
                    if i.fitness is not None
                ]
                written += target.record_results(copy.id, g, records, task.worker)
            if generation.best is None:
                break
            top = max((i for i in individuals), key=lambda i: i.fitness or float("-inf"))
            if best is None or (top.fitness or 0.0) > best.fitness:
                best = BestSoFar(float(top.fitness or 0.0), g, top.index)
            stats = GenerationStats(
                best=generation.best,
                mean=generation.mean or 0.0,
                min=generation.min or 0.0,
                std=generation.std or 0.0,
                quantiles=generation.quantiles,
                wall_s=generation.wall_s,
            )
            target.complete_generation(copy.id, g, stats, experiment.ga_state or {}, best)
    return written


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path, help="a finished run's data directory")
    parser.add_argument("--spec", type=Path, default=REPO / "examples" / "paper-basic.yaml")
    parser.add_argument("--postgres", help="also replay the run into a new database here")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = args.data_dir
        if data_dir is None:
            data_dir = Path(tmp) / "data"
            run_experiment(args.spec, data_dir)
        figures: dict[str, Any] = {"benchmark": "storage_size", "sqlite": sqlite_figures(data_dir)}
        if args.postgres:
            figures["postgres"] = postgres_figures(data_dir, args.postgres)
    if args.json:
        print(json.dumps(figures))
    else:
        for backend in ("sqlite", "postgres"):
            if backend in figures:
                f = figures[backend]
                print(
                    f"{backend}: {f['bytes'] / 1e6:.2f} MB for {f['evaluated_individuals']} "
                    f"evaluated individuals, {f['bytes_per_individual']:.0f} bytes each"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
