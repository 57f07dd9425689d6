"""The report's headroom section, Results paragraph and Conclusion sentence, from data.json's
`oracle` alone (server/study/oracle.py): each comparison with its test and Holm p, each share
of the headroom with its bootstrap interval, and the reference named for what it is."""

from __future__ import annotations

from typing import Any

from core.study.statistics import ALPHA
from server.study.markdown import num, pct, table
from server.study.oracle import ARMS
from server.study.verdicts import p_text

NONE = "no detectable difference"
CAVEAT = (
    "The oracle is a greedy look-ahead, not a proof of a bound: it knows the obstacles' "
    "future and every {every} steps runs the first behaviour of the best plan of at most one "
    "switch over {horizon} s, so a longer horizon with a richer plan class, or a search over "
    "switching sequences, can only raise it; every share of the headroom below is relative "
    "to this reference."
)


def ordered_arms(o: dict[str, Any]) -> list[dict[str, Any]]:
    """The arms in the study's order (data.json sorts its keys)."""
    known = [a.name for a in ARMS if a.name in o["arms"]]
    return [o["arms"][k] for k in known + sorted(set(o["arms"]) - set(known))]


def _caveat(o: dict[str, Any]) -> str:
    s = o["settings"]
    return CAVEAT.format(every=s["every"], horizon=num(s["horizon_s"], 1))


def _interval(estimate: float | None, low: float | None, high: float | None) -> str:
    if estimate is None:
        return "-"
    if low is None or high is None:
        return pct(estimate)
    return f"{pct(estimate)} [{pct(low)}, {pct(high)}]"


def _closed(gap: dict[str, Any]) -> str:
    return _interval(gap["closed"], gap["low"], gap["high"])


def _half_p(gap: dict[str, Any]) -> str:
    if gap.get("p_at_least_half") is None:
        return "-"
    return f"{p_text(gap['p_at_least_half'])}, Holm {p_text(gap['p_at_least_half_holm'])}"


def _test(c: dict[str, Any]) -> str:
    return (
        f"paired bootstrap over {c['seeds']} seeds x {c['episodes']} episodes: "
        f"{num(c['estimate'])} m [{num(c['low'])}, {num(c['high'])}], "
        f"{p_text(c['p_two_sided'])}, Holm {p_text(c['p_holm'])}"
    )


def _clause(c: dict[str, Any], a: str, b: str) -> str:
    if c["seeds"] >= 2 and c["p_holm"] < ALPHA:
        word = "higher" if c["estimate"] > 0 else "lower"
        return f"{a} score {word} than {b} ({_test(c)})"
    return f"{NONE} between {a} and {b} ({_test(c)})"


def oracle_section(data: dict[str, Any]) -> str:
    o = data.get("oracle")
    if not o:
        return ""
    rows, tests = [], []
    for arm in ordered_arms(o):
        g = arm["gap"]
        rows.append(
            [
                arm["label"],
                num(arm["oracle"]["measure_i"]),
                num(arm["evolved"]["measure_i"]),
                num(arm["hand_coded"]["measure_i"]),
                f"{num(g['headroom_m'])} [{num(g['headroom_low'])}, {num(g['headroom_high'])}]",
                _closed(g),
                _half_p(g),
                f"{pct(arm['oracle']['survival'])} / {pct(arm['evolved']['survival'])} / "
                f"{pct(arm['hand_coded']['survival'])}",
            ]
        )
        for c in arm["comparisons"]:
            tests.append(
                [
                    arm["label"],
                    c["difference"],
                    f"{num(c['estimate'])} [{num(c['low'])}, {num(c['high'])}]",
                    p_text(c["p_two_sided"]),
                    p_text(c["p_holm"]),
                ]
            )
    borrowed = [a["label"] for a in ordered_arms(o) if not a["own_runs"]]
    note = (
        " In "
        + " and ".join(borrowed)
        + " the evolved organisers are the quartet's (basic/I), which did not evolve there."
        if borrowed
        else ""
    )
    return "\n".join(
        [
            "## The headroom: oracle, evolved and hand-coded organisers\n",
            f"Each arm's oracle, evolved organisers and re-tuned hand-coded organiser on the same "
            f"{o['episodes']} broader-validation episodes (measure I, start poses drawn per "
            "episode). Closed: the share of the headroom (oracle - hand-coded) the evolved "
            "organisers close, "
            f"with its 95 % interval (crossed bootstrap over seeds and episodes); the last test "
            f"is one-sided, that it is at least {pct(o['half'])}, Holm across the arms."
            + note
            + " "
            + _caveat(o)
            + "\n",
            "![headroom](figures/headroom.png)\n",
            table(
                [
                    "arm",
                    "oracle (m)",
                    "evolved (m)",
                    "re-tuned (m)",
                    "headroom (m)",
                    "closed",
                    f"at least {pct(o['half'])}",
                    "survival: oracle / evolved / re-tuned",
                ],
                rows,
            ),
            "",
            "The comparisons (paired bootstrap over seeds and episodes, two-sided; Holm across "
            "the table):\n",
            table(["arm", "difference", "estimate (m)", "p", "Holm p"], tests),
            "",
        ]
    )


def _arm_sentence(arm: dict[str, Any]) -> str:
    g = arm["gap"]
    to_hand, to_oracle = arm["comparisons"]
    head = (
        f"In {arm['label']} the oracle travels {num(arm['oracle']['measure_i'])} m, the evolved "
        f"organisers {num(arm['evolved']['measure_i'])} m and the re-tuned hand-coded organiser "
        f"{num(arm['hand_coded']['measure_i'])} m"
    )
    if g["closed"] is None:
        share = "; the oracle does not score above the hand-coded organiser here, so there is "
        share += "no headroom to close"
    else:
        below = "; negative: below the hand-coded organiser" if g["closed"] < 0 else ""
        share = (
            f"; the evolved organisers close {_closed(g)} of the "
            f"{num(g['headroom_m'])} m headroom (at least half: {_half_p(g)}{below})"
        )
    return (
        head
        + share
        + "; "
        + _clause(to_hand, "the evolved organisers", "the hand-coded organiser")
        + "; "
        + _clause(to_oracle, "they", "the oracle")
        + "."
    )


def oracle_results(data: dict[str, Any]) -> str:
    """The Results paragraph on the headroom ('' without `oracle`)."""
    o = data.get("oracle")
    if not o:
        return ""
    sentences = " ".join(_arm_sentence(a) for a in ordered_arms(o))
    sources = gap_sources_sentence(data)
    return (
        "**Headroom.** "
        + sentences
        + (" " + sources if sources else "")
        + " "
        + _caveat(o).replace(" below ", " here ")
    )


def _half_decided(gap: dict[str, Any]) -> bool:
    p = gap.get("p_at_least_half_holm")
    return p is not None and p < ALPHA


def half_arms(data: dict[str, Any]) -> list[str]:
    """The arms in which the evolved organisers close at least half of the headroom (one-sided
    bootstrap, Holm p < ALPHA)."""
    o = data.get("oracle")
    return [a["label"] for a in ordered_arms(o) if _half_decided(a["gap"])] if o else []


def oracle_conclusion(data: dict[str, Any]) -> str:
    """The Conclusion's sentences on the headroom ('' without `oracle`)."""
    o = data.get("oracle")
    if not o:
        return ""
    arms = ordered_arms(o)
    shares = "; ".join(
        f"in {a['label']} {_closed(a['gap'])} (at least half: {_half_p(a['gap'])})" for a in arms
    )
    half = half_arms(data)
    text = (
        "Of the headroom to the oracle (a greedy look-ahead, not a bound), the evolved "
        f"organisers close: {shares} (crossed bootstrap intervals; one-sided bootstrap tests "
        "that the share is at least half, Holm across the arms). "
    )
    if half:
        text += (
            f"They close at least half of it in {len(half)} of {len(arms)} arms ("
            + ", ".join(half)
            + f"; one-sided bootstrap, Holm p < {ALPHA:g})."
        )
    else:
        text += (
            f"In none of the {len(arms)} arms do they close at least half of it with Holm p < "
            f"{ALPHA:g} (one-sided bootstrap)."
        )
    return text


SOURCE_WORDS = {
    "search": "search {value} (re-tuned hand-coded - evolved in the quartet: the re-tuned rule "
    "is a chromosome of the evolved organisers' own layout, so the function class holds it and "
    "the shortfall to it is what the search did not find)",
    "environment": "environment {value} (the headroom in the quartet minus the headroom "
    "without moving obstacles: what the moving obstacles add)",
    "function_class": "function class {value} (the headroom without moving obstacles: what a "
    "reactive rule of these sensors and behaviours misses against the look-ahead where nothing "
    "moves; an upper estimate, since the rule was re-tuned with moving obstacles)",
}
SOURCE_NAMES = {
    "search": "search",
    "environment": "environment",
    "function_class": "function class",
}


def _part_value(part: dict[str, Any]) -> str:
    return (
        f"{num(part['estimate'])} m [{num(part['low'])}, {num(part['high'])}], "
        f"{p_text(part['p_two_sided'])}, Holm {p_text(part['p_holm'])}"
    )


def gap_sources_sentence(data: dict[str, Any]) -> str:
    """Where the quartet's gap to the oracle lies, from data.json `oracle.gap_sources` ('' if
    absent): each part with its paired bootstrap, and which parts are detectably positive."""
    g = (data.get("oracle") or {}).get("gap_sources")
    if not g:
        return ""
    parts = g["parts"]
    names = [n for n in SOURCE_WORDS if n in parts]
    text = (
        f"Where the quartet's gap to the oracle ({num(g['gap_m'])} m, oracle - evolved) lies, "
        "in three parts that sum to it (paired bootstrap over seeds and episodes, two-sided, "
        "Holm across the parts): "
        + "; ".join(SOURCE_WORDS[n].format(value=_part_value(parts[n])) for n in names)
        + "."
    )
    positive = [SOURCE_NAMES[n] for n in names if _positive(parts[n])]
    negative = [SOURCE_NAMES[n] for n in names if _negative(parts[n])]
    if positive:
        text += f" The gap lies detectably in {_and(positive)} (Holm p < {ALPHA:g})"
    else:
        text += " No part of the gap differs detectably from 0"
    text += f"; {_and(negative)} detectably below 0, narrowing the gap." if negative else "."
    blind = parts.get("blindness")
    if blind:
        text += (
            " With obstacles that also avoid robots, the headroom shrinks by "
            f"{_part_value(blind)}"
            + (
                ": that much of the moving obstacles' danger is their blindness to the robot."
                if _positive(blind)
                else f": {NONE} from the obstacles' blindness to the robot."
            )
        )
    return text


def _and(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _positive(part: dict[str, Any]) -> bool:
    return part["p_holm"] < ALPHA and part["estimate"] > 0


def _negative(part: dict[str, Any]) -> bool:
    return part["p_holm"] < ALPHA and part["estimate"] < 0
