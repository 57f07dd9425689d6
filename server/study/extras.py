"""Sections of the report that only some studies have (the tuning study, the seeded GA, the
selection of the reported organiser): rendered from data.json when present, skipped when not.

Their data come from `server.study.numbers`; each is shown as data.json holds it (tables of
its records, its scalar facts as a list), so a new field appears without a change here.
"""

from __future__ import annotations

from typing import Any

from server.study.markdown import num
from server.study.tables import generic_table

SECTIONS = (
    ("tuning", "Tuning study: the GA's unpublished choices, chosen on tuning environments"),
    ("seeded", "Can the search reach the designer? The GA seeded with the hand-coded organiser"),
    ("selection", "Selection of the reported organiser (against the winner's curse)"),
)


def _is_records(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _flat(value: Any) -> str:
    if isinstance(value, float):
        return num(value, 3)
    if isinstance(value, dict):
        return "; ".join(f"{k} {_flat(v)}" for k, v in value.items())
    if isinstance(value, list):
        return ", ".join(_flat(v) for v in value)
    return str(value)


def render_section(title: str, value: Any) -> str:
    """One section: records as tables, other fields as a list, nested mappings as subsections."""
    parts = [f"## {title}\n"]
    if _is_records(value):
        parts.append(generic_table(value) + "\n")
    elif isinstance(value, dict):
        facts = []
        for key, item in value.items():
            if _is_records(item):
                parts.append(f"**{key}**\n")
                parts.append(generic_table(item) + "\n")
            elif isinstance(item, str) and key in ("note", "text", "summary"):
                parts.append(item + "\n")
            else:
                facts.append(f"- {key}: {_flat(item)}")
        if facts:
            parts.append("\n".join(facts) + "\n")
    else:
        parts.append(_flat(value) + "\n")
    return "\n".join(parts)


def extra_sections(data: dict[str, Any]) -> list[str]:
    return [render_section(title, data[key]) for key, title in SECTIONS if data.get(key)]
