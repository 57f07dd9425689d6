"""groups, tags, notes and archiving: sweeps submitted as one group; labels people put on runs

Revision ID: 0006
Revises: 0008
Create Date: 2026-12-25 00:00:00

Four new tables, nothing changed in the existing ones: ``experiment_groups`` (a sweep: its
name, owner and definition), ``group_members`` (each experiment of a group with its
configuration and seed), ``experiment_labels`` (an experiment's note and when it was
archived) and ``experiment_tags``. Frozen history, like 0001: every type and constraint name
is spelled out here.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0006"
down_revision: str | Sequence[str] | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

UTC_DATETIME = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "experiment_groups",
        sa.Column("id", sa.String(length=64), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("owner", sa.String(length=200), nullable=True),
        sa.Column("definition", sa.Text(), nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_experiment_groups"),
    )
    op.create_index(
        "ix_experiment_groups_created_at", "experiment_groups", ["created_at"], unique=False
    )
    op.create_table(
        "group_members",
        sa.Column("group_id", sa.String(length=64), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("configuration", sa.Text(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_group_members_experiment_id_experiments",
        ),
        sa.ForeignKeyConstraint(
            ["group_id"],
            ["experiment_groups.id"],
            name="fk_group_members_group_id_experiment_groups",
        ),
        sa.PrimaryKeyConstraint("group_id", "position", name="pk_group_members"),
        sa.UniqueConstraint("experiment_id", name="uq_group_members_experiment_id"),
    )
    op.create_table(
        "experiment_labels",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("note", sa.Text(), nullable=True),
        sa.Column("archived_at", UTC_DATETIME, nullable=True),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_experiment_labels_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint("experiment_id", name="pk_experiment_labels"),
    )
    op.create_table(
        "experiment_tags",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("tag", sa.String(length=64), nullable=False),
        sa.ForeignKeyConstraint(
            ["experiment_id"],
            ["experiments.id"],
            name="fk_experiment_tags_experiment_id_experiments",
        ),
        sa.PrimaryKeyConstraint("experiment_id", "tag", name="pk_experiment_tags"),
    )
    op.create_index("ix_experiment_tags_tag", "experiment_tags", ["tag"], unique=False)


def downgrade() -> None:
    # Development only: dropping these loses every group, note and tag.
    op.drop_index("ix_experiment_tags_tag", table_name="experiment_tags")
    op.drop_table("experiment_tags")
    op.drop_table("experiment_labels")
    op.drop_table("group_members")
    op.drop_index("ix_experiment_groups_created_at", table_name="experiment_groups")
    op.drop_table("experiment_groups")
