"""The written parts of the study report: sentences chosen and filled from data.json's numbers."""

from __future__ import annotations

from typing import Any

from core.study.plan import FAMILIES, combination_code
from server.study.markdown import mean_sd, num, pct

USED = 0.01  # a behaviour running less than 1 % of the steps counts as unused


def by_family(use: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The first behaviour of each family in the analysis (the quartet has one of each)."""
    out: dict[str, dict[str, Any]] = {}
    for u in use:
        out.setdefault(FAMILIES[int(u["code"][1]) - 1], u)
    return out


def behaviour_story(a: dict[str, Any]) -> str:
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
        lines.append(
            "The organiser (almost) never charges: its robots end when the battery runs out."
        )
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
                f"Scouting ({scout['code']}) runs {pct(scout['share'])} of the time: the GA "
                "found no use for it."
            )
        elif task is not None and scout["front"] > 2 * task["front"] + 0.01:
            lines.append(
                f"Scouting ({scout['code']}) runs {pct(scout['share'])} of the time, chosen "
                f"with the front sensors at {num(scout['front'], 3)} on average against "
                f"{num(task['front'], 3)} during the task: the GA uses scouting's rotation on "
                "the spot to turn away from what is ahead, as an avoidance behaviour of its "
                "own making."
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
                f"({sum(s['count'] for s in pair)} times in {a['episodes']} episodes): the "
                "organiser alternates the two, often step by step, mixing their effects into "
                "something neither behaviour does on its own."
            )
    return " ".join(lines)


def measure_story(basic_i: dict[str, Any], basic_ii: dict[str, Any]) -> str:
    ii_better_worst = basic_ii["validation_ii"]["mean"] > basic_i["validation_ii"]["mean"]
    ii_survives = basic_ii["survival"]["mean"] > basic_i["survival"]["mean"]
    text = (
        "Training on the worst copy (measure II) "
        + ("gave" if ii_better_worst else "did not give")
        + " a better worst copy on fresh environments than training on the sum "
        f"({num(basic_ii['validation_ii']['mean'])} against "
        f"{num(basic_i['validation_ii']['mean'])} m), and its robots survived "
        + ("more" if ii_survives else "less or as")
        + f" often ({pct(basic_ii['survival']['mean'])} against "
        f"{pct(basic_i['survival']['mean'])})."
    )
    if basic_ii["validation_i"]["mean"] < basic_i["validation_i"]["mean"]:
        text += (
            " On the sum it scores lower "
            f"({num(basic_ii['validation_i']['mean'])} against "
            f"{num(basic_i['validation_i']['mean'])} m)."
        )
    else:
        text += (
            " It scores as well or better on the sum too "
            f"({num(basic_ii['validation_i']['mean'])} against "
            f"{num(basic_i['validation_i']['mean'])} m)."
        )
    spread = basic_ii["validation_i"]["sd"] > basic_i["validation_i"]["sd"]
    text += (
        " Its spread over seeds is "
        + ("larger" if spread else "not larger")
        + ", as one would expect if a single unlucky copy deciding an individual's fitness "
        "made selection noisier."
        if spread
        else " Its spread over seeds is not larger."
    )
    return text


def generality_story(data: dict[str, Any]) -> str:
    configs = data["configs"]
    random_mean = data["random_baseline"]["mean"]["measure_i"]
    rows = [(configs[c]["validation_i"]["mean"], c) for c in data["generality"]]
    best_value, best = max(rows)
    worst_value, worst = min(rows)
    learnt = sum(v > 2 * random_mean for v, _ in rows)
    beats = sum(
        configs[c]["validation_i"]["mean"] > configs[c]["hand_coded"]["measure_i"]
        for c in data["generality"]
    )
    charging = sum(configs[c]["family_share"]["charge"] >= USED for c in data["generality"])
    best_code = combination_code(tuple(configs[best]["behaviours"]))
    worst_code = combination_code(tuple(configs[worst]["behaviours"]))
    return (
        f"In {learnt} of the {len(rows)} combinations the evolved organisers travel, validated, "
        f"more than twice as far as random quartet utilities ({num(random_mean)} m). The best "
        f"combination is `{best_code}` ({num(best_value)} m), the weakest `{worst_code}` "
        f"({num(worst_value)} m). Averaged over seeds the evolved organiser beats the "
        f"hand-coded one for its combination in {beats} of {len(rows)} combinations, and it "
        f"charges in {charging} of {len(rows)}."
    )


def scaling_story(data: dict[str, Any]) -> str:
    configs = data["configs"]
    parts = []
    for row in data["scaling"]:
        c = configs[row["config"]]
        parts.append(f"{row['label']}: {num(c['validation_i']['mean'])} m ({c['genes']} genes)")
    text = "Validation fitness by organiser size: " + "; ".join(parts) + "."
    by_size = [
        configs[r["config"]]["validation_i"]["mean"] for r in data["scaling"] if r["degree"] == 2
    ]
    if len(by_size) >= 2:
        text += (
            " More behaviours at once "
            + ("did not hurt" if by_size[-1] >= by_size[0] else "cost fitness")
            + " at this budget."
        )
    return text


def results_text(data: dict[str, Any]) -> str:
    configs = data["configs"]
    basic_i = configs["basic/I"]
    hand = basic_i["hand_coded"]
    rnd = data["random_baseline"]
    n = len(basic_i["runs"])
    share = basic_i["family_share"]
    last = [data["runs"][k]["final_generation_mean"] for k in basic_i["runs"]]
    evolved = basic_i["validation_i"]["mean"]
    versus_hand = "above" if evolved > hand["measure_i"] else "below"
    versus_random = "above" if evolved > rnd["picked"]["measure_i"] else "not above"
    text = (
        f"**Basic runs.** Over {n} seeds the UM method evolved organisers for the quartet whose "
        f"best travels {mean_sd(basic_i['validation_i'])} m in the task behaviour on fresh "
        f"environments (measure I): {versus_hand} the hand-coded organiser's "
        f"{num(hand['measure_i'])} m, and {versus_random} the best of one generation of random "
        f"utilities ({num(rnd['picked']['measure_i'])} m; {num(rnd['mean']['measure_i'])} m for "
        "the average random organiser). The population mean of the last generation was "
        f"{num(sum(last) / len(last))} m. "
    )
    auxiliary = [
        f"{pct(share[f])} of their time {verb}"
        for f, verb in (("charge", "charging"), ("avoid", "avoiding"), ("scout", "scouting"))
    ]
    text += (
        "Only the task behaviour earned fitness; the evolved organisers spend "
        + ", ".join(auxiliary)
        + "."
    )
    if share["charge"] >= USED:
        text += (
            " Charging, which earns nothing, was discovered by the GA on its own, as the UM "
            "method promises."
        )
    else:
        text += " At this budget the GA did not discover charging."
    cause = main_cause(data)
    text += (
        f" Their robots survive {pct(basic_i['survival']['mean'])} of evaluations to the end; "
        f"the most common end is {cause}. The hand-coded "
        f"organiser's robots survive {pct(hand['survival'])}, and "
        f"{pct(hand['collision_moving'])} of them are struck by moving obstacles, which in "
        "this model do not see the robot."
    )
    return (
        text + f"\n\n**Generality.** {generality_story(data)}\n\n**Scaling.** {scaling_story(data)}"
    )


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


def conclusion_text(data: dict[str, Any]) -> str:
    configs = data["configs"]
    basic_i = configs["basic/I"]
    hand = basic_i["hand_coded"]
    share = basic_i["family_share"]
    discovered = [
        name
        for name, family in (("charging", "charge"), ("avoidance", "avoid"), ("scouting", "scout"))
        if share[family] >= USED
    ]
    if discovered:
        listed = ", ".join(discovered[:-1]) + (" and " if len(discovered) > 1 else "")
        found = "and the GA put " + listed + discovered[-1] + " to use on its own"
    else:
        found = "but the GA put no auxiliary behaviour to use"
    text = (
        "The utility manifold method evolved organisers of four behaviours for the simulated "
        f"Khepera with fitness for the task behaviour only, {found}. "
    )
    if basic_i["validation_i"]["mean"] > hand["measure_i"]:
        text += (
            "On environments they never saw, its organisers outperform a hand-coded rule of "
            "battery and front-sensor thresholds. "
        )
    else:
        text += (
            "On environments they never saw, its organisers do not reach a hand-coded rule of "
            "battery and front-sensor thresholds at this budget: the method finds working "
            "organisers without a designer, not yet better ones than a designer's. "
        )
    generality = data["generality"]
    random_mean = data["random_baseline"]["mean"]["measure_i"]
    learnt = sum(configs[c]["validation_i"]["mean"] > 2 * random_mean for c in generality)
    text += (
        f"The method worked in {learnt} of {len(generality)} combinations of behaviour versions "
        + (
            "without any change, which supports the paper's claim of generality. "
            if learnt == len(generality)
            else "without any change. "
        )
    )
    weak = []
    if basic_i["survival"]["mean"] < 0.5:
        cause = main_cause(data)
        weak.append(
            f"fewer than half of the evolved organisers' robots survive an evaluation "
            f"({pct(basic_i['survival']['mean'])}); most often they end by {cause}"
        )
    if share["scout"] < USED:
        weak.append("no evolved organiser made scouting (B4.x) pay")
    if weak:
        text += "What did not work: " + "; ".join(weak) + ". "
    text += (
        "Every number here regenerates from one command (`umevo study paper`), and each "
        "comes from an experiment stored by the service."
    )
    return text
