"""quarantined workers: a worker whose result did not survive the coordinator's re-evaluation

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 08:40:00.000000

Frozen history, like 0001: every type and constraint name is spelled out here.
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa


# revision identifiers, used by Alembic.
revision: str = "0003"
down_revision: Union[str, Sequence[str], None] = "0002"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

UTC_DATETIME = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "quarantined_workers",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_quarantined_workers_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint("experiment_id", "worker", name="pk_quarantined_workers"),
    )


def downgrade() -> None:
    # Development only: the application never downgrades (nothing is ever deleted).
    op.drop_table("quarantined_workers")
