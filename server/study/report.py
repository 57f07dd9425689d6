"""The study report: README.md (from data.json alone), data.json and the PNG figures.

`render_markdown(data)` reads nothing but the numbers in `data`, so every figure in the text
can be traced to data.json, and data.json to the stored experiments (`server.study.numbers`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from core.evaluation.evaluate import world_for
from core.evaluation.organiser import genome_layout
from core.render.replay import render_replay
from core.render.study import render_bars, render_fitness_curves
from core.render.timeline import render_timeline
from core.study.plan import FAMILIES, combination_code
from server.study.numbers import StudyNumbers

REPORT = "README.md"
MEASURE_I_PANEL = "trained with measure I (sum over copies)"
MEASURE_II_PANEL = "trained with measure II (worst copy)"
DATA = "data.json"
FIGURES = "figures"


def write_report(numbers: StudyNumbers, out_dir: Path) -> list[Path]:
    """Write README.md, data.json and figures/ into out_dir; returns the paths written."""
    figures_dir = out_dir / FIGURES
    figures_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, png in render_figures(numbers).items():
        path = figures_dir / name
        path.write_bytes(png)
        written.append(path)
    data_path = out_dir / DATA
    data_path.write_text(json.dumps(numbers.data, indent=1, sort_keys=True) + "\n")
    report_path = out_dir / REPORT
    report_path.write_text(render_markdown(numbers.data))
    return [report_path, data_path, *written]


def render_figures(numbers: StudyNumbers) -> dict[str, bytes]:
    data, curves = numbers.data, numbers.curves
    configs = data["configs"]
    basic_i, basic_ii = "basic/I", "basic/II"
    hand = configs[basic_i]["hand_coded"]
    figures = {
        "basic-fitness.png": render_fitness_curves(
            {
                MEASURE_I_PANEL: {
                    "best": curves[basic_i]["best"],
                    "mean": curves[basic_i]["mean"],
                },
                MEASURE_II_PANEL: {
                    "best": curves[basic_ii]["best"],
                    "mean": curves[basic_ii]["mean"],
                },
            },
            references={
                MEASURE_I_PANEL: {"hand-coded (validation I)": hand["measure_i"]},
                MEASURE_II_PANEL: {
                    "hand-coded (validation II)": configs[basic_ii]["hand_coded"]["measure_ii"]
                },
            },
        ),
        "generality-fitness.png": render_fitness_curves(
            {
                "best fitness, 16 combinations (mean over seeds)": {
                    combination_code(tuple(configs[c]["behaviours"])): curves[c]["best"]
                    for c in data["generality"]
                }
            },
            bands=False,
        ),
        "generality-validation.png": render_bars(
            [combination_code(tuple(configs[c]["behaviours"])) for c in data["generality"]],
            {
                "evolved (validation, measure I)": (
                    [configs[c]["validation_i"]["mean"] for c in data["generality"]],
                    [configs[c]["validation_i"]["sd"] for c in data["generality"]],
                ),
                "hand-coded (validation, measure I)": (
                    [configs[c]["hand_coded"]["measure_i"] for c in data["generality"]],
                    [0.0] * len(data["generality"]),
                ),
            },
            ylabel="metres in the task behaviour",
            title="Fresh environments: evolved best vs hand-coded, per combination (digits = "
            "versions of B1..B4)",
        ),
        "scaling-fitness.png": render_fitness_curves(
            {
                "number of behaviours (P = 2)": {
                    row["label"]: curves[row["config"]]["best"]
                    for row in data["scaling"]
                    if row["degree"] == 2
                },
                "polynomial degree (4 behaviours)": {
                    row["label"]: curves[row["config"]]["best"]
                    for row in data["scaling"]
                    if row["behaviours"] == 4
                },
            }
        ),
    }
    spec = numbers.analysed.run.spec
    world = world_for(spec)
    trace = numbers.traces[0]
    figures["best-arena.png"] = render_replay(
        world, trace, title=f"{numbers.analysed.run.key}: best organiser, validation episode 1"
    )
    longest = int((trace.active >= 0).sum(axis=1).argmax())
    figures["best-timeline.png"] = render_timeline(
        trace,
        copy=longest,
        abstract_behaviours=genome_layout(spec.organiser).utility_behaviours,
        arena=world.arena.arena,
    )
    return figures


# -- markdown ----------------------------------------------------------------------------------


def _f(value: float | None, digits: int = 2) -> str:
    return "-" if value is None or value != value else f"{value:.{digits}f}"  # None, NaN: "-"


def _pct(value: float) -> str:
    return f"{100 * value:.0f} %"


def _ms(stats: dict[str, float], digits: int = 2) -> str:
    return f"{stats['mean']:.{digits}f} ± {stats['sd']:.{digits}f}"


def _pct_ms(stats: dict[str, float]) -> str:
    return f"{100 * stats['mean']:.0f} ± {100 * stats['sd']:.0f} %"


def _gens(values: list[int | None], limit: int) -> str:
    reached = [v for v in values if v is not None]
    if not reached:
        return f"not reached in {limit}"
    text = f"{sorted(reached)[len(reached) // 2]}"
    return text if len(reached) == len(values) else f"{text} ({len(reached)}/{len(values)} runs)"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def render_markdown(data: dict[str, Any]) -> str:
    budget, configs, runs = data["budget"], data["configs"], data["runs"]
    basic_i, basic_ii = configs["basic/I"], configs["basic/II"]
    hand = basic_i["hand_coded"]
    rnd = data["random_baseline"]
    n_seeds = len(budget["basic_seeds"])
    parts: list[str] = []
    add = parts.append

    add(f"# Results of the paper study ({budget['name']} budget)\n")
    add(
        "Generated by `umevo study paper --budget "
        f"{budget['name']}` from the experiments it ran through the umevo service; every "
        "number below is in `data.json`, which names the experiment each comes from. Do not "
        "edit by hand: run the command again.\n"
    )
    add(
        _table(
            ["setting", "value"],
            [
                ["population N", str(budget["population"])],
                [
                    "generations G (basic / generality and scaling)",
                    f"{budget['basic_generations']} / {budget['generality_generations']}",
                ],
                ["copies N_e", str(budget["copies"])],
                ["steps T (dt = 20 ms)", str(budget["steps"])],
                ["battery life T_B", f"{budget['battery_life_s']:g} s"],
                [
                    "seeds (basic / generality and scaling)",
                    f"{len(budget['basic_seeds'])} / {len(budget['generality_seeds'])}",
                ],
                [
                    "validation episodes (fresh moving-obstacle noise)",
                    str(data["validation_episodes"]),
                ],
                ["experiments", str(data["totals"]["runs"])],
                ["evaluations", f"{data['totals']['evaluations']:,}"],
            ],
        )
        + "\n"
    )
    reproduced = sum(r["replay_reproduces_stored_fitness"] for r in runs.values())
    add(
        f"Replaying each run's stored best chromosome with its stored generation seed gave its "
        f"stored fitness exactly in {reproduced} of {len(runs)} runs.\n"
    )
    add(
        "Fitness is the distance (m) travelled while the task behaviour is active. Measure I "
        "sums the N_e copies (eq. 10), measure II takes the worst copy (eq. 11). *Validation* "
        "re-evaluates an organiser on environments no evolution saw; it is the fair comparison, "
        "because the training fitness of a run's best individual is the best of many noisy "
        "draws.\n"
    )

    # -- basic runs ------------------------------------------------------------------------
    add("## 1. Basic runs: the quartet B1.1, B2.1, B3.1, B4.1\n")
    add("![fitness curves of the basic runs](figures/basic-fitness.png)\n")
    add(
        f"Lines: mean over {n_seeds} seeds; bands: lowest to highest seed. The dashed line is "
        "the hand-coded organiser's validation fitness on the same measure.\n"
    )
    rows = []
    for cfg in (basic_i, basic_ii):
        for key in cfg["runs"]:
            r = runs[key]
            v = r["validation"]
            rows.append(
                [
                    f"`{key}`",
                    _f(r["best_fitness"]),
                    str(r["best_generation"]),
                    _f(v["measure_i"]),
                    _f(v["measure_ii"]),
                    _pct(v["survival"]),
                    f"{_pct(v['collision'])} / {_pct(v['collision_moving'])} / "
                    f"{_pct(v['battery'])}",
                ]
            )
    for label, v in (
        ("hand-coded organiser", hand),
        (f"random organisers (mean of {rnd['organisers']})", rnd["mean"]),
        ("best random organiser (picked on one environment)", rnd["picked"]),
    ):
        rows.append(
            [
                label,
                "-",
                "-",
                _f(v["measure_i"]),
                _f(v["measure_ii"]),
                _pct(v["survival"]),
                f"{_pct(v['collision'])} / {_pct(v['collision_moving'])} / {_pct(v['battery'])}"
                if "collision" in v
                else "-",
            ]
        )
    add(
        _table(
            [
                "run",
                "training best",
                "found in generation",
                "validation I",
                "validation II",
                "robots surviving",
                "ended by wall / moving obstacle / battery",
            ],
            rows,
        )
        + "\n"
    )

    # -- analysis ----------------------------------------------------------------------------
    a = data["analysis"]
    add(f"## 2. The evolved organiser of `{a['run']}`\n")
    add(
        f"The basic measure-I run whose best organiser validated best, replayed on the first "
        f"{a['episodes']} validation episodes (all copies). The arena (paper Fig. 5 style; trails "
        "coloured by the active behaviour, a cross marks a collision, a square an empty "
        "battery):\n"
    )
    add("![arena replay of the best organiser](figures/best-arena.png)\n")
    add("Utilities, abstract variables and battery over time for its longest-lived copy:\n")
    add("![timeline of the best organiser](figures/best-timeline.png)\n")
    add("When each behaviour is chosen (means over the steps it was active):\n")
    add(
        _table(
            [
                "behaviour",
                "share of steps",
                "switched on",
                "battery when switched on (median)",
                "battery",
                "front sensors (sum)",
                "rear sensors (sum)",
            ],
            [
                [
                    u["code"],
                    _pct(u["share"]),
                    str(u["activations"]),
                    _f(u["battery_on_entry"]),
                    _f(u["battery"]),
                    _f(u["front"], 3),
                    _f(u["rear"], 3),
                ]
                for u in a["behaviour_use"]
            ],
        )
        + "\n"
    )
    add("The most frequent switches, with the median state they happened in:\n")
    add(
        _table(
            ["from", "to", "times", "battery", "front sensors (sum)"],
            [
                [s["source"], s["target"], str(s["count"]), _f(s["battery"]), _f(s["front"], 3)]
                for s in a["switches"]
            ],
        )
        + "\n"
    )
    add(
        "Dominant terms of the evolved polynomials, ranked by their mean absolute contribution "
        "|a·monomial| over the states the robot really visited (utilities recomputed from the "
        "recorded states "
        + ("match" if a["utilities_recomputed_match"] else "**do not match**")
        + " the ones the simulator used):\n"
    )
    rows = []
    for code, terms in a["dominant_terms"].items():
        for t in terms:
            rows.append(
                [code, t["monomial"], f"{t['coefficient']:+.3f}", f"{t['contribution']:.3f}"]
            )
    add(_table(["utility", "term", "coefficient", "mean contribution"], rows) + "\n")
    add("Abstract variables (eq. 9):\n")
    add("\n".join(f"- `{text}`" for text in a["abstract_variables"].values()) + "\n")
    add(_behaviour_story(a) + "\n")

    # -- measure I vs II ---------------------------------------------------------------------
    add("## 3. Fitness measure I against measure II\n")
    add(
        _table(
            [
                "trained with",
                "validation I",
                "validation II",
                "robots surviving",
                "runs beating the hand-coded organiser",
            ],
            [
                [
                    "measure I (sum)",
                    _ms(basic_i["validation_i"]),
                    _ms(basic_i["validation_ii"]),
                    _pct_ms(basic_i["survival"]),
                    f"{basic_i['beats_hand_coded']} of {n_seeds} (on I)",
                ],
                [
                    "measure II (min)",
                    _ms(basic_ii["validation_i"]),
                    _ms(basic_ii["validation_ii"]),
                    _pct_ms(basic_ii["survival"]),
                    f"{basic_ii['beats_hand_coded']} of {n_seeds} (on II)",
                ],
            ],
        )
        + "\n"
    )
    add(_measure_story(basic_i, basic_ii) + "\n")

    # -- generality --------------------------------------------------------------------------
    g_gens = budget["generality_generations"]
    add(f"## 4. Generality: all 16 combinations, {g_gens} generations each\n")
    add(
        "Digits give the version of B1 (wander), B2 (avoid), B3 (charge), B4 (scout): `1212` "
        "is B1.1, B2.2, B3.1, B4.2. Shares are of the validated best organisers' steps. "
        "*Threshold* = the hand-coded organiser's validation fitness for that combination; the "
        "generation given is the median over the runs that reached it.\n"
    )
    add("![best fitness of the 16 combinations](figures/generality-fitness.png)\n")
    add("![validation of the 16 combinations](figures/generality-validation.png)\n")
    rows = []
    for config in data["generality"]:
        c = configs[config]
        share = c["family_share"]
        rows.append(
            [
                combination_code(tuple(c["behaviours"])),
                _ms(c["best_fitness"]),
                _ms(c["validation_i"]),
                _f(c["hand_coded"]["measure_i"]),
                _pct_ms(c["survival"]),
                " / ".join(_pct(share[f]) for f in FAMILIES),
                _gens(c["generations_to_half_hand_coded"], g_gens),
                _gens(c["generations_to_hand_coded"], g_gens),
            ]
        )
    add(
        _table(
            [
                "combination",
                "training best",
                "validation I",
                "hand-coded (validation I)",
                "robots surviving",
                "wander / avoid / charge / scout",
                "generations to half the threshold",
                "generations to the threshold",
            ],
            rows,
        )
        + "\n"
    )
    add(_generality_story(data) + "\n")

    # -- scaling -----------------------------------------------------------------------------
    add("## 5. Scaling: more behaviours at once, and the polynomial degree\n")
    add(
        "Six behaviours: B1.1, B2.1, B2.2, B3.1, B4.1, B4.2; eight: both versions of every "
        "behaviour (two of them task behaviours; B3.2 then has a utility of its own, B3.1 the "
        "zero one). Same budget as the generality runs.\n"
    )
    add("![scaling](figures/scaling-fitness.png)\n")
    rows = []
    for row in data["scaling"]:
        c = configs[row["config"]]
        rows.append(
            [
                row["label"],
                str(c["genes"]),
                _ms(c["best_fitness"]),
                _ms(c["validation_i"]),
                _pct_ms(c["survival"]),
                _gens(c["generations_to_half_hand_coded"], g_gens),
                _gens(c["generations_to_hand_coded"], g_gens),
            ]
        )
    add(
        _table(
            [
                "organiser",
                "genes",
                "training best",
                "validation I",
                "robots surviving",
                "generations to half the threshold",
                "generations to the threshold",
            ],
            rows,
        )
        + "\n"
    )
    add(_scaling_story(data) + "\n")

    # -- results and conclusion ----------------------------------------------------------------
    add("## 6. Results\n")
    add(_results_text(data) + "\n")
    add("## 7. Conclusion\n")
    add(_conclusion_text(data) + "\n")
    return "\n".join(parts)


# -- the written parts: sentences chosen and filled from the numbers ----------------------------


USED = 0.01  # a behaviour running less than 1 % of the steps counts as unused


def _by_family(use: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The first behaviour of each family in the analysis (the quartet has one of each)."""
    out: dict[str, dict[str, Any]] = {}
    for u in use:
        out.setdefault(FAMILIES[int(u["code"][1]) - 1], u)
    return out


def _behaviour_story(a: dict[str, Any]) -> str:
    use = _by_family(a["behaviour_use"])
    task, avoid, charge, scout = (use.get(f) for f in FAMILIES)
    lines = []
    if task is not None:
        lines.append(f"The task behaviour {task['code']} runs {_pct(task['share'])} of the time.")
    if charge is not None and charge["share"] >= USED:
        lines.append(
            f"Charging ({charge['code']}) takes {_pct(charge['share'])} of the steps and is "
            f"switched on {charge['activations']} times, at a median battery level of "
            f"{_f(charge['battery_on_entry'])} against {_f(task['battery']) if task else '-'} "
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
                f"{_f(avoid['front'], 3)} on average against {_f(task['front'], 3)} during the "
                "task: it is used when something is ahead."
            )
        elif avoid["share"] >= USED:
            lines.append(
                f"Avoidance ({avoid['code']}) runs {_pct(avoid['share'])} of the time, but not "
                "markedly more when something is ahead: it is not used as avoidance."
            )
        else:
            lines.append(f"Avoidance ({avoid['code']}) is (almost) never chosen.")
    if scout is not None:
        if scout["share"] < USED:
            lines.append(
                f"Scouting ({scout['code']}) runs {_pct(scout['share'])} of the time: the GA "
                "found no use for it."
            )
        elif task is not None and scout["front"] > 2 * task["front"] + 0.01:
            lines.append(
                f"Scouting ({scout['code']}) runs {_pct(scout['share'])} of the time, chosen "
                f"with the front sensors at {_f(scout['front'], 3)} on average against "
                f"{_f(task['front'], 3)} during the task: the GA uses scouting's rotation on "
                "the spot to turn away from what is ahead, as an avoidance behaviour of its "
                "own making."
            )
        elif task is not None and scout["rear"] > 2 * task["rear"] + 0.01:
            lines.append(
                f"Scouting ({scout['code']}) runs {_pct(scout['share'])} of the time, chosen "
                f"with the rear sensors at {_f(scout['rear'], 3)} on average against "
                f"{_f(task['rear'], 3)} during the task: when something is behind the robot, "
                "which is what the paper meant scouting for."
            )
        else:
            lines.append(
                f"Scouting ({scout['code']}) runs {_pct(scout['share'])} of the time, not tied "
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


def _measure_story(basic_i: dict[str, Any], basic_ii: dict[str, Any]) -> str:
    ii_better_worst = basic_ii["validation_ii"]["mean"] > basic_i["validation_ii"]["mean"]
    ii_survives = basic_ii["survival"]["mean"] > basic_i["survival"]["mean"]
    text = (
        "Training on the worst copy (measure II) "
        + ("gave" if ii_better_worst else "did not give")
        + " a better worst copy on fresh environments than training on the sum "
        f"({_f(basic_ii['validation_ii']['mean'])} against "
        f"{_f(basic_i['validation_ii']['mean'])} m), and its robots survived "
        + ("more" if ii_survives else "less or as")
        + f" often ({_pct(basic_ii['survival']['mean'])} against "
        f"{_pct(basic_i['survival']['mean'])})."
    )
    if basic_ii["validation_i"]["mean"] < basic_i["validation_i"]["mean"]:
        text += (
            " On the sum it scores lower "
            f"({_f(basic_ii['validation_i']['mean'])} against "
            f"{_f(basic_i['validation_i']['mean'])} m)."
        )
    else:
        text += (
            " It scores as well or better on the sum too "
            f"({_f(basic_ii['validation_i']['mean'])} against "
            f"{_f(basic_i['validation_i']['mean'])} m)."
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


def _generality_story(data: dict[str, Any]) -> str:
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
        f"more than twice as far as random quartet utilities ({_f(random_mean)} m). The best "
        f"combination is `{best_code}` ({_f(best_value)} m), the weakest `{worst_code}` "
        f"({_f(worst_value)} m). Averaged over seeds the evolved organiser beats the "
        f"hand-coded one for its combination in {beats} of {len(rows)} combinations, and it "
        f"charges in {charging} of {len(rows)}."
    )


def _scaling_story(data: dict[str, Any]) -> str:
    configs = data["configs"]
    parts = []
    for row in data["scaling"]:
        c = configs[row["config"]]
        parts.append(f"{row['label']}: {_f(c['validation_i']['mean'])} m ({c['genes']} genes)")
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


def _results_text(data: dict[str, Any]) -> str:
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
        f"best travels {_ms(basic_i['validation_i'])} m in the task behaviour on fresh "
        f"environments (measure I): {versus_hand} the hand-coded organiser's "
        f"{_f(hand['measure_i'])} m, and {versus_random} the best of one generation of random "
        f"utilities ({_f(rnd['picked']['measure_i'])} m; {_f(rnd['mean']['measure_i'])} m for "
        "the average random organiser). The population mean of the last generation was "
        f"{_f(sum(last) / len(last))} m. "
    )
    auxiliary = [
        f"{_pct(share[f])} of their time {verb}"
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
    cause = _main_cause(data)
    text += (
        f" Their robots survive {_pct(basic_i['survival']['mean'])} of evaluations to the end; "
        f"the most common end is {cause}. The hand-coded "
        f"organiser's robots survive {_pct(hand['survival'])}, and "
        f"{_pct(hand['collision_moving'])} of them are struck by moving obstacles, which in "
        "this model do not see the robot."
    )
    return (
        text
        + f"\n\n**Generality.** {_generality_story(data)}\n\n**Scaling.** {_scaling_story(data)}"
    )


def _main_cause(data: dict[str, Any]) -> str:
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
    return f"{label} ({_pct(shares[label])} of robots)"


def _conclusion_text(data: dict[str, Any]) -> str:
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
        cause = _main_cause(data)
        weak.append(
            f"fewer than half of the evolved organisers' robots survive an evaluation "
            f"({_pct(basic_i['survival']['mean'])}); most often they end by {cause}"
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
