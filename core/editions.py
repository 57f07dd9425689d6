"""The model's editions: the spec fields that restore the first edition's model.

The second edition's model is the default (docs/MODEL.md, "Second-edition model"); a spec
with `first_edition_overrides()` merged into it evaluates exactly as the first edition did,
so the study plan can regenerate either edition from specs.
"""

from __future__ import annotations

from typing import Any

from core.spec import ExperimentSpec


def first_edition_overrides() -> dict[str, dict[str, Any]]:
    """Nested spec fields (section -> field -> value) of the first edition's model."""
    return {
        "evaluation": {"charging": "while_moving", "task_credit": "path"},
        "behaviour": {
            "drunkard_clock": "per_activation",
            "drunkard_run_min_s": 1.0,
            "drunkard_run_max_s": 4.0,
        },
    }


def merge_overrides(spec: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of a spec's dict with overrides merged in, section by section (nested dicts
    merge, any other value replaces)."""
    out = dict(spec)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_overrides(out[key], value)
        else:
            out[key] = value
    return out


def first_edition(spec: ExperimentSpec) -> ExperimentSpec:
    """The same spec with the first edition's model."""
    data = spec.model_dump(mode="json")
    return ExperimentSpec.model_validate(merge_overrides(data, first_edition_overrides()))
