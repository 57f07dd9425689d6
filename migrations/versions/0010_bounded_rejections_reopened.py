"""bounded rejections and reopened experiments: refusals past the caps are counted, not
stored one by one; a rollback says whether it reopened a completed experiment

Revision ID: 0010
Revises: 0006
Create Date: 2026-12-26 00:00:00

``rejection_overflow`` counts, per experiment, worker name and kind, the refused results
that were not stored as rows of their own because the experiment or the name had reached its
cap (``SqlStorage.rejected_rows_per_experiment`` / ``_per_worker``): a hostile worker can no
longer make the server store a row per result it pushes. ``experiment_rollbacks.reopened``
is true for a rollback of an experiment that had completed (false for every earlier one).
Frozen history, like 0001: every type and constraint name is spelled out here.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0010"
down_revision: str | Sequence[str] | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "rejection_overflow",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("count", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_rejection_overflow_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint("experiment_id", "worker", "kind", name="pk_rejection_overflow"),
    )
    with op.batch_alter_table("experiment_rollbacks") as batch:
        batch.add_column(
            sa.Column("reopened", sa.Boolean(), server_default=sa.false(), nullable=False)
        )


def downgrade() -> None:
    with op.batch_alter_table("experiment_rollbacks") as batch:
        batch.drop_column("reopened")
    op.drop_table("rejection_overflow")
