"""Sections of the report that only the second edition has (the tuning study, the re-tuned
hand-coded rule, the selection of the reported organiser, whether the GA reaches the designer,
the seeded GA): rendered from data.json when present, skipped when not.

Their data come from `server.study.numbers`; a section whose data has a shape this module does
not know is shown as data.json holds it (tables of its records, its other fields as a list).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from server.study.markdown import num, table
from server.study.tables import generic_table, tests_table
from server.study.verdicts import decided, interval_text, p_text, power_note


def _is_records(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _flat(value: Any) -> str:
    if isinstance(value, float):
        return num(value, 3)
    if isinstance(value, dict):
        return "; ".join(f"{k} {_flat(v)}" for k, v in value.items())
    if isinstance(value, list):
        return ", ".join(_flat(v) for v in value)
    return "-" if value is None else str(value)


def render_generic(title: str, value: Any) -> str:
    """A section as data.json holds it: records as tables, other fields as a list."""
    parts = [f"## {title}\n"]
    if _is_records(value):
        parts.append(generic_table(value) + "\n")
    elif isinstance(value, dict):
        facts = []
        for key, item in value.items():
            if _is_records(item):
                parts += [f"**{key}**\n", generic_table(item) + "\n"]
            else:
                facts.append(f"- {key}: {_flat(item)}")
        if facts:
            parts.append("\n".join(facts) + "\n")
    else:
        parts.append(_flat(value) + "\n")
    return "\n".join(parts)


def _family(data: dict[str, Any], name: str) -> list[dict[str, Any]]:
    families: dict[str, list[dict[str, Any]]] = data["statistics"]["families"]
    return families.get(name, [])


def _tuning(data: dict[str, Any], title: str) -> str:
    t = data["tuning"]
    rows = t["table"]
    tests = {r["config"]: r for r in _family(data, "tuning")}
    lines = [
        f"## {title}\n",
        f"Environments: {t.get('environments', 'tuning')} (never training seeds nor validation). "
        f"Score: {t.get('score', 'see data.json')}. Each setting is compared with the first "
        "edition's (the first row) by Mann-Whitney U over its runs, Holm across the table.\n",
    ]
    body = []
    for row in rows:
        test = tests.get(str(row["setting"]))
        low, high = (row.get("interval") or [float("nan")] * 2)[:2]
        body.append(
            [
                f"`{row['setting']}`",
                _flat(row.get("overrides") or {}) or "(first edition)",
                str(len(row["scores"])),
                f"{num(row['mean'])} [{num(low)}, {num(high)}]",
                "reference"
                if test is None
                else f"U = {test['statistic']:g}, Holm {p_text(test['p_holm'])}: {decided(test)}",
            ]
        )
    lines.append(
        table(
            ["setting", "overrides", "runs", "mean score [95 % CI]", "against the first row"], body
        )
        + "\n"
    )
    lines.append(
        f"Chosen (highest mean score): `{t.get('chosen')}`"
        + (f", overrides {_flat(t['chosen_overrides'])}." if t.get("chosen_overrides") else ".")
        + "\n"
    )
    if t.get("skipped"):
        lines.append(f"Skipped (fields this version lacks): {_flat(t['skipped'])}.\n")
    note = power_note(list(tests.values()))
    if note:
        lines.append(note + "\n")
    return "\n".join(lines)


def _hand_coded_tuning(data: dict[str, Any], title: str) -> str:
    h = data["hand_coded_tuning"]
    untuned, tuned = h.get("untuned", {}), h.get("tuned", {})
    return (
        f"## {title}\n\n"
        f"The hand-coded rule was re-tuned over {len(h.get('table', []))} rules on "
        f"{h.get('episodes', '-')} tuning episodes (measure I): the first edition's rule scored "
        f"{num(untuned.get('score'))} m there, the chosen one {num(tuned.get('score'))} m "
        f"({_flat({k: v for k, v in tuned.items() if k != 'score'})}).\n"
    )


def _selection(data: dict[str, Any], title: str) -> str:
    s = data["selection"]
    text = (
        f"## {title}\n\n"
        f"Each run reports the winner among k = {s.get('k')} candidates from its last "
        f"{s.get('from_last_generations')} generations, scored on {s.get('episodes')} "
        f"{s.get('environments', 'selection')} episodes (never validation ones): "
        f"{s.get('rule', '')}.\n"
    )
    if s.get("runs_selected"):
        text += (
            f"\nOf {s['runs_selected']} runs, "
            f"{s.get('runs_reporting_another_than_the_stored_best')} report another organiser "
            "than their stored best; validated, the reported organisers score "
            f"{num(s.get('mean_validation_gain_over_stored_best'))} m more on average (tested "
            "below). The "
            "stored best validates at a median "
            f"{num(s.get('median_validation_over_training_of_stored_best'))} of its training "
            "fitness (the winner's curse), the reported one at "
            f"{num(s.get('median_validation_over_selection_score_of_reported'))} of its "
            "selection score.\n"
        )
    records = _family(data, "selection")
    if records:
        text += (
            "\nThe reported organiser against the run's stored best (the luckiest training "
            "evaluation), both validated; the test is the signed-rank test of the per-run "
            "differences (reported - stored best), Holm across the rows:\n\n"
            + tests_table(records, {}, lambda r: f"`{r['config']}` reported")
            + "\n"
        )
        note = power_note(records)
        if note:
            text += "\n" + note + "\n"
    return text


def _reach(data: dict[str, Any], title: str) -> str:
    r = data["reach"]
    gens = r.get("generations_to_reach") or []
    median = num(r.get("median_generations_to_reach"), 0)
    return (
        f"## {title}\n\n"
        f"{r.get('reached')} of {r.get('of')} basic runs from random reached the hand-coded "
        f"organiser's score, judged on {r.get('environments', 'selection environments')} "
        f"(every {r.get('every')} generations, {r.get('episodes')} episodes)"
        + (f"; in generations {_flat(sorted(gens))} (median {median})." if gens else ".")
        + "\n"
    )


def _seeded(data: dict[str, Any], title: str) -> str:
    s = data["seeded"]
    if not s.get("ran"):
        return f"## {title}\n\nNot run: {s.get('reason', 'no reason recorded')}.\n"
    records = _family(data, "seeded")
    kept = sum(bool(r.get("hand_coded_in_generation_0")) for r in s["runs"].values())
    mean = data["statistics"]["intervals"].get("seeded/I", {}).get("measure_i")
    n = len(s["runs"])
    encoding = str(s.get("encoding", "")).rstrip(".")
    parts = [
        f"## {title}\n",
        f"{n} run{'s' if n != 1 else ''} start{'' if n != 1 else 's'} from a population holding "
        f"the hand-coded organiser (`{s.get('spec_field')}`; in generation 0 of {kept}). "
        + (encoding[:1].upper() + encoding[1:] + ". " if encoding else "")
        + "Validated (measure I): "
        + (interval_text(mean) if mean else "-")
        + f" against the hand-coded organiser's {num(s.get('hand_coded_validation_i'))} m.\n",
    ]
    if records:
        parts.append(
            tests_table(records, data["statistics"]["intervals"], lambda r: f"`{r['config']}`")
            + "\n"
        )
        note = power_note(records)
        if note:
            parts.append(note + "\n")
    return "\n".join(parts)


SECTIONS: tuple[tuple[str, str, Callable[[dict[str, Any], str], str], tuple[str, ...]], ...] = (
    ("tuning", "Tuning study: the GA's unpublished choices", _tuning, ("table",)),
    ("hand_coded_tuning", "The re-tuned hand-coded organiser", _hand_coded_tuning, ("tuned",)),
    ("selection", "Which organiser a run reports", _selection, ("k",)),
    ("reach", "Does the GA from random reach the designer?", _reach, ("reached", "of")),
    ("seeded", "The GA seeded with the hand-coded organiser", _seeded, ("ran",)),
)


def extra_sections(data: dict[str, Any]) -> list[str]:
    """The sections data.json has, in the report's order."""
    out = []
    for key, title, render, needs in SECTIONS:
        value = data.get(key)
        if not value:
            continue
        known = isinstance(value, dict) and all(k in value for k in needs)
        try:
            out.append(render(data, title) if known else render_generic(title, value))
        except (KeyError, TypeError, ValueError):  # a shape this version does not know
            out.append(render_generic(title, value))
    return out
