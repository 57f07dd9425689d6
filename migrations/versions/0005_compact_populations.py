"""compact populations: a generation's chromosomes in one row, results in one row per write

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-25 00:30:00

The ``individuals`` table kept a row per individual: its chromosome as raw float64 bytes,
its results as JSON and bytes, about 5 kB per evaluated individual. This migration moves
every stored individual into

- ``populations``: one row per generation, its chromosomes coded against the generation
  before it (``server.storage.population_codec``; a keyframe every 100 generations);
- ``result_chunks``: one row per group of results stored together (same worker and time),
  ``server.storage.result_codec``;
- ``generations.evaluated``: one bit per individual, set where it has a result;

and drops ``individuals``. Every chromosome, fitness, copy fitness, termination, behaviour
share, evaluated_at and worker reads back exactly as before (tests/server/storage/
test_compaction_migration.py). The table shapes are spelt out here; the byte formats are
written through the codecs, which carry a format number that every later version reads.

Downgrade rebuilds ``individuals`` from the compact rows, so it loses nothing either.
"""

from __future__ import annotations

import zlib
from collections import defaultdict
from typing import Any, Sequence, Union

import numpy as np
import sqlalchemy as sa
from alembic import op

from server.storage import population_codec, result_codec

# revision identifiers, used by Alembic.
revision: str = "0005"
down_revision: Union[str, Sequence[str], None] = "0004"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

UTC_DATETIME = sa.DateTime(timezone=True)
_GENERATION_FK = (["experiment_id", "generation"], ["generations.experiment_id", "generations.generation"])


def upgrade() -> None:
    op.create_table(
        "populations",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("reference", sa.Integer(), nullable=True),
        sa.Column("checksum", sa.BigInteger(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.ForeignKeyConstraint(*_GENERATION_FK, name="fk_populations_experiment_id_generation_generations"),
        sa.PrimaryKeyConstraint("experiment_id", "generation", name="pk_populations"),
    )
    op.create_table(
        "result_chunks",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("first_index", sa.Integer(), nullable=False),
        sa.Column("count", sa.Integer(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.Column("evaluated_at", UTC_DATETIME, nullable=True),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.ForeignKeyConstraint(*_GENERATION_FK, name="fk_result_chunks_experiment_id_generation_generations"),
        sa.PrimaryKeyConstraint("experiment_id", "generation", "first_index", name="pk_result_chunks"),
    )
    with op.batch_alter_table("generations") as batch:
        batch.add_column(sa.Column("evaluated", sa.LargeBinary(), nullable=True))
    connection = op.get_bind()
    previous: dict[str, tuple[int, np.ndarray]] = {}  # each experiment's last chromosomes
    generations = connection.execute(
        sa.text("SELECT experiment_id, generation FROM generations ORDER BY experiment_id, generation")
    ).all()
    for experiment_id, generation in generations:
        _compact_generation(connection, experiment_id, generation, previous)
    with op.batch_alter_table("generations") as batch:
        batch.alter_column("evaluated", existing_type=sa.LargeBinary(), nullable=False)
    op.drop_table("individuals")


def _compact_generation(
    connection: sa.Connection,
    experiment_id: str,
    generation: int,
    previous: dict[str, tuple[int, np.ndarray]],
) -> None:
    key = {"e": experiment_id, "g": generation}
    rows = connection.execute(
        sa.text(
            'SELECT "index", chromosome, fitness, copy_fitness, termination, behaviour_share, '
            "evaluated_at, worker FROM individuals "
            'WHERE experiment_id = :e AND generation = :g ORDER BY "index"'
        ),
        key,
    ).all()
    size = connection.execute(
        sa.text("SELECT size FROM generations WHERE experiment_id = :e AND generation = :g"), key
    ).scalar_one()
    evaluated = np.zeros(size, dtype=bool)
    if rows:
        chromosomes = np.frombuffer(b"".join(bytes(r.chromosome) for r in rows), dtype="<f8")
        chromosomes = chromosomes.reshape(len(rows), -1).astype(np.float64)
        last = previous.get(experiment_id)
        reference = None
        if last is not None and last[0] == generation - 1:
            if not population_codec.is_keyframe(generation):
                reference = last[1]
        data = population_codec.encode(chromosomes, reference)
        connection.execute(
            sa.text(
                "INSERT INTO populations (experiment_id, generation, reference, checksum, data) "
                "VALUES (:e, :g, :reference, :checksum, :data)"
            ),
            {
                **key,
                "reference": None if reference is None else generation - 1,
                "checksum": zlib.crc32(data),
                "data": data,
            },
        )
        previous[experiment_id] = (generation, chromosomes)
        groups: dict[tuple[Any, Any], list[result_codec.StoredResult]] = defaultdict(list)
        for r in rows:
            if r.fitness is None:
                continue
            evaluated[r.index] = True
            groups[(r.evaluated_at, r.worker)].append(
                result_codec.StoredResult(
                    index=r.index,
                    fitness=r.fitness,
                    copy_fitness=None if r.copy_fitness is None else bytes(r.copy_fitness),
                    termination=r.termination,
                    behaviour_share=r.behaviour_share,
                )
            )
        for (evaluated_at, worker), results in groups.items():
            connection.execute(
                sa.text(
                    "INSERT INTO result_chunks (experiment_id, generation, first_index, count, "
                    "data, evaluated_at, worker) VALUES (:e, :g, :first, :count, :data, :at, :worker)"
                ),
                {
                    **key,
                    "first": min(r.index for r in results),
                    "count": len(results),
                    "data": result_codec.encode(results),
                    "at": evaluated_at,
                    "worker": worker,
                },
            )
    connection.execute(
        sa.text("UPDATE generations SET evaluated = :bits WHERE experiment_id = :e AND generation = :g"),
        {**key, "bits": np.packbits(evaluated).tobytes()},
    )


def downgrade() -> None:
    # Development only: the application never downgrades. Rebuilds the rows exactly.
    op.create_table(
        "individuals",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("chromosome", sa.LargeBinary(), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=True),
        sa.Column("copy_fitness", sa.LargeBinary(), nullable=True),
        sa.Column("termination", sa.Text(), nullable=True),
        sa.Column("behaviour_share", sa.Text(), nullable=True),
        sa.Column("evaluated_at", UTC_DATETIME, nullable=True),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.ForeignKeyConstraint(*_GENERATION_FK, name="fk_individuals_experiment_id_generation_generations"),
        sa.PrimaryKeyConstraint("experiment_id", "generation", "index", name="pk_individuals"),
    )
    connection = op.get_bind()
    decoded: dict[str, np.ndarray] = {}
    populations = connection.execute(
        sa.text("SELECT experiment_id, generation, reference, data FROM populations ORDER BY experiment_id, generation")
    ).all()
    for p in populations:
        reference = decoded.get(p.experiment_id) if p.reference is not None else None
        chromosomes = population_codec.decode(bytes(p.data), reference)
        decoded[p.experiment_id] = chromosomes
        key = {"e": p.experiment_id, "g": p.generation}
        results: dict[int, tuple[result_codec.StoredResult, Any, Any]] = {}
        for chunk in connection.execute(
            sa.text("SELECT data, evaluated_at, worker FROM result_chunks WHERE experiment_id = :e AND generation = :g"),
            key,
        ):
            for r in result_codec.decode(bytes(chunk.data)):
                results[r.index] = (r, chunk.evaluated_at, chunk.worker)
        for index, chromosome in enumerate(chromosomes):
            stored = results.get(index)
            r = stored[0] if stored else None
            connection.execute(
                sa.text(
                    'INSERT INTO individuals (experiment_id, generation, "index", chromosome, fitness, '
                    "copy_fitness, termination, behaviour_share, evaluated_at, worker) VALUES "
                    "(:e, :g, :i, :c, :f, :cf, :t, :s, :at, :w)"
                ),
                {
                    **key,
                    "i": index,
                    "c": np.ascontiguousarray(chromosome, dtype="<f8").tobytes(),
                    "f": None if r is None else r.fitness,
                    "cf": None if r is None else r.copy_fitness,
                    "t": None if r is None else r.termination,
                    "s": None if r is None else r.behaviour_share,
                    "at": None if stored is None else stored[1],
                    "w": None if stored is None else stored[2],
                },
            )
    op.drop_table("result_chunks")
    op.drop_table("populations")
    with op.batch_alter_table("generations") as batch:
        batch.drop_column("evaluated")
