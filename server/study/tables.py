"""The study report's tables of tests: one row per test of a family, with its interval,
statistic, p, Holm p, effect size and outcome (from `server.study.significance`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from core.study.plan import FAMILIES, combination_code
from server.study.markdown import num, pct, table
from server.study.verdicts import decided, interval_text, p_text

VALUE_LABEL = {"measure_i": "validation I", "measure_ii": "validation II", "survival": "survival"}


def _statistic(record: dict[str, Any]) -> str:
    symbol = "W+" if record["test"] == "Wilcoxon signed-rank" else "U"
    return f"{symbol} = {record['statistic']:g}"


def _n(record: dict[str, Any]) -> str:
    return str(record["n_a"]) if record["n_b"] == 1 else f"{record['n_a']} vs {record['n_b']}"


def _test_columns(record: dict[str, Any]) -> list[str]:
    return [
        _n(record),
        interval_text(record["difference"], unit="%" if record["value"] == "survival" else ""),
        _statistic(record),
        p_text(record["p"]).removeprefix("p = "),
        p_text(record["p_holm"]).removeprefix("p = "),
        f"{record['effect']:+.2f}",
        decided(record),
    ]


TEST_HEADER = [
    "n",
    "median difference [95 % CI]",
    "statistic",
    "p",
    "Holm p",
    "effect",
    "outcome",
]


def tests_table(
    records: list[dict[str, Any]],
    intervals: dict[str, Any],
    label: Callable[[dict[str, Any]], str],
) -> str:
    """Evolved `config` against a fixed baseline or another configuration, one row per test."""
    rows = []
    for r in records:
        mean = intervals.get(r["config"], {}).get(r["value"])
        against = (
            r["against"]
            if r.get("reference") is None
            else (f"{r['against']} ({num(r['reference'])})")
        )
        rows.append(
            [
                label(r),
                VALUE_LABEL[r["value"]],
                interval_text(mean, unit="%" if r["value"] == "survival" else "") if mean else "-",
                against,
                *_test_columns(r),
            ]
        )
    return table(["evolved", "on", "mean [95 % CI]", "against", *TEST_HEADER], rows)


def generality_table(data: dict[str, Any], records: dict[str, dict[str, Any]]) -> str:
    """Per combination: validation with its interval, shares, and its test against hand-coded."""
    intervals = data["statistics"]["intervals"]
    rows = []
    for config in data["generality"]:
        c = data["configs"][config]
        share = c["family_share"]
        record = records.get(config)
        rows.append(
            [
                f"`{combination_code(tuple(c['behaviours']))}`",
                interval_text(intervals[config]["measure_i"], unit=""),
                num(c["hand_coded"]["measure_i"]),
                interval_text(intervals[config]["survival"], unit="%"),
                " / ".join(pct(share[f]) for f in FAMILIES),
                *(_test_columns(record) if record else ["-"] * len(TEST_HEADER)),
            ]
        )
    return table(
        [
            "combination",
            "validation I [95 % CI]",
            "hand-coded",
            "survival [95 % CI]",
            "wander / avoid / charge / scout",
            *TEST_HEADER,
        ],
        rows,
    )


def factorial_table(records: list[dict[str, Any]]) -> str:
    rows = [
        [
            r["factor"],
            num(r["mean_level_1"]),
            num(r["mean_level_2"]),
            interval_text(r["mean_effect"], unit=""),
            str(r["pairs"]),
            _statistic(r),
            p_text(r["p"]).removeprefix("p = "),
            p_text(r["p_holm"]).removeprefix("p = "),
            f"{r['effect']:+.2f}",
            decided(r),
        ]
        for r in records
    ]
    return table(
        [
            "behaviour",
            "mean with x.1",
            "mean with x.2",
            "effect of x.2 [95 % CI]",
            "pairs",
            "statistic",
            "p",
            "Holm p",
            "rank-biserial r",
            "outcome",
        ],
        rows,
    )


def generic_table(rows: list[dict[str, Any]]) -> str:
    """A list of flat records as a table, columns in the first record's order."""
    header = list(rows[0])
    for row in rows[1:]:
        header += [k for k in row if k not in header]

    def cell(value: Any) -> str:
        if isinstance(value, float):
            return num(value, 3)
        if isinstance(value, list | tuple):
            return ", ".join(cell(v) for v in value)
        if isinstance(value, dict):
            return "; ".join(f"{k} {cell(v)}" for k, v in value.items())
        return "-" if value is None else str(value)

    return table(header, [[cell(row.get(k)) for k in header] for row in rows])
