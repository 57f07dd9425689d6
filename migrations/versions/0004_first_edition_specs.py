"""first-edition specs: stored specs from before the second-edition model say so explicitly

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 12:15:00

The second-edition model (docs/MODEL.md) added spec fields whose defaults are the new model:
``evaluation.charging``, ``evaluation.task_credit``, ``behaviour.drunkard_clock``, and changed
the default ``behaviour.drunkard_run_min_s``/``max_s`` from 1.0/4.0 to 0.5/2.0. A spec
stored before it has no ``evaluation.charging`` (every spec written since is a full
``model_dump``, which has it), and reloading it would silently apply the new model, so a
stored chromosome would no longer replay to its stored fitness. This migration writes the
first edition's value into every such spec for each of those fields it lacks; a field the
spec already holds (a user's explicit run time, or the 1.0/4.0 an old full dump carries)
keeps its value. Specs that already have ``evaluation.charging``, or whose text is not a JSON
object with object sections, are left as they are. The text is rewritten canonically
(sorted keys, compact), as ``server.storage.codec.to_json`` writes it.

Downgrade leaves the specs as they are, on purpose: removing the fields again would make
the code that runs at 0003 with the second-edition model (main between 40cda47 and this
migration) evaluate these experiments under the new model, which is the bug this fixes.
Code older than the second-edition model refuses the explicit fields (``extra="forbid"``:
the API answers 409 "no longer validates on this server version") instead of evaluating
anything wrongly. So a downgrade changes no model and loses nothing.

Frozen history: the field names and the first edition's values are spelt out here
(``core.editions.first_edition_overrides()`` at the time), not imported.
"""

from __future__ import annotations

import json
from typing import Any, Sequence, Union

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0004"
down_revision: Union[str, Sequence[str], None] = "0003"
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

#: section -> field -> the first edition's value (core.editions.first_edition_overrides()).
FIRST_EDITION: dict[str, dict[str, Any]] = {
    "evaluation": {"charging": "while_moving", "task_credit": "path"},
    "behaviour": {
        "drunkard_clock": "per_activation",
        "drunkard_run_min_s": 1.0,
        "drunkard_run_max_s": 4.0,
    },
}
_BATCH = 500  # experiments updated per executemany


def first_edition_spec(text: str) -> str | None:
    """The spec text with the first edition's missing fields filled in, or None when the spec
    needs no change (it has ``evaluation.charging``, or is not a JSON object of sections)."""
    try:
        spec = json.loads(text)
    except ValueError:
        return None
    if not isinstance(spec, dict):
        return None
    sections = {name: spec.get(name, {}) for name in FIRST_EDITION}
    if any(not isinstance(section, dict) for section in sections.values()):
        return None
    if "charging" in sections["evaluation"]:
        return None
    for name, fields in FIRST_EDITION.items():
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
        rewritten = first_edition_spec(text)
        if rewritten is not None:
            pending.append({"b_id": experiment_id, "b_spec": rewritten})
        if len(pending) >= _BATCH:
            connection.execute(store, pending)
            pending = []
    if pending:
        connection.execute(store, pending)


def downgrade() -> None:
    # Deliberately nothing: see the module docstring (the explicit fields keep the first
    # edition's model under any code that reads them, and older code refuses them).
    pass
