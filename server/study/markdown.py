"""Markdown building blocks of the study report: numbers, percentages and tables as text."""

from __future__ import annotations


def num(value: float | None, digits: int = 2) -> str:
    """value to `digits` places; "-" for None or NaN; never "-0.00"."""
    if value is None or value != value:
        return "-"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def pct(value: float) -> str:
    return f"{100 * value:.0f} %"


def mean_sd(stats: dict[str, float], digits: int = 2) -> str:
    return f"{stats['mean']:.{digits}f} ± {stats['sd']:.{digits}f}"


def pct_mean_sd(stats: dict[str, float]) -> str:
    return f"{100 * stats['mean']:.0f} ± {100 * stats['sd']:.0f} %"


def generations(values: list[int | None], limit: int) -> str:
    reached = [v for v in values if v is not None]
    if not reached:
        return f"not reached in {limit}"
    text = f"{sorted(reached)[len(reached) // 2]}"
    return text if len(reached) == len(values) else f"{text} ({len(reached)}/{len(values)} runs)"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)
