"""generation fitness quantiles: generations.p10, p25, p50, p75, p90

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16 08:40:00

The fitness distribution of each complete generation (the dashboard's bands), stored at
completion because computing it on every read scans every individual row, chromosomes
included (benchmarks/generation_quantiles.py). Nullable columns added in place (no table
rebuild on SQLite); generations completed before this migration are filled from their stored
fitness with numpy.quantile's default (linear) interpolation, as the coordinator computes them.

Frozen history: the column names and levels are spelt out here, not imported.
"""
from typing import Sequence, Union

import numpy as np
import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0002"
down_revision: Union[str, Sequence[str], None] = "0001"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

COLUMNS = ("p10", "p25", "p50", "p75", "p90")
LEVELS = (0.1, 0.25, 0.5, 0.75, 0.9)
_BATCH = 500  # generations updated per executemany


def upgrade() -> None:
    for name in COLUMNS:
        op.add_column("generations", sa.Column(name, sa.Double(), nullable=True))
    _backfill(op.get_bind())


def _backfill(connection: sa.Connection) -> None:
    """The quantiles of every complete generation, from its individuals' stored fitness."""
    individuals = sa.table(
        "individuals",
        sa.column("experiment_id", sa.String),
        sa.column("generation", sa.Integer),
        sa.column("index", sa.Integer),
        sa.column("fitness", sa.Double),
    )
    generations = sa.table(
        "generations",
        sa.column("experiment_id", sa.String),
        sa.column("generation", sa.Integer),
        sa.column("status", sa.String),
        *(sa.column(name, sa.Double) for name in COLUMNS),
    )
    complete = sa.exists().where(
        generations.c.experiment_id == individuals.c.experiment_id,
        generations.c.generation == individuals.c.generation,
        generations.c.status == "complete",
    )
    query = (
        sa.select(individuals.c.experiment_id, individuals.c.generation, individuals.c.fitness)
        .where(complete, individuals.c.fitness.is_not(None))
        .order_by(individuals.c.experiment_id, individuals.c.generation, individuals.c["index"])
    )
    store = (
        sa.update(generations)
        .where(
            generations.c.experiment_id == sa.bindparam("b_experiment_id"),
            generations.c.generation == sa.bindparam("b_generation"),
        )
        .values({name: sa.bindparam(f"b_{name}") for name in COLUMNS})
    )
    pending: list[dict[str, object]] = []
    key: tuple[str, int] | None = None
    fitness: list[float] = []

    def finish() -> None:
        if key is not None and fitness:
            values = np.quantile(np.asarray(fitness, dtype=np.float64), LEVELS).tolist()
            pending.append(
                {"b_experiment_id": key[0], "b_generation": key[1]}
                | {f"b_{name}": v for name, v in zip(COLUMNS, values)}
            )

    streamed = {"stream_results": True, "yield_per": 5000}  # this statement only
    rows = connection.execute(query, execution_options=streamed)
    for experiment_id, generation, value in rows:
        if (experiment_id, generation) != key:
            finish()
            key, fitness = (experiment_id, generation), []
            if len(pending) >= _BATCH:
                connection.execute(store, pending)
                pending = []
        fitness.append(value)
    rows.close()
    finish()
    if pending:
        connection.execute(store, pending)


def downgrade() -> None:
    with op.batch_alter_table("generations") as batch:
        for name in reversed(COLUMNS):
            batch.drop_column(name)
