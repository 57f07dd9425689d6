"""The third edition's generality family in the report: each combination's evolved organisers
against its own re-tuned baseline (data.json `generality_tests`), the table, the sentence of the
test the budget names, and each combination's outcome with its test."""

from __future__ import annotations

from typing import Any

from core.study.statistics import ALPHA
from server.study.markdown import num, table
from server.study.verdicts import p_text

NONE = "no detectable difference"


def generality_section(data: dict[str, Any]) -> str:
    g = data.get("generality_tests")
    if not g:
        return ""
    rows = []
    for config, r in g["combinations"].items():
        w = r["signed_rank"]
        rows.append(
            [
                config.split("/")[-1],
                num(r["evolved_mean"]),
                num(r["baseline_mean"]),
                f"{num(r['bootstrap']['estimate'])} [{num(r['bootstrap']['low'])}, "
                f"{num(r['bootstrap']['high'])}]",
                p_text(w["p"]),
                p_text(r["p_holm"]),
                r["verdict"],
            ]
        )
    design = g["design"]
    return "\n".join(
        [
            "## Each combination against its own re-tuned baseline\n",
            f"The family's test, named before the run: **{g['family']}** ({design['test']}, "
            f"{design['n']} differences per test, {design['family_size']} test(s); the smallest "
            f"p after Holm it can reach is {design['smallest_holm_p']:.3g}, so it "
            f"{'can' if design['can_decide'] else 'cannot'} decide at {ALPHA:g}). Per "
            "combination: evolved minus baseline on the same validation episodes (paired "
            "bootstrap), the signed-rank test of the per-seed differences and its Holm p "
            "across the combinations.\n",
            table(
                [
                    "combination",
                    "evolved (m)",
                    "re-tuned (m)",
                    "difference (m)",
                    "signed-rank",
                    "Holm",
                    "bootstrap verdict",
                ],
                rows,
            ),
            "",
            generality_sentence(data) + "\n",
        ]
    )


def _short(config: str) -> str:
    return config.split("/")[-1]


def generality_sentence(data: dict[str, Any]) -> str:
    g = data.get("generality_tests")
    if not g:
        return ""
    if g["family"] == "pooled":
        p = g["pooled"]
        if p is None:
            return ""
        direction = "higher" if p["effect"] > 0 else "lower"
        clause = (
            f"the evolved organisers score {direction} than their combinations' re-tuned baselines"
            if p["p"] < ALPHA
            else f"{NONE} between the evolved organisers and their combinations' re-tuned baselines"
        )
        d = p["difference"]
        return (
            f"Pooled over all {p['n_a']} generality runs (the test this budget names), "
            f"{clause} (Wilcoxon signed-rank W+ = {p['statistic']:g}, {p_text(p['p'])}, "
            f"rank-biserial r = {p['effect']:+.2f}, median difference {num(d['estimate'])} m "
            f"[{num(d['low'])}, {num(d['high'])}]); per combination the table's tests are "
            "descriptive."
        )
    return "Per combination (the test this budget names): " + _per_combination(g) + "."


def _per_combination(g: dict[str, Any]) -> str:
    """Each combination's outcome of its signed-rank test, Holm across the combinations."""
    rows = g["combinations"]
    higher = [c for c, r in rows.items() if r["p_holm"] < ALPHA and r["signed_rank"]["effect"] > 0]
    lower = [c for c, r in rows.items() if r["p_holm"] < ALPHA and r["signed_rank"]["effect"] < 0]
    rest = [c for c in rows if c not in higher and c not in lower]
    clauses = []
    for names, what in (
        (higher, "the evolved organisers beat their re-tuned baseline"),
        (lower, "they score lower than it"),
    ):
        if names:
            clauses.append(
                f"{what} in {len(names)} of {len(rows)} combinations ("
                + ", ".join(_short(c) for c in names)
                + f"; largest Holm {p_text(max(rows[c]['p_holm'] for c in names))})"
            )
    if rest:
        where = f"the other {len(rest)}" if clauses else f"any of the {len(rest)} combinations"
        clauses.append(
            f"there is {NONE} in {where} ("
            + ", ".join(_short(c) for c in rest)
            + f"; smallest Holm {p_text(min(rows[c]['p_holm'] for c in rest))})"
        )
    return (
        "Wilcoxon signed-rank on each combination's per-seed differences, evolved minus its "
        "re-tuned baseline, Holm across the combinations (estimates and paired-bootstrap "
        "intervals in the table): " + "; ".join(clauses)
    )


def generality_conclusion(data: dict[str, Any]) -> str:
    """The named family test, and for each combination whether evolved beats its baseline."""
    g = data.get("generality_tests")
    if not g:
        return ""
    head = generality_sentence(data)
    if g["family"] != "pooled":
        return head
    return head + " Per combination (descriptive): " + _per_combination(g) + "."
