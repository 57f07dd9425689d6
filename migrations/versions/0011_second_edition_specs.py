"""second-edition specs: stored specs name the second edition's values the third edition changed

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-25 03:30:00

The third-edition model (docs/MODEL.md, "Third-edition model") changed the defaults of
``evaluation.charging`` (``at_rest`` -> ``at_rest_no_drain``), ``evaluation.task_credit``
(``own_motion`` -> ``own_motion_carried``) and ``behaviour.grazing_bias_max`` (0.05 -> 0.004,
the moving obstacles' path). Every spec the server has written is a full ``model_dump``, which
holds all three, so those keep their model unchanged. A stored spec that lacks one of them
(a partial text written by hand or by a tool) meant the second edition's value when it was
stored (0004 already gave the first edition's values to the specs from before the second
edition); reloading it would silently apply the third edition's, so a stored chromosome
would no longer replay to its stored fitness. This migration writes the second edition's
value of each of these fields a spec lacks; a field it holds keeps its value. Specs whose
text is not a JSON object, or whose ``evaluation`` or ``behaviour`` is not an object, are left
as they are. The text is rewritten canonically (sorted keys, compact), as
``server.storage.codec.to_json`` does; specs that need nothing are not rewritten.

Downgrade leaves the specs as they are, on purpose: the explicit values are the model those
experiments ran under, and code from before the third edition reads them as it always did.

Frozen history: the field names and the second edition's values are spelt out here
(``core.editions.second_edition_overrides()`` at the time), not imported.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0011"
down_revision: str | Sequence[str] | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

#: section -> field -> the second edition's value (core.editions.second_edition_overrides()).
SECOND_EDITION: dict[str, dict[str, Any]] = {
    "evaluation": {"charging": "at_rest", "task_credit": "own_motion"},
    "behaviour": {"grazing_bias_max": 0.05},
}
_BATCH = 500  # experiments updated per executemany


def second_edition_spec(text: str) -> str | None:
    """The spec text with the second edition's values of the fields it lacks, or None when
    it needs no change (it holds them all, or is not a JSON object of object sections)."""
    try:
        spec = json.loads(text)
    except ValueError:
        return None
    if not isinstance(spec, dict):
        return None
    sections = {name: spec.get(name, {}) for name in SECOND_EDITION}
    if any(not isinstance(section, dict) for section in sections.values()):
        return None
    missing = any(
        field not in sections[name] for name, fields in SECOND_EDITION.items() for field in fields
    )
    if not missing:
        return None
    for name, fields in SECOND_EDITION.items():
        spec[name] = {**fields, **sections[name]}  # the spec's own values win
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
        rewritten = second_edition_spec(text)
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
