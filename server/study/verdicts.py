"""Sentences chosen by a test's outcome: a comparison is written only as its test decided.

`verdict(record, ...)` is the one place a comparison becomes words. Its outcome is recomputed
from the record's Holm-corrected p-value and effect (never taken from a flag), so no sentence
can claim a difference whose test failed, and every sentence names its test and p-values.
"""

from __future__ import annotations

import math
from typing import Any

from core.study.statistics import ALPHA
from server.study.markdown import num
from server.study.significance import outcome

HIGHER, LOWER, NONE = "higher", "lower", "no detectable difference"
UNITS = {"survival": "%"}  # values that are shares; the others are metres


def p_text(p: float) -> str:
    return "p < 0.001" if p < 0.001 else f"p = {p:.2g}" if p < 0.01 else f"p = {p:.3g}"


def smallest_p(record: dict[str, Any]) -> float:
    """The smallest two-sided p its exact test could give with these sample sizes."""
    if record["test"] == "Wilcoxon signed-rank":
        return float(2.0 ** (1 - record["n_a"]))
    return 2.0 / math.comb(record["n_a"] + record["n_b"], record["n_a"])


def test_text(record: dict[str, Any], holm: bool = True) -> str:
    """E.g. "Wilcoxon signed-rank W+ = 55, n = 10, p = 0.002, Holm p = 0.008"."""
    if record["test"] == "Wilcoxon signed-rank":
        head = f"Wilcoxon signed-rank W+ = {record['statistic']:g}, n = {record['n_a']}"
    else:
        head = f"Mann-Whitney U = {record['statistic']:g}, n = {record['n_a']} vs {record['n_b']}"
    text = f"{head}, {p_text(record['p'])}"
    if holm and "p_holm" in record:
        text += f", Holm {p_text(record['p_holm'])}"
    return text + f", {record['effect_name']} = {record['effect']:+.2f}"


def interval_text(interval: dict[str, float], digits: int = 2, unit: str = " m") -> str:
    """E.g. "10.4 m [8.1, 12.0]" (the bootstrap 95 % interval; "-" bounds where undefined);
    unit "%" gives a share in percent: "37 % [24, 45]"."""
    if unit == "%":
        low, high = (num(100 * interval[k], 0) for k in ("low", "high"))
        return f"{num(100 * interval['estimate'], 0)} % [{low}, {high}]"
    return (
        f"{num(interval['estimate'], digits)}{unit} "
        f"[{num(interval['low'], digits)}, {num(interval['high'], digits)}]"
    )


def decided(record: dict[str, Any]) -> str:
    """HIGHER, LOWER or NONE, from the record's Holm p-value (or p) and effect."""
    return outcome(record.get("p_holm", record["p"]), record["effect"])


def verdict(record: dict[str, Any], a: str, b: str, what: str) -> str:
    """A clause comparing a with b on `what`, as the test decided, with the test in brackets."""
    result = decided(record)
    difference = interval_text(record["difference"], unit=UNITS.get(record["value"], " m"))
    test = f"({test_text(record)}; median difference {difference})"
    if result == HIGHER:
        return f"{a} score higher than {b} on {what} {test}"
    if result == LOWER:
        return f"{a} score lower than {b} on {what} {test}"
    return f"no detectable difference between {a} and {b} on {what} {test}"


def power_note(records: list[dict[str, Any]]) -> str:
    """A sentence when no test of the family could have reached ALPHA after Holm's correction."""
    if not records:
        return ""
    best = min(smallest_p(r) for r in records) * len(records)
    if best < ALPHA:
        return ""
    n = sorted({r["n_a"] for r in records})
    seeds = " or ".join(str(k) for k in n)
    return (
        f"With {seeds} value{'s' if n != [1] else ''} per test and {len(records)} "
        f"test{'s' if len(records) != 1 else ''} in this family, no test could "
        f"have reached p < {ALPHA:g} after Holm's correction (the smallest p an exact test can "
        f"give here is {min(smallest_p(r) for r in records):.3g}): these rows say nothing "
        "either way, and more seeds are needed."
    )


def tally(records: list[dict[str, Any]]) -> dict[str, int]:
    """How many records of a family came out HIGHER, LOWER and NONE."""
    counts = {HIGHER: 0, LOWER: 0, NONE: 0}
    for r in records:
        counts[decided(r)] += 1
    return counts
