"""every refused result counted: rejected_results gets a surrogate id and a kind

Revision ID: 0007
Revises: 0005
Create Date: 2026-12-25 00:10:00

The table's key was (experiment, generation, batch, attempt) with insert-or-ignore, so twenty
forgeries for one batch under twenty worker names (a forgery spends no attempt) were stored as
one. Now each refusal is a row of its own (``id``), and ``kind`` says how it is counted:
``verification`` (disproved by re-evaluation), ``quarantined`` (from a quarantined worker) or
``invalid`` (malformed), from how its reason starts. The existing rows are carried over in
the order they were stored, each with the kind of its reason.

The rows go through a plain carrier table because the primary key changes: SQLite cannot drop
a primary key in place, and on PostgreSQL the old key's index name would collide with the new
one's while both tables exist.

Frozen history: the reason prefixes are spelt out here (``server.storage.records`` at the
time), not imported.
"""

from __future__ import annotations

from typing import Sequence, Union

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0007"
down_revision: Union[str, Sequence[str], None] = "0005"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

UTC_DATETIME = sa.DateTime(timezone=True)
_CARRIER = "rejected_results_carried"
_OLD_COLUMNS = "experiment_id, generation, batch, attempt, reason, worker, created_at"
_KIND = (
    "CASE WHEN reason LIKE 'verification failed%' THEN 'verification' "
    "WHEN reason LIKE 'quarantined worker%' THEN 'quarantined' ELSE 'invalid' END"
)


def _carrier() -> None:
    op.create_table(
        _CARRIER,
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
    )
    op.execute(f"INSERT INTO {_CARRIER} ({_OLD_COLUMNS}) SELECT {_OLD_COLUMNS} FROM rejected_results")
    op.drop_table("rejected_results")


def upgrade() -> None:
    _carrier()
    op.create_table(
        "rejected_results",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_rejected_results_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint("id", name="pk_rejected_results"),
    )
    op.create_index(
        "ix_rejected_results_experiment_id_generation",
        "rejected_results",
        ["experiment_id", "generation"],
    )
    op.create_index("ix_rejected_results_kind", "rejected_results", ["kind"])
    op.execute(
        f"INSERT INTO rejected_results ({_OLD_COLUMNS}, kind) "
        f"SELECT {_OLD_COLUMNS}, {_KIND} FROM {_CARRIER} "
        "ORDER BY created_at, experiment_id, generation, batch, attempt"
    )
    op.drop_table(_CARRIER)


def downgrade() -> None:
    # Development only: the old key keeps one refusal per (generation, batch, attempt).
    _carrier_from_new = (
        f"INSERT INTO {_CARRIER} ({_OLD_COLUMNS}) SELECT {_OLD_COLUMNS} FROM rejected_results "
        "WHERE id IN (SELECT MIN(id) FROM rejected_results "
        "GROUP BY experiment_id, generation, batch, attempt)"
    )
    op.create_table(
        _CARRIER,
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
    )
    op.execute(_carrier_from_new)
    op.drop_index("ix_rejected_results_kind", table_name="rejected_results")
    op.drop_index("ix_rejected_results_experiment_id_generation", table_name="rejected_results")
    op.drop_table("rejected_results")
    op.create_table(
        "rejected_results",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_rejected_results_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint(
            "experiment_id", "generation", "batch", "attempt", name="pk_rejected_results"
        ),
    )
    op.execute(f"INSERT INTO rejected_results ({_OLD_COLUMNS}) SELECT {_OLD_COLUMNS} FROM {_CARRIER}")
    op.drop_table(_CARRIER)
