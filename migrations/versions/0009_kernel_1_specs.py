"""kernel-1 specs: stored specs from before `evaluation.kernel` name the kernel they ran on

Revision ID: 0009
Revises: 0007
Create Date: 2026-12-25 00:00:00

Kernel 2 (robots in SIMD lanes, docs/PERFORMANCE.md) agrees with kernel 1 to rounding, not
bit for bit, and is the default of ``evaluation.kernel``. A spec stored before the field
existed has no ``evaluation.kernel``; reloading it would evaluate it with kernel 2, so a
stored chromosome would no longer replay to its stored fitness exactly. This migration writes
``kernel: 1`` into every such spec; a spec that holds the field keeps it. Specs whose text is
not a JSON object, or whose ``evaluation`` is not an object, are left as they are. The text
is rewritten canonically (sorted keys, compact), as ``server.storage.codec.to_json`` does.

Downgrade leaves the specs as they are, on purpose: code from before the field refuses it
(``extra="forbid"``: the API answers 409 "no longer validates on this server version")
instead of evaluating anything with the wrong kernel.

Frozen history: the field's name and value are spelt out here, not imported.
"""

from __future__ import annotations

import json
from typing import Sequence, Union

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0009"
down_revision: Union[str, Sequence[str], None] = "0007"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

KERNEL_BEFORE_THE_FIELD = 1
_BATCH = 500  # experiments updated per executemany


def kernel_1_spec(text: str) -> str | None:
    """The spec text with ``evaluation.kernel: 1`` added, or None when the spec needs no
    change (it names a kernel, or is not a JSON object whose evaluation is an object)."""
    try:
        spec = json.loads(text)
    except ValueError:
        return None
    if not isinstance(spec, dict):
        return None
    evaluation = spec.get("evaluation", {})
    if not isinstance(evaluation, dict) or "kernel" in evaluation:
        return None
    spec["evaluation"] = {**evaluation, "kernel": KERNEL_BEFORE_THE_FIELD}
    return json.dumps(spec, sort_keys=True, separators=(",", ":"), allow_nan=False)


def upgrade() -> None:
    connection = op.get_bind()
    experiments = sa.table("experiments", sa.column("id", sa.String), sa.column("spec", sa.Text))
    store = (
        sa.update(experiments)
        .where(experiments.c.id == sa.bindparam("b_id"))
        .values(spec=sa.bindparam("b_spec"))
    )
    rows = connection.execute(sa.select(experiments.c.id, experiments.c.spec)).all()
    pending: list[dict[str, str]] = []
    for experiment_id, text in rows:
        rewritten = kernel_1_spec(text)
        if rewritten is not None:
            pending.append({"b_id": experiment_id, "b_spec": rewritten})
        if len(pending) >= _BATCH:
            connection.execute(store, pending)
            pending = []
    if pending:
        connection.execute(store, pending)


def downgrade() -> None:
    # Deliberately nothing: see the module docstring.
    pass
