"""Results and Conclusion of the study report, derived from the tests' outcomes.

Every sentence comparing two things is a `verdict` (its test and p-values inside), or a tally
of verdicts; descriptive sentences (shares of time, survival) compare nothing. A family of
tests that a study did not produce writes no sentence.
"""

from __future__ import annotations

from typing import Any

from server.study.deaths import deaths_conclusion, deaths_text
from server.study.markdown import num, pct
from server.study.prose import USED, main_cause
from server.study.verdicts import (
    HIGHER,
    LOWER,
    NONE,
    decided,
    interval_text,
    power_note,
    tally,
    test_text,
    verdict,
)

FAMILY_NAMES = {"B1": "wander", "B2": "avoid", "B3": "charge", "B4": "scout"}
EVOLVED = "the evolved organisers"


def _listed(words: list[str]) -> str:
    return ", ".join(words[:-1]) + " and " + words[-1] if len(words) > 1 else words[0]


def sentence(clause: str) -> str:
    return clause[0].upper() + clause[1:] + "."


def _families(data: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    families: dict[str, list[dict[str, Any]]] = data["statistics"]["families"]
    return families


def _basic_record(data: dict[str, Any], config: str, against: str) -> dict[str, Any] | None:
    return next(
        (
            r
            for r in _families(data).get("basic", [])
            if r["config"] == config and r["against"] == against
        ),
        None,
    )


def _mean(data: dict[str, Any], config: str, value: str = "measure_i") -> str:
    return interval_text(data["statistics"]["intervals"][config][value])


def _basic_results(data: dict[str, Any]) -> str:
    basic_i = data["configs"]["basic/I"]
    hand, rnd = basic_i["hand_coded"], data["random_baseline"]
    n = len(basic_i["runs"])
    lines = [
        f"**Basic runs.** Over {n} seeds the best organisers evolved for the quartet travel "
        f"{_mean(data, 'basic/I')} (mean over seeds, 95 % interval) in the task behaviour on "
        f"fresh environments (measure I); the hand-coded organiser travels "
        f"{num(hand['measure_i'])} m, the best of one generation of random organisers "
        f"{num(rnd['picked']['measure_i'])} m and the average random organiser "
        f"{num(rnd['mean']['measure_i'])} m."
    ]
    for against, label in (
        ("hand-coded", "the hand-coded organiser"),
        ("random", "the best random organiser"),
    ):
        record = _basic_record(data, "basic/I", against)
        if record is not None:
            lines.append(sentence(verdict(record, EVOLVED, label, "validation I")))
    note = power_note(_families(data).get("basic", []))
    if note:
        lines.append(note)
    share = basic_i["family_share"]
    lines.append(
        "Only the task behaviour earns fitness; the evolved organisers spend "
        + " / ".join(pct(share[f]) for f in ("charge", "avoid", "scout"))
        + " of their validated steps charging / avoiding / scouting."
    )
    survival = interval_text(data["statistics"]["intervals"]["basic/I"]["survival"], unit="%")
    lines.append(
        f"Their robots survive {survival} "
        f"of validation evaluations (95 % interval); the most common end is "
        f"{main_cause(data)}. The hand-coded organiser's robots survive {pct(hand['survival'])}, "
        f"and {pct(hand['collision_moving'])} of them are struck by moving obstacles."
    )
    return " ".join(lines)


def _measures_results(data: dict[str, Any]) -> str:
    records = _families(data).get("measures", [])
    if not records:
        return ""
    what = {"measure_i": "validation I", "measure_ii": "validation II", "survival": "survival"}
    lines = [
        sentence(
            verdict(
                r,
                "organisers trained on the worst copy (II)",
                "those trained on the sum (I)",
                what[r["value"]],
            )
        )
        for r in records
    ]
    return "**Measure I against measure II.** " + " ".join(lines)


def _generality_results(data: dict[str, Any]) -> str:
    records = _families(data).get("generality", [])
    if not records:
        return ""
    counts = tally(records)
    text = (
        f"**Generality.** Against the hand-coded organiser of its own combination, the "
        f"evolved organisers score higher in {counts[HIGHER]}, lower in {counts[LOWER]} and "
        f"show no detectable difference in {counts[NONE]} of the {len(records)} combinations "
        "(Wilcoxon signed-rank per combination, Holm across the table)."
    )
    for outcome, word in ((HIGHER, "Higher"), (LOWER, "Lower")):
        decided_rows = [r for r in records if decided(r) == outcome]
        if decided_rows:
            text += (
                f" {word}: "
                + "; ".join(
                    f"`{r['config'].split('/')[-1]}` ({test_text(r)})" for r in decided_rows
                )
                + "."
            )
    note = power_note(records)
    if note:
        text += " " + note
    for r in _families(data).get("factorial", []):
        factor = r["factor"]
        text += " " + sentence(
            verdict(
                r,
                f"combinations with {factor}.2 ({FAMILY_NAMES[factor]})",
                f"those with {factor}.1",
                "mean validation I, paired on the other three behaviours",
            )
        )
    return text


def _scaling_results(data: dict[str, Any]) -> str:
    records = _families(data).get("scaling", [])
    if not records:
        return ""
    text = "**Scaling.** " + " ".join(
        sentence(verdict(r, f"organisers of {r['label']}", "the quartet at P = 2", "validation I"))
        for r in records
    )
    note = power_note(records)
    return text + (" " + note if note else "")


def _search_results(data: dict[str, Any]) -> str:
    """The tuning study's choice and the seeded runs, where the study has them."""
    lines = []
    tuning = {r["config"]: r for r in _families(data).get("tuning", [])}
    chosen = (data.get("tuning") or {}).get("chosen")
    if chosen in tuning:
        record = tuning[chosen]
        lines.append(
            f"**Search.** The tuning study chose `{chosen}`; "
            + verdict(
                record,
                f"runs with `{chosen}`",
                f"runs with `{record['against']}`",
                "the tuning score",
            )
            + "."
        )
    for record in _families(data).get("seeded", []):
        against = (
            "the hand-coded organiser they started from"
            if record["against"] == "hand-coded"
            else "the runs from random (basic/I)"
        )
        lines.append(
            sentence(
                verdict(
                    record, "runs seeded with the hand-coded organiser", against, "validation I"
                )
            )
        )
    return " ".join(lines)


def results_text(data: dict[str, Any]) -> str:
    parts = [
        _basic_results(data),
        deaths_text(data),
        _search_results(data),
        _measures_results(data),
        _generality_results(data),
        _scaling_results(data),
    ]
    return "\n\n".join(p for p in parts if p)


def _primary(data: dict[str, Any]) -> str:
    """The claim the study is for: the basic quartet's evolved organisers against the designer."""
    record = _basic_record(data, "basic/I", "hand-coded")
    if record is None:
        return ""
    hand = num(data["configs"]["basic/I"]["hand_coded"]["measure_i"])
    numbers = f"{test_text(record)}; {_mean(data, 'basic/I')} against {hand} m"
    result = decided(record)
    if result == HIGHER:
        return (
            "Evolved organisers of the basic quartet beat the hand-coded organiser on "
            f"validation (measure I): {numbers}."
        )
    if result == LOWER:
        return (
            "Evolved organisers of the basic quartet lose to the hand-coded organiser on "
            f"validation (measure I): {numbers}. The method finds working organisers without "
            "a designer, but not, at this budget, organisers as good as a designer's."
        )
    text = (
        "On validation (measure I) there is no detectable difference between the evolved "
        f"organisers of the basic quartet and the hand-coded organiser ({numbers}): this study "
        "shows neither that the method matches a designer's rule nor that it falls short"
    )
    if power_note(_families(data).get("basic", [])):
        return text + f", and with {record['n_a']} seeds no test of this table could."
    return text + "."


def _against_random(data: dict[str, Any]) -> str:
    record = _basic_record(data, "basic/I", "random")
    if record is None:
        return ""
    result = decided(record)
    tested = f"({test_text(record)})"
    if result == HIGHER:
        return f"They beat the best of one generation of random organisers {tested}."
    if result == LOWER:
        return f"They score below the best of one generation of random organisers {tested}."
    return (
        "There is no detectable difference between them and the best of one generation of "
        f"random organisers {tested}."
    )


def _seeded_record(data: dict[str, Any]) -> dict[str, Any] | None:
    """The seeded runs' test against the hand-coded organiser they started from."""
    return next(
        (r for r in _families(data).get("seeded", []) if r["against"] == "hand-coded"), None
    )


def _seeded_conclusion(data: dict[str, Any]) -> str:
    record = _seeded_record(data)
    if record is None:
        return ""
    result = decided(record)
    if result == HIGHER:
        return f"Seeded with the hand-coded organiser, the GA improves on it ({test_text(record)})."
    if result == LOWER:
        return (
            "Seeded with the hand-coded organiser, the GA ends below it on validation "
            f"({test_text(record)})."
        )
    return (
        "Seeded with the hand-coded organiser, the GA ends with no detectable difference from "
        f"it on validation ({test_text(record)})."
    )


def _plateau(data: dict[str, Any]) -> str:
    """Where the evolved organisers do not beat the designer: whether the search reaches the
    designer's level (from random) and keeps it (seeded), the two halves of 'cannot find it'
    and 'finds nothing better'."""
    primary = _basic_record(data, "basic/I", "hand-coded")
    seeded = _seeded_record(data)
    reach = data.get("reach") or {}
    if primary is None or decided(primary) == HIGHER or seeded is None or not reach.get("of"):
        return ""
    reached, of = reach.get("reached", 0), reach["of"]
    median = reach.get("median_generations_to_reach")
    found = (
        f"{reached} of {of} runs from random reached the hand-coded organiser's score on "
        "selection environments at some sampled generation"
        + (f" (median generation {num(median, 0)})" if reached and median is not None else "")
        + ", an optimistic count (the best of many looks)"
    )
    if decided(seeded) == NONE and reached * 2 > of:
        return (
            f"Whether the search reaches the designer: {found}, and a population seeded with "
            "the hand-coded organiser ends with no detectable difference from it. Neither says "
            "whether longer runs would go beyond the designer's level."
        )
    if decided(seeded) == HIGHER:
        return (
            f"Why not beyond the designer from random: {found}, while a population seeded with "
            "the hand-coded organiser improves on it; better organisers exist near the "
            "designer's, and the search from random does not find them at this budget."
        )
    if reached * 2 <= of:
        return (
            f"Why not: {found}; at this budget the search from random does not reliably "
            "reach the designer's level."
        )
    return f"Whether the search can reach the designer: {found}."


def _generality_conclusion(data: dict[str, Any]) -> str:
    records = _families(data).get("generality", [])
    if not records:
        return ""
    counts = tally(records)
    text = (
        f"Across the {len(records)} combinations of behaviour versions the evolved organisers "
        f"beat their hand-coded organiser in {counts[HIGHER]}, lose in {counts[LOWER]}, and "
        f"show no detectable difference in {counts[NONE]} (Holm-corrected)"
    )
    text += "; at this number of seeds the table cannot decide." if power_note(records) else "."
    effects = [r for r in _families(data).get("factorial", []) if decided(r) != NONE]
    if effects:
        text += (
            " A behaviour's version changes validated fitness for "
            + "; ".join(
                f"{r['factor']} ({FAMILY_NAMES[r['factor']]}: version 2 "
                f"{'raises' if decided(r) == HIGHER else 'lowers'} it, by "
                f"{interval_text(r['mean_effect'])} on average, {test_text(r)})"
                for r in effects
            )
            + "."
        )
    elif _families(data).get("factorial"):
        text += " No behaviour's version has a detectable main effect on validated fitness."
    return text


def conclusion_text(data: dict[str, Any]) -> str:
    basic_i = data["configs"]["basic/I"]
    share = basic_i["family_share"]
    used = [
        name
        for name, family in (("charging", "charge"), ("avoidance", "avoid"), ("scouting", "scout"))
        if share[family] >= USED
    ]
    text = [
        "The utility manifold method evolved organisers of four behaviours for the simulated "
        "Khepera with fitness for the task behaviour only; "
        + (
            "their validated episodes use " + _listed(used) + f" (at least {pct(USED)} of "
            "the steps each), which earn nothing themselves."
            if used
            else "they put no auxiliary behaviour to use."
        ),
        _primary(data),
        _against_random(data),
        _seeded_conclusion(data),
        _plateau(data),
        _generality_conclusion(data),
        deaths_conclusion(data),
    ]
    weak = []
    survival = data["statistics"]["intervals"]["basic/I"]["survival"]
    if survival["high"] < 0.5:
        weak.append(
            "fewer than half of the evolved organisers' robots survive an evaluation "
            f"({interval_text(survival, unit='%')}, the whole interval below one half); most "
            f"often they end by {main_cause(data)}"
        )
    if share["scout"] < USED:
        weak.append("no evolved organiser made scouting (B4.x) pay")
    if weak:
        text.append("What did not work: " + "; ".join(weak) + ".")
    text.append(
        "Every number here regenerates from one command (`umevo study paper`), and each comes "
        "from an experiment stored by the service; every test's statistic and p-value is in "
        "`data.json`."
    )
    return " ".join(t for t in text if t)
