"""provenance.json: what the computation of a study's report cost, kept across regenerations.

The file's top level is the record of the run of `umevo study paper` that evolved the
report's runs (its command, wall_s, the runs' busy time, the machine and library releases).
A later run of the command that evolved nothing (every run loaded from the kept runs in
``runs/``, or already completed on the server) only regenerates the report: it never
replaces that record, and appends its own entry to ``regenerations``. A run that evolved at
least one run is a computation again, and its record replaces the file.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

PROVENANCE = "provenance.json"
REGENERATIONS = "regenerations"


def _utc(text: str) -> dt.datetime:
    moment = dt.datetime.fromisoformat(text)
    return moment if moment.tzinfo else moment.replace(tzinfo=dt.UTC)


def evolved_since(results: Iterable[Any], since: dt.datetime) -> int:
    """How many of the runs (``started_at`` ISO times, as the server recorded them) started
    at or after ``since``: the runs this command evolved rather than loaded or picked up."""
    return sum(1 for r in results if r.started_at and _utc(r.started_at) >= since)


def read_record(path: Path) -> dict[str, Any] | None:
    """The record in ``path``, or None where there is none (or it is not a JSON object)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def write_provenance(out_dir: Path, entry: dict[str, Any], evolved: int) -> str:
    """Write ``entry`` (this command's record) to out_dir/provenance.json and say what was
    done: the record replaced when ``evolved`` runs were evolved now, else (a regeneration)
    the original kept with the entry appended to its ``regenerations``."""
    path = out_dir / PROVENANCE
    original = read_record(path)
    entry = entry | {"evolved_runs": evolved}
    if evolved or original is None:
        path.write_text(json.dumps(entry, indent=1) + "\n")
        return f"wrote {path}: this computation's record"
    regenerations = [*original.get(REGENERATIONS, []), entry]
    path.write_text(json.dumps(original | {REGENERATIONS: regenerations}, indent=1) + "\n")
    return (
        f"{path}: nothing was evolved, so the original computation's record is kept "
        f"(wall_s {original.get('wall_s')}, finished {original.get('finished_at')}) and this "
        f"regeneration is added as {REGENERATIONS}[{len(regenerations) - 1}]"
    )
