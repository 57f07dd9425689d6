"""The model's editions: the spec fields that restore the first or the second edition's model.

The third edition's model is the default (docs/MODEL.md, "Third-edition model"); a spec with
`second_edition_overrides()` merged into it evaluates exactly as the second edition did, one
with `first_edition_overrides()` as the first did, so the study plan can regenerate any
edition from specs (`edition_overrides(edition)`).
"""

from __future__ import annotations

from typing import Any

from core.spec import ExperimentSpec

#: The editions of the model, oldest first; the last is the default.
EDITIONS: tuple[int, ...] = (1, 2, 3)


def second_edition_overrides() -> dict[str, dict[str, Any]]:
    """Nested spec fields (section -> field -> value) of the second edition's model: the
    values the third edition changed."""
    return {
        "evaluation": {"charging": "at_rest", "task_credit": "own_motion"},
        "behaviour": {"grazing_bias_max": 0.05},
    }


def first_edition_overrides() -> dict[str, dict[str, Any]]:
    """Nested spec fields (section -> field -> value) of the first edition's model."""
    return merge_overrides(
        second_edition_overrides(),
        {
            "evaluation": {"charging": "while_moving", "task_credit": "path"},
            "behaviour": {
                "drunkard_clock": "per_activation",
                "drunkard_run_min_s": 1.0,
                "drunkard_run_max_s": 4.0,
            },
        },
    )


def edition_overrides(edition: int) -> dict[str, dict[str, Any]]:
    """The overrides that give a spec the model of `edition` (1, 2 or 3; 3, the default,
    needs none)."""
    if edition not in EDITIONS:
        raise ValueError(f"edition={edition!r} is not one of {list(EDITIONS)}; pick one of them")
    if edition == 1:
        return first_edition_overrides()
    if edition == 2:
        return second_edition_overrides()
    return {}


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


def with_edition(spec: ExperimentSpec, edition: int) -> ExperimentSpec:
    """The same spec with the model of `edition`."""
    data = spec.model_dump(mode="json")
    return ExperimentSpec.model_validate(merge_overrides(data, edition_overrides(edition)))


def first_edition(spec: ExperimentSpec) -> ExperimentSpec:
    """The same spec with the first edition's model."""
    return with_edition(spec, 1)


def second_edition(spec: ExperimentSpec) -> ExperimentSpec:
    """The same spec with the second edition's model."""
    return with_edition(spec, 2)
