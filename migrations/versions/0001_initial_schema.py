"""initial schema: experiments, generations, individuals, evaluation_tasks, rejected_results

Revision ID: 0001
Revises:
Create Date: 2026-12-12 17:35:14.790028

Migrations are frozen history: they spell out every type and constraint name instead of
importing server.storage.models, so later model changes cannot alter what this creates.
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa


# revision identifiers, used by Alembic.
revision: str = "0001"
down_revision: Union[str, Sequence[str], None] = None
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

UTC_DATETIME = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "experiments",
        sa.Column("id", sa.String(length=64), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("spec", sa.Text(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("created_at", UTC_DATETIME, nullable=False),
        sa.Column("updated_at", UTC_DATETIME, nullable=False),
        sa.Column("started_at", UTC_DATETIME, nullable=True),
        sa.Column("finished_at", UTC_DATETIME, nullable=True),
        sa.Column("current_generation", sa.Integer(), nullable=False),
        sa.Column("best_fitness", sa.Double(), nullable=True),
        sa.Column("best_generation", sa.Integer(), nullable=True),
        sa.Column("best_individual", sa.Integer(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("owner", sa.String(length=200), nullable=True),
        sa.Column("ga_state", sa.Text(), nullable=True),
        sa.Column("lease_owner", sa.String(length=200), nullable=True),
        sa.Column("lease_expires_at", UTC_DATETIME, nullable=True),
        sa.CheckConstraint(
            "status IN ('queued', 'running', 'paused', 'completed', 'cancelled', 'failed')",
            name="ck_experiments_status",
        ),
        sa.PrimaryKeyConstraint("id", name="pk_experiments"),
    )
    op.create_index("ix_experiments_created_at", "experiments", ["created_at"])
    op.create_index("ix_experiments_owner_created_at", "experiments", ["owner", "created_at"])
    op.create_index("ix_experiments_status_created_at", "experiments", ["status", "created_at"])

    op.create_table(
        "generations",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("size", sa.Integer(), nullable=False),
        sa.Column("evaluations", sa.Integer(), nullable=False),
        sa.Column("best", sa.Double(), nullable=True),
        sa.Column("mean", sa.Double(), nullable=True),
        sa.Column("min", sa.Double(), nullable=True),
        sa.Column("std", sa.Double(), nullable=True),
        sa.Column("started_at", UTC_DATETIME, nullable=False),
        sa.Column("finished_at", UTC_DATETIME, nullable=True),
        sa.Column("wall_s", sa.Double(), nullable=True),
        sa.CheckConstraint(
            "status IN ('pending', 'evaluating', 'complete')", name="ck_generations_status"
        ),
        sa.ForeignKeyConstraint(
            ["experiment_id"], ["experiments.id"], name="fk_generations_experiment_id_experiments"
        ),
        sa.PrimaryKeyConstraint("experiment_id", "generation", name="pk_generations"),
    )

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
        sa.ForeignKeyConstraint(
            ["experiment_id", "generation"],
            ["generations.experiment_id", "generations.generation"],
            name="fk_individuals_experiment_id_generation_generations",
        ),
        sa.PrimaryKeyConstraint("experiment_id", "generation", "index", name="pk_individuals"),
    )

    op.create_table(
        "evaluation_tasks",
        sa.Column("experiment_id", sa.String(length=64), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("batch", sa.Integer(), nullable=False),
        sa.Column("first_index", sa.Integer(), nullable=False),
        sa.Column("stop_index", sa.Integer(), nullable=False),
        sa.Column("state", sa.String(length=16), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("deadline", UTC_DATETIME, nullable=True),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("job_id", sa.String(length=200), nullable=True),
        sa.CheckConstraint(
            "state IN ('pending', 'dispatched', 'done')", name="ck_evaluation_tasks_state"
        ),
        sa.CheckConstraint(
            "first_index >= 0 AND stop_index > first_index",
            name="ck_evaluation_tasks_index_range",
        ),
        sa.ForeignKeyConstraint(
            ["experiment_id", "generation"],
            ["generations.experiment_id", "generations.generation"],
            name="fk_evaluation_tasks_experiment_id_generation_generations",
        ),
        sa.PrimaryKeyConstraint(
            "experiment_id", "generation", "batch", name="pk_evaluation_tasks"
        ),
    )
    op.create_index(
        "ix_evaluation_tasks_state_deadline", "evaluation_tasks", ["state", "deadline"]
    )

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


def downgrade() -> None:
    # Development only: the application never downgrades (nothing is ever deleted).
    op.drop_table("rejected_results")
    op.drop_index("ix_evaluation_tasks_state_deadline", table_name="evaluation_tasks")
    op.drop_table("evaluation_tasks")
    op.drop_table("individuals")
    op.drop_table("generations")
    op.drop_index("ix_experiments_status_created_at", table_name="experiments")
    op.drop_index("ix_experiments_owner_created_at", table_name="experiments")
    op.drop_index("ix_experiments_created_at", table_name="experiments")
    op.drop_table("experiments")
