"""The one table of behaviour colours: the arena replay, the timeline (behaviour bands,
utilities and each behaviour's abstract variable) and the dashboard (static/behaviours.js,
kept equal by a test) all colour behaviour B with BEHAVIOUR_COLOURS[B]."""

from __future__ import annotations

from core.behaviours.registry import BEHAVIOURS

# One fixed colour per behaviour code, hue by family.
BEHAVIOUR_COLOURS: dict[str, str] = {
    "B1.1": "#1f77b4",
    "B1.2": "#6baed6",
    "B2.1": "#d62728",
    "B2.2": "#ff7f0e",
    "B2.3": "#8c564b",
    "B3.1": "#2ca02c",
    "B3.2": "#98df8a",
    "B4.1": "#9467bd",
    "B4.2": "#c5b0d5",
}


def behaviour_colour(code: str) -> str:
    """The colour of behaviour `code` (e.g. "B2.1") in every figure."""
    return BEHAVIOUR_COLOURS[code]


def behaviour_label(code: str) -> str:
    """E.g. "B2.1 rotate away and stop"."""
    return f"{code} {BEHAVIOURS[code].name}"
