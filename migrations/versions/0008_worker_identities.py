"""worker identities: operator-issued worker credentials, the results they delivered
unverified, and rollbacks of experiments that used results of an identity later caught

Revision ID: 0008
Revises: 0009
Create Date: 2026-12-25 00:10:00.000000

Frozen history, like 0001: every type and constraint name is spelled out here.
"""

from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa


# revision identifiers, used by Alembic.
revision: str = "0008"
down_revision: Union[str, Sequence[str], None] = "0009"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

UTC_DATETIME = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "worker_identities",
        sa.Column("id", sa.String(length=64), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("secret", sa.String(length=128), nullable=False),
        sa.Column("verify_key", sa.String(length=128), nullable=False),
        sa.Column("verified_batches", sa.Integer(), nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("revoked_at", UTC_DATETIME, nullable=True),
        sa.Column("quarantined_at", UTC_DATETIME, nullable=True),
        sa.Column("quarantine_reason", sa.Text(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_worker_identities"),
        sa.UniqueConstraint("name", name="uq_worker_identities_name"),
    )
    op.create_table(
        "result_provenance",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("identity_id", sa.String(length=64), nullable=False),
        sa.Column("unverified", sa.Integer(), nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_result_provenance_experiment_id_experiments",
        ),
        sa.ForeignKeyConstraint(
            ["identity_id"],
            ["worker_identities.id"],
            name="fk_result_provenance_identity_id_worker_identities",
        ),
        sa.PrimaryKeyConstraint(
            "experiment_id", "generation", "batch", "identity_id", name="pk_result_provenance"
        ),
    )
    op.create_table(
        "experiment_rollbacks",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("epoch", sa.Integer(), nullable=False),
        sa.Column("from_generation", sa.Integer(), nullable=False),
        sa.Column("reached_generation", sa.Integer(), nullable=False),
        sa.Column("identity", sa.String(length=200), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_experiment_rollbacks_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint("experiment_id", "epoch", name="pk_experiment_rollbacks"),
    )


def downgrade() -> None:
    op.drop_table("experiment_rollbacks")
    op.drop_table("result_provenance")
    op.drop_table("worker_identities")
