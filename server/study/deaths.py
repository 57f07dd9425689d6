"""data.json's `deaths`: how the basic quartet's robots die on the broader validation, and
the report's sentences about it, each made from those numbers.

`deaths_numbers` validates the reported organisers of the basic measure-I runs and the
hand-coded organiser on `episodes` broader-validation environments (a stream of their own,
start poses drawn per episode), in the default arena and in the held-out one, with traced
replays (`core.study.deaths.trace_lives`), and compares the two groups
(`core.study.survival.compare`). `deaths_text` writes the Results paragraph from data.json.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from core.evaluation.organiser import genome_layout
from core.sim.arena import held_out_arena
from core.spec import ExperimentSpec
from core.study.cause_survival import compare_by_cause
from core.study.deaths import SECTORS, WARNING_WINDOW_S, trace_lives
from core.study.environments import STUDY_SEED, broad_validation_seeds
from core.study.survival import (
    WARNED,
    compare,
    lives_record,
    lives_summary,
    per_organiser_survival,
    pooled,
    signed_rank_against,
)
from core.study.validation import broad_validation_spec
from server.study.markdown import num, pct
from server.study.verdicts import p_text

NONE = "no detectable difference"

EVOLVED, HAND = "evolved", "hand-coded"
CONVENTIONS = {
    "environments": "SeedSequence(2004, (VBR, k)), k < episodes: no earlier edition's "
    "validation, tuning, selection or training environment",
    "start_poses": "drawn per episode from its seed (evaluation.start_poses: drawn)",
    "arenas": "default (every run trains in it) and held_out (no run trains, tunes or "
    "selects in it)",
    "bearing": "direction of the killer (moving obstacle's centre, nearest point of a wall or "
    "stationary obstacle) relative to the heading, degrees, positive to the left",
    "sectors": "front |b| <= 45, left 45 < b <= 135, right -135 <= b < -45, rear otherwise",
    "warning": "time from the first step of the unbroken run of steps with a sensor reading "
    "above 0 that ends at the kill; warned: a reading above 0 within window_s before it",
    "motion": "over the last step: stopped (no rim above 5 mm/s), turning (wheels turning "
    "opposite ways), forward or backward",
    "unit": "a robot copy (comparison, by_cause); an organiser (per_organiser tests)",
    "by_cause": "per cause: log-rank on the cause-specific survival (other endings censored), "
    "Holm across the causes; effect: the difference in the share the cause killed by the end "
    "(its cumulative incidence there), 95 % Newcombe interval",
}


def deaths_numbers(
    spec: ExperimentSpec,
    organisers: Mapping[str, np.ndarray],
    hand_coded: np.ndarray,
    episodes: int,
) -> dict[str, Any]:
    """The `deaths` section: per arena, each group's deaths, each organiser's copies, the
    comparison of the evolved organisers (pooled) with the hand-coded one, and per-organiser
    tests of survival share and measure I against the hand-coded organiser's."""
    seeds = broad_validation_seeds(episodes)
    behaviours = genome_layout(spec.organiser).behaviours
    arenas: dict[str, Any] = {}
    for name, arena in (("default", None), ("held_out", held_out_arena())):
        validated = broad_validation_spec(spec, arena)
        evolved = {key: trace_lives(validated, g, seeds) for key, g in organisers.items()}
        hand = trace_lives(validated, hand_coded, seeds)
        group = pooled(list(evolved.values()))
        measure_i = {k: float(v.copy_fitness.sum(axis=1).mean()) for k, v in evolved.items()}
        hand_i = float(hand.copy_fitness.sum(axis=1).mean())
        arenas[name] = {
            "groups": {
                EVOLVED: lives_summary(group, behaviours),
                HAND: lives_summary(hand, behaviours),
            },
            "measure_i": {EVOLVED: measure_i, HAND: hand_i},
            "organisers": {k: lives_record(v) for k, v in evolved.items()}
            | {HAND: lives_record(hand)},
            "comparison": compare(group, hand, behaviours, seed=STUDY_SEED),
            "by_cause": compare_by_cause(group, hand),
            "per_organiser": {
                "survival": per_organiser_survival(list(evolved.values()), hand),
                "measure_i": signed_rank_against(list(measure_i.values()), hand_i),
            },
        }
    return {
        "episodes": episodes,
        "copies": spec.evaluation.copies,
        "window_s": WARNING_WINDOW_S,
        "horizon_s": spec.evaluation.steps * spec.evaluation.dt_s,
        "conventions": CONVENTIONS,
        "arenas": arenas,
    }


def _test(record: dict[str, Any]) -> str:
    """E.g. "log-rank statistic = -3.1, p < 0.001, Holm p = 0.002"."""
    statistic = record.get("statistic")
    text = record["test"] + ("" if statistic is None else f", statistic {statistic:.3g}")
    text += f", {p_text(record['p'])}"
    if "p_holm" in record:
        text += f", Holm {p_text(record['p_holm'])}"
    if record.get("effect_name"):
        text += f", {record['effect_name']} = {record['effect']:+.2f}"
        interval = record.get("effect_interval")
        if interval:
            text += f" [{interval['low']:+.2f}, {interval['high']:+.2f}]"
    return text


def _decided(record: dict[str, Any]) -> bool:
    p = record.get("p_holm", record.get("p"))
    return p is not None and p < 0.05


def _differ(record: dict[str, Any], what: str) -> str:
    if record.get("p") is None:
        return f"{what}: not tested ({record.get('reason')})"
    if _decided(record):
        return f"{what} differs between the two ({_test(record)})"
    return f"no detectable difference in {what} ({_test(record)})"


MOTION_WORDS = {
    "stopped": "stopped",
    "turning": "turning on the spot",
    "forward": "moving forward",
    "backward": "moving backward",
}


def _commonest(group: dict[str, Any]) -> str:
    pairs = group["behaviour_motion"]
    if not pairs:
        return "(no collisions)"
    top = max(pairs, key=lambda p: (p["count"], p["behaviour"], p["motion"]))
    share = top["count"] / max(group["collisions"], 1)
    return (
        f"while {MOTION_WORDS[top['motion']]} in {top['behaviour']} ({pct(share)} of the "
        f"{group['collisions']} collisions)"
    )


def _sector_of_moving(group: dict[str, Any], whose: str) -> str:
    counts = group["sector_by_cause"]["moving"]
    total = sum(counts.values())
    if not total:
        return f"none ({whose})"
    top = max(SECTORS, key=lambda s: counts[s])
    return f"{pct(counts[top] / total)} from the {top} ({whose}, of {total})"


def _per_organiser_survival(section: dict[str, Any]) -> str:
    per = section["per_organiser"]["survival"]
    head = "With each organiser as the unit (its survival share against the hand-coded one's)"
    if per.get("p") is None:
        return f"{head}: not tested ({per.get('reason')})."
    if _decided(per):
        word = "higher" if per["effect"] > 0 else "lower"
        return f"{head}: the evolved organisers' shares are {word} ({_test(per)})."
    return f"{head}: no detectable difference ({_test(per)})."


def survival_verdict(section: dict[str, Any]) -> str:
    """E.g. "the evolved organisers' robots live shorter (log-rank, ...)" for one arena."""
    survival = next(r for r in section["comparison"] if r["what"] == "survival")
    if survival.get("p") is None:
        return f"survival is not tested ({survival.get('reason')})"
    if _decided(survival):
        longer = "longer" if survival["effect"] > 0 else "shorter"
        return f"the evolved organisers' robots live {longer} ({_test(survival)})"
    return f"{NONE} in survival ({_test(survival)})"


def _survival(name: str, section: dict[str, Any], episodes: int) -> str:
    ev, hand = section["groups"][EVOLVED], section["groups"][HAND]
    return (
        f"In the {name} arena, on {episodes} broader-validation episodes, "
        f"{pct(ev['survival']['at_end'])} of the evolved organisers' robots and "
        f"{pct(hand['survival']['at_end'])} of the hand-coded organiser's survive to the end "
        f"(Kaplan-Meier): {survival_verdict(section)}."
    )


CAUSE_WORDS = {
    "wall": "walls",
    "stationary": "stationary obstacles",
    "moving": "moving obstacles",
    "battery": "an empty battery",
}
FIGURE = "figures/survival-by-cause.png"


def _cause_clause(record: dict[str, Any]) -> str:
    a, b = record["share_killed"]
    shares = f"{CAUSE_WORDS[record['cause']]} killed {pct(a)} and {pct(b)}"
    effect = (
        f"difference {100 * record['effect']:+.0f} points [{100 * record['low']:+.0f}, "
        f"{100 * record['high']:+.0f}]"
    )
    if record.get("p") is None:
        return f"{shares}, not tested ({record.get('reason')})"
    test = (
        f"log-rank, statistic {record['statistic']:.3g}, {p_text(record['p'])}, Holm "
        f"{p_text(record['p_holm'])}, {effect}"
    )
    if _decided(record):
        word = "more" if record["effect"] > 0 else "less"
        return f"{shares}: the evolved organisers' robots die of it {word} often ({test})"
    return f"{shares}: {NONE} ({test})"


def by_cause_text(section: dict[str, Any]) -> str:
    """The by-cause sentence of one arena's deaths ('' where the section predates it)."""
    records = section.get("by_cause")
    if not records:
        return ""
    head = (
        f"By cause ([the figure below]({FIGURE}); per cause the share of the evolved and of "
        "the hand-coded organiser's robots it killed by the end, the log-rank test of its "
        "survival curve with the other endings censored, Holm across the causes, and the "
        "difference in the share with its 95 % Newcombe interval): "
    )
    return head + "; ".join(_cause_clause(r) for r in records) + "."


def figure_caption(deaths: dict[str, Any]) -> str:
    """The survival-by-cause figure and the line under it."""
    return (
        f"![survival by cause]({FIGURE})\n\nKaplan-Meier survival over the "
        f"{num(deaths['horizon_s'], 0)} s episode of the evolved organisers' robots (pooled over "
        "seeds) and the re-tuned hand-coded organiser's, on the "
        f"{deaths['episodes']} broader-validation episodes, in the default arena (top) and the "
        "held-out one (bottom): all endings, then each cause with the other endings censored "
        "(the curve if only that cause could end a robot); each panel gives its log-rank "
        "test's Holm p."
    )


def deaths_text(data: dict[str, Any]) -> str:
    """The Results paragraph on deaths, from data.json's `deaths` ('' without it)."""
    deaths = data.get("deaths")
    if not deaths:
        return ""
    default = deaths["arenas"]["default"]
    ev, hand = default["groups"][EVOLVED], default["groups"][HAND]
    records = {r["what"]: r for r in default["comparison"]}
    window = num(deaths["window_s"], 1)
    lines = [
        "**Deaths.** " + _survival("default", default, deaths["episodes"]),
        _per_organiser_survival(default),
        f"The evolved organisers' robots are killed most often {_commonest(ev)}, the hand-coded "
        f"organiser's {_commonest(hand)}; "
        + _differ(records["behaviour at death"], "the behaviour they were killed in")
        + "; "
        + _differ(records["motion at death"], "what they were doing (stopped, turning, moving)")
        + ".",
        "Of the kills by moving obstacles, the commonest sector relative to the robot's "
        f"heading is {_sector_of_moving(ev, 'evolved')} and "
        f"{_sector_of_moving(hand, 'hand-coded')}; "
        + _differ(records["sector at death"], "the sector of what they hit")
        + ".",
    ]
    if ev["warned_share"] is not None and hand["warned_share"] is not None:
        lines.append(
            f"{pct(ev['warned_share'])} of the evolved organisers' collisions and "
            f"{pct(hand['warned_share'])} of the hand-coded organiser's had a sensor reading "
            f"above 0 in the {window} s before the kill (median warning time "
            f"{num(ev['warning_s']['median'])} s and {num(hand['warning_s']['median'])} s); "
            + _differ(records[WARNED], "the share warned")
            + "."
        )
    by_cause = by_cause_text(default)
    if by_cause:
        lines.append(by_cause)
    held = deaths["arenas"].get("held_out")
    if held:
        per = held["per_organiser"]["measure_i"]
        score = (
            f"In the held-out arena the evolved organisers travel a median "
            f"{num(float(np.median(per['values'])))} m (measure I), the hand-coded organiser "
            f"{num(per['reference'])} m"
        )
        if per.get("p") is None:
            score += f" (not tested: {per.get('reason')})."
        elif _decided(per):
            word = "more" if per["effect"] > 0 else "less"
            score += f": the evolved organisers travel {word} ({_test(per)})."
        else:
            score += f": no detectable difference ({_test(per)})."
        lines += [score, _survival("held-out", held, deaths["episodes"])]
    text = " ".join(lines)
    if "horizon_s" in deaths and default.get("by_cause"):
        text += "\n\n" + figure_caption(deaths)
    return text


def deaths_conclusion(data: dict[str, Any]) -> str:
    """The Conclusion's sentence on survival in the default arena ('' without `deaths`)."""
    deaths = data.get("deaths")
    if not deaths:
        return ""
    return _survival("default", deaths["arenas"]["default"], deaths["episodes"])
