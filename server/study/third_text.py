"""The third edition's sections of the report and its Conclusion, from data.json alone.

Every comparative sentence names its test and p-value or says "no detectable difference"; the
words come from the outcome of the test recorded in data.json (`server.study.third_edition`),
never from a template that presumes one.
"""

from __future__ import annotations

from typing import Any

from core.study.statistics import ALPHA
from server.study.deaths import deaths_conclusion, deaths_text, survival_verdict
from server.study.editions import paper_command
from server.study.generality_text import (
    generality_conclusion,
    generality_section,
    generality_sentence,
)
from server.study.markdown import num, pct, table
from server.study.oracle_text import (
    gap_sources_sentence,
    half_arms,
    oracle_conclusion,
    oracle_results,
    oracle_section,
)
from server.study.verdicts import p_text

NONE = "no detectable difference"


def _bootstrap_text(boot: dict[str, Any]) -> str:
    return (
        f"paired bootstrap over {boot['seeds']} seeds x {boot['episodes']} episodes "
        f"({boot['scheme']}): {num(boot['estimate'])} m [{num(boot['low'])}, "
        f"{num(boot['high'])}], two-sided {p_text(boot['p_two_sided'])}, superiority "
        f"{p_text(boot['p_superiority'])}, TOST at "
        f"±{num(boot['margin'], 1)} m {p_text(boot['p_equivalence'])}"
    )


def _verdict_clause(record: dict[str, Any], a: str, b: str) -> str:
    """A clause for a paired record's verdict, with its test."""
    boot = record["bootstrap"]
    test = f"({_bootstrap_text(boot)})"
    margin = f"±{num(boot['margin'], 1)} m"
    return {
        "superior": f"{a} score higher than {b} {test}",
        "equivalent": f"{a} and {b} are equivalent within {margin} {test}",
        "inferior": f"{a} score lower than {b} {test}",
    }.get(
        record["verdict"],
        f"{NONE} between {a} and {b}, and no equivalence within {margin} shown {test}",
    )


def _baselines(data: dict[str, Any]) -> str:
    b = data.get("baselines")
    if not b:
        return ""
    rows = []
    for code, row in sorted(b["combinations"].items()):
        rows.append(
            [
                code,
                num(row["tuning_score"]),
                num(row["untuned_tuning_score"]),
                f"{row['tuning_robot_steps']:.3g}",
                pct(row["tuning_share_of_ga_run"]),
            ]
        )
    return "\n".join(
        [
            "## The hand-coded family, re-tuned per combination\n",
            "Each combination's baseline is the member of the hand-coded family "
            "(`core/study/rule_family.py`: avoidance on every sensor, flight on the rear and "
            "side sensors, scouting) chosen on tuning environments only by "
            f"{b['method']}; measure I on its confirmation episodes, beside the first-edition "
            "rule's there, and its tuning budget beside one basic GA run's robot-steps "
            f"({b['tuning_robot_steps']:.3g} robot-steps in all).\n",
            table(
                [
                    "combination",
                    "re-tuned (m)",
                    "first-edition rule (m)",
                    "robot-steps",
                    "of a GA run",
                ],
                rows,
            ),
            "",
        ]
    )


def _search_sentence(data: dict[str, Any]) -> str:
    s = data.get("search_comparison")
    if not s:
        return ""
    test = s["test"]
    seeds = test["seeds"]
    generations = s["design"]["generations"]
    if "signed_rank" not in test:
        return (
            f"GA against CMA-ES at equal evaluations ({seeds} seed, {generations} "
            "generations): too few seeds for a test."
        )
    w = test["signed_rank"]
    dz = test.get("cohens_dz")
    detail = (
        f"Wilcoxon signed-rank W+ = {w['statistic']:g}, n = {w['n_a']}, {p_text(w['p'])}; "
        f"mean CMA-ES - GA {num(test['mean_difference']['estimate'])} m "
        f"[{num(test['mean_difference']['low'])}, {num(test['mean_difference']['high'])}], "
        f"Cohen's d_z = {num(dz)}; paired t {p_text(test['paired_t']['p'])}"
    )
    if test["decided"]:
        return (
            f"At equal evaluations ({generations} generations, {seeds} seeds, paired by seed) "
            f"{test['better']} reaches the higher selection score ({detail})."
        )
    return (
        f"At equal evaluations ({generations} generations, {seeds} seeds, paired by seed) "
        f"there is {NONE} between CMA-ES and the GA on the selection environments ({detail})."
    )


def _search(data: dict[str, Any]) -> str:
    s = data.get("search_comparison")
    if not s:
        return ""
    rows = []
    for arm, block in s["arms"].items():
        for seed, row in block["seeds"].items():
            rows.append(
                [
                    arm,
                    seed,
                    num(row["scores"][0]),
                    num(row["scores"][-1]),
                    num(row["training_best_so_far"][-1]),
                ]
            )
    hand = s["hand_coded"]
    return "\n".join(
        [
            "## The GA against CMA-ES at equal evaluations\n",
            f"Both searches ran the basic quartet (measure I) on the same seeds and so the same "
            f"training environments, {s['design']['generations']} generations of the same "
            f"population size; every {s['design']['score_every']} generations (and at the "
            f"last) the best-so-far chromosome was scored on "
            f"{s['design']['selection_episodes']} selection environments. The band is the "
            "quartet's re-tuned hand-coded organiser there: "
            f"{num(hand['mean'])} m [{num(hand['low'])}, {num(hand['high'])}] "
            f"({hand['band']}).\n",
            "![GA against CMA-ES](figures/search-comparison.png)\n",
            table(
                [
                    "search",
                    "seed",
                    "first checkpoint (m)",
                    "last checkpoint (m)",
                    "training best so far (m)",
                ],
                rows,
            ),
            "",
            _search_sentence(data) + "\n",
        ]
    )


def _headline_sentence(data: dict[str, Any]) -> str:
    h = data.get("headline")
    if not h:
        return ""
    return (
        "Headline (stated before the run: superiority, else equivalence within "
        f"±{num(h['margin_m'], 1)} m): on the validation episodes "
        + _verdict_clause(
            h, "the evolved organisers of the quartet", "its re-tuned hand-coded organiser"
        )
        + "."
    )


def target_sentence(data: dict[str, Any]) -> str:
    """Whether the issue's target is met, each half with its test ('' without the headline or
    the oracle); where it is not, where the gap lies."""
    h, o = data.get("headline"), data.get("oracle")
    if not h or not o:
        return ""
    boot = h["bootstrap"]
    beats = h["verdict"] == "superior"
    half = half_arms(data)
    arms = len(o["arms"])
    first = (
        f"the evolved organisers {'do' if beats else 'do not'} significantly beat the re-tuned "
        f"designer on the quartet (paired bootstrap, one-sided superiority "
        f"{p_text(boot['p_superiority'])}, estimate {num(boot['estimate'])} m "
        f"[{num(boot['low'])}, {num(boot['high'])}])"
    )
    second = (
        f"they close at least half of the gap to the oracle in {len(half)} of {arms} arms ("
        + (", ".join(half) + "; " if half else "")
        + f"one-sided bootstrap, Holm p < {ALPHA:g})"
    )
    met = beats and bool(half)
    text = (
        "Target (stated in advance: the evolved organisers significantly beat the re-tuned "
        "designer on the quartet and close at least half of the gap to the oracle in one arm): "
        f"{'met' if met else 'not met'}; {first}, and {second}."
    )
    if not met:
        sources = gap_sources_sentence(data)
        if sources:
            text += " " + sources
    return text


def _pending(data: dict[str, Any]) -> str:
    pending = data.get("pending_steps") or []
    if not pending:
        return ""
    what = {
        "oracle": "the oracle organiser's headroom (issue 23, item 1)",
        "deaths": "the analysis of deaths (issue 23, item 5)",
    }
    listed = "; ".join(what.get(k, k) for k in pending)
    return (
        "## Not yet measured\n\n"
        f"This report does not contain {listed}: those analyses are not part of this build of "
        "the study, so it makes no statement about them.\n"
    )


def third_sections(data: dict[str, Any]) -> list[str]:
    """The third edition's sections, in the report's order."""
    parts = [
        _baselines(data),
        oracle_section(data),
        generality_section(data),
        _search(data),
        "## Fitness by behaviour version, and measure II\n\n"
        "![main effects](figures/main-effects.png)\n\n"
        "![measure II](figures/measure-ii.png)\n",
        _pending(data),
    ]
    return [p for p in parts if p]


def _basic_results(data: dict[str, Any]) -> str:
    basic = data["configs"].get("basic/I")
    if not basic:
        return ""
    values = basic.get("validation_i_values") or []
    hand, untuned = basic["hand_coded"], basic.get("hand_coded_untuned")
    episodes = data["validation_episodes"]
    where = (
        f"{episodes} broader-validation episodes (fresh environments, start poses drawn per "
        "episode)"
        if (data.get("validation") or {}).get("stream") == "broad_validation"
        else f"{episodes} validation episodes"
    )
    text = (
        f"**Basic runs.** On {where} the evolved organisers of the quartet travel "
        f"{num(basic['validation_i']['mean'])} m in the task behaviour (measure I, mean over "
        f"{len(values)} seeds: " + ", ".join(num(v) for v in values) + "), the quartet's "
        f"re-tuned hand-coded organiser {num(hand['measure_i'])} m"
        + (f", the first-edition rule {num(untuned['measure_i'])} m" if untuned else "")
        + f" and the average random organiser {num(data['random_baseline']['mean']['measure_i'])}"
        " m."
    )
    headline = _headline_sentence(data)
    if headline:
        text += " " + headline
    return text + " " + _survival_sentence(data, basic["survival"]["mean"], hand["survival"])


def _survival_sentence(data: dict[str, Any], evolved: float, hand: float) -> str:
    """The basic runs' survival shares, with the deaths analysis's test where it ran."""
    shares = (
        f"The evolved organisers' robots survive {pct(evolved)} of these evaluations, the "
        f"re-tuned organiser's {pct(hand)}"
    )
    deaths = data.get("deaths")
    if not deaths:
        return shares + " (survival is not tested in this report)."
    return (
        f"{shares}; on the deaths analysis's {deaths['episodes']} broader-validation episodes "
        + survival_verdict(deaths["arenas"]["default"])
        + " (Deaths below)."
    )


def third_results(data: dict[str, Any]) -> str:
    """The third edition's Results: each paragraph from a test or a number in data.json."""
    search = _search_sentence(data)
    generality = generality_sentence(data)
    parts = [
        _basic_results(data),
        oracle_results(data),
        deaths_text(data),
        f"**Generality.** {generality}" if generality else "",
        f"**Search.** {search}" if search else "",
    ]
    return "\n\n".join(p for p in parts if p)


def third_conclusion(data: dict[str, Any]) -> str:
    """The third edition's Conclusion: each sentence from a test recorded in data.json."""
    parts = [
        _headline_sentence(data),
        oracle_conclusion(data),
        generality_conclusion(data),
        _search_sentence(data),
        target_sentence(data),
        deaths_conclusion(data),
    ]
    pending = data.get("pending_steps") or []
    unmeasured = {
        "oracle": "how much of the headroom to an oracle the evolved organisers close",
        "deaths": "how and why robots die",
    }
    if pending:
        parts.append(
            "Not measured in this report: "
            + "; ".join(unmeasured.get(k, k) for k in pending)
            + f" ({', '.join(pending)} pending)."
        )
    command = paper_command(data["budget"]["name"], data["budget"]["edition"])
    parts.append(
        f"Every number here regenerates from one command (`{command}`), and each comes from an "
        "experiment stored by the service; every test's statistic and p-value is in `data.json`."
    )
    return " ".join(p for p in parts if p)
