"""What the analysed organiser does, in words: sentences chosen and filled from data.json's
numbers (descriptions of one organiser's recorded episodes, no comparisons between runs)."""

from __future__ import annotations

from typing import Any

from core.study.plan import FAMILIES
from server.study.markdown import num, pct

USED = 0.01  # a behaviour running less than 1 % of the steps counts as unused


def by_family(use: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The first behaviour of each family in the analysis (the quartet has one of each)."""
    out: dict[str, dict[str, Any]] = {}
    for u in use:
        out.setdefault(FAMILIES[int(u["code"][1]) - 1], u)
    return out


#: What each scouting behaviour does, for the sentence on when it runs.
SCOUTING_MOTION = {"B4.1": "a rotation on the spot", "B4.2": "a seeking loop"}


def _never_charges(charge: dict[str, Any], ends: dict[str, Any] | None) -> str:
    if ends is None:  # the first and second editions' reports, kept as they were written
        return "The organiser (almost) never charges: its robots end when the battery runs out."
    return (
        f"The organiser (almost) never charges ({charge['code']} {pct(charge['share'])} of the "
        f"steps); on the validation episodes {pct(ends['battery'])} of its robots end with an "
        f"empty battery, {pct(ends['collision_moving'])} by a moving obstacle and "
        f"{pct(ends['collision'])} by a wall or stationary obstacle."
    )


def behaviour_story(a: dict[str, Any], ends: dict[str, Any] | None = None) -> str:
    """What the analysed organiser does; `ends` (the run's validation shares of each ending,
    data.json runs.*.validation) replaces a fixed sentence on its endings with their numbers."""
    use = by_family(a["behaviour_use"])
    task, avoid, charge, scout = (use.get(f) for f in FAMILIES)
    lines = []
    if task is not None:
        lines.append(f"The task behaviour {task['code']} runs {pct(task['share'])} of the time.")
    if charge is not None and charge["share"] >= USED:
        lines.append(
            f"Charging ({charge['code']}) takes {pct(charge['share'])} of the steps and is "
            f"switched on {charge['activations']} times, at a median battery level of "
            f"{num(charge['battery_on_entry'])} against {num(task['battery']) if task else '-'} "
            "on average during the task"
            + (
                ": the organiser charges when the battery is low, although charging earns nothing."
                if task is not None and charge["battery_on_entry"] < task["battery"] - 0.1
                else ": it tops the battery up in short bursts at almost any level rather "
                "than waiting for it to run low, although charging earns nothing."
            )
        )
    elif charge is not None:
        lines.append(_never_charges(charge, ends))
    if avoid is not None:
        if avoid["share"] >= USED and task is not None and avoid["front"] > 2 * task["front"]:
            lines.append(
                f"Avoidance ({avoid['code']}) is chosen with the front sensors at "
                f"{num(avoid['front'], 3)} on average against {num(task['front'], 3)} during the "
                "task: it is used when something is ahead."
            )
        elif avoid["share"] >= USED:
            lines.append(
                f"Avoidance ({avoid['code']}) runs {pct(avoid['share'])} of the time, but not "
                "markedly more when something is ahead: it is not used as avoidance."
            )
        else:
            lines.append(f"Avoidance ({avoid['code']}) is (almost) never chosen.")
    if scout is not None:
        if scout["share"] < USED:
            lines.append(
                f"Scouting ({scout['code']}) runs {pct(scout['share'])} of the time: it is "
                "(almost) never chosen."
            )
        elif task is not None and scout["front"] > 2 * task["front"] + 0.01:
            lines.append(
                f"Scouting ({scout['code']}) runs {pct(scout['share'])} of the time, chosen "
                f"with the front sensors at {num(scout['front'], 3)} on average against "
                f"{num(task['front'], 3)} during the task: the organiser runs scouting, "
                f"{SCOUTING_MOTION.get(scout['code'], 'its search motion')}, when something is "
                "ahead."
            )
        elif task is not None and scout["rear"] > 2 * task["rear"] + 0.01:
            lines.append(
                f"Scouting ({scout['code']}) runs {pct(scout['share'])} of the time, chosen "
                f"with the rear sensors at {num(scout['rear'], 3)} on average against "
                f"{num(task['rear'], 3)} during the task: when something is behind the robot, "
                "which is what the paper meant scouting for."
            )
        else:
            lines.append(
                f"Scouting ({scout['code']}) runs {pct(scout['share'])} of the time, not tied "
                "to anything seen behind the robot."
            )
    top = a["switches"][0] if a["switches"] else None
    if top is not None:
        pair = [
            s for s in a["switches"] if {s["source"], s["target"]} == {top["source"], top["target"]}
        ]
        if sum(s["count"] for s in pair) > 0.5 * sum(s["count"] for s in a["switches"]):
            lines.append(
                f"Most switches go back and forth between {top['source']} and {top['target']} "
                f"({sum(s['count'] for s in pair)} times in {a['episodes']} episodes)."
            )
    return " ".join(lines)


def main_cause(data: dict[str, Any]) -> str:
    """The commonest end of the basic measure-I organisers' robots, with its share."""
    keys = data["configs"]["basic/I"]["runs"]
    shares = {
        label: sum(data["runs"][k]["validation"][cause] for k in keys) / len(keys)
        for cause, label in (
            ("collision_moving", "a moving obstacle"),
            ("collision", "a wall or stationary obstacle"),
            ("battery", "an empty battery"),
        )
    }
    label = max(shares, key=lambda k: shares[k])
    return f"{label} ({pct(shares[label])} of robots)"
