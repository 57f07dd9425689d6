"""The study report's figures, as PNG bytes keyed by file name, drawn from the study's numbers
and data.json's "statistics" section (the intervals the strip plots draw)."""

from __future__ import annotations

from typing import Any

import numpy as np

from core.evaluation.evaluate import Trace, world_for
from core.evaluation.organiser import genome_layout
from core.render.comparison import (
    render_effects,
    render_headroom,
    render_score_against_generation,
)
from core.render.manifold import render_manifold
from core.render.replay import render_replay
from core.render.study import render_fitness_curves, render_small_multiples, render_strips
from core.render.survival import render_survival
from core.render.timeline import busiest_window, render_timeline
from core.sim.world import N_FRONT_SENSORS
from core.study.plan import combination_code
from server.study.deaths import CAUSE_WORDS
from server.study.numbers import StudyNumbers
from server.study.oracle_text import ordered_arms
from server.study.significance import per_seed
from server.study.verdicts import p_text

MEASURE_I_PANEL = "trained with measure I (sum over copies)"
MEASURE_II_PANEL = "trained with measure II (worst copy)"
ZOOM_S = 3.0
FIGURE_NAMES = (
    "basic-fitness.png",
    "basic-validation.png",
    "generality-fitness.png",
    "generality-validation.png",
    "scaling-fitness.png",
    "best-arena.png",
    "best-timeline.png",
    "best-timeline-zoom.png",
    "manifold.png",
)


def _interval(statistics: dict[str, Any], config: str, value: str) -> tuple[float, float, float]:
    i = statistics["intervals"][config][value]
    return i["estimate"], i["low"], i["high"]


def _validation_strips(data: dict[str, Any], statistics: dict[str, Any]) -> dict[str, bytes]:
    configs = data["configs"]
    basic = {"basic/I": "measure_i", "basic/II": "measure_ii"}
    basic_labels = {c: f"{c} (validation {c.split('/')[1]})" for c in basic}
    codes = {c: combination_code(tuple(configs[c]["behaviours"])) for c in data["generality"]}
    return {
        "basic-validation.png": render_strips(
            {basic_labels[c]: per_seed(data, c, v) for c, v in basic.items()},
            {basic_labels[c]: _interval(statistics, c, v) for c, v in basic.items()},
            {basic_labels[c]: configs[c]["hand_coded"][v] for c, v in basic.items()},
            ylabel="metres in the task behaviour",
            title="Basic runs on fresh environments, each on the measure it was trained with",
        ),
        "generality-validation.png": render_strips(
            {codes[c]: per_seed(data, c, "measure_i") for c in data["generality"]},
            {codes[c]: _interval(statistics, c, "measure_i") for c in data["generality"]},
            {codes[c]: configs[c]["hand_coded"]["measure_i"] for c in data["generality"]},
            ylabel="metres in the task behaviour (validation I)",
            title="Fresh environments: every seed's evolved organiser and the hand-coded one, "
            "per combination (digits = versions of B1..B4)",
        ),
    }


#: The third edition's figures, beside FIGURE_NAMES.
THIRD_FIGURE_NAMES = (
    "search-comparison.png",
    "main-effects.png",
    "measure-ii.png",
    "headroom.png",
    "survival-by-cause.png",
)


def third_figures(data: dict[str, Any], statistics: dict[str, Any]) -> dict[str, bytes]:
    """Score against generation (GA vs CMA-ES) with the hand-coded band; the headroom; the
    factorial's main effects; measure II on its own axis; survival by cause of death."""
    out: dict[str, bytes] = {}
    comparison = data.get("search_comparison")
    if comparison:
        hand = comparison["hand_coded"]
        out["search-comparison.png"] = render_score_against_generation(
            {
                arm: {
                    seed: (row["generations"], row["scores"])
                    for seed, row in block["seeds"].items()
                }
                for arm, block in comparison["arms"].items()
            },
            (hand["mean"], hand["low"], hand["high"]),
            "re-tuned hand-coded organiser (95 % interval over episodes)",
            ylabel="measure I on the selection environments (m)",
            title="Best-so-far organiser against generation, at equal evaluations",
        )
    oracle = data.get("oracle")
    if oracle:
        out["headroom.png"] = render_headroom(
            {
                arm["label"].replace("the quartet ", "quartet\n"): (
                    arm["oracle"]["measure_i"],
                    arm["evolved"]["per_seed"],
                    arm["hand_coded"]["measure_i"],
                    _closed_note(arm["gap"]),
                )
                for arm in ordered_arms(oracle)
            },
            ylabel=f"measure I on {oracle['episodes']} broader-validation episodes (m)",
            title="Headroom to the oracle (a greedy look-ahead, not a bound): the share of it "
            "the evolved organisers close",
        )
    deaths = data.get("deaths")
    if deaths and "horizon_s" in deaths:
        out["survival-by-cause.png"] = survival_figure(deaths)
    effects = statistics["families"].get("factorial", [])
    out["main-effects.png"] = render_effects(
        {
            f"{r['factor']}.2 - {r['factor']}.1": (
                r["mean_effect"]["estimate"],
                r["mean_effect"]["low"],
                r["mean_effect"]["high"],
            )
            for r in effects
        },
        ylabel="validation I difference (m)",
        title="Main effect of each behaviour's version on the evolved organisers\n(mean over "
        "the other factors' settings, 95 % bootstrap interval)",
    )
    out["measure-ii.png"] = render_strips(
        {"basic/II": per_seed(data, "basic/II", "measure_ii")},
        {"basic/II": _interval(statistics, "basic/II", "measure_ii")},
        {"basic/II": data["configs"]["basic/II"]["hand_coded"]["measure_ii"]},
        ylabel="metres of the worst copy (validation II)",
        title="Measure II (the worst copy) on its own axis: runs trained with it",
    )
    return out


ARENA_LABELS = {"default": "default arena", "held_out": "held-out arena"}


def _survival_note(record: dict[str, Any] | None) -> str:
    if not record or record.get("p") is None:
        return "not tested"
    return f"log-rank Holm {p_text(record['p_holm'])}"


def survival_figure(deaths: dict[str, Any]) -> bytes:
    """data.json `deaths`: per arena, all endings and each cause (other endings censored), the
    evolved organisers' robots against the hand-coded organiser's."""
    rows = {}
    for arena, section in deaths["arenas"].items():
        groups = section["groups"]
        overall = next(r for r in section["comparison"] if r["what"] == "survival")
        by_cause = {r["cause"]: r for r in section.get("by_cause", [])}
        panels = {
            "all endings": (
                {
                    g: (v["survival"]["time_s"], v["survival"]["survival"])
                    for g, v in groups.items()
                },
                _survival_note(overall),
            )
        }
        for cause, words in CAUSE_WORDS.items():
            curves = {
                g: (
                    v["survival_by_cause"][cause]["time_s"],
                    v["survival_by_cause"][cause]["survival"],
                )
                for g, v in groups.items()
            }
            panels[f"killed by {words}"] = (curves, _survival_note(by_cause.get(cause)))
        rows[ARENA_LABELS.get(arena, arena)] = panels
    return render_survival(
        rows,
        deaths["horizon_s"],
        title=f"Kaplan-Meier survival on {deaths['episodes']} broader-validation episodes: "
        "evolved (pooled over seeds) against the re-tuned hand-coded organiser; per cause, the "
        "other endings censored",
    )


def _closed_note(gap: dict[str, Any]) -> str:
    if gap["closed"] is None:
        return "no headroom"
    if gap["low"] is None:
        return f"closed {100 * gap['closed']:.0f} %"
    return f"closed {100 * gap['closed']:.0f} % [{100 * gap['low']:.0f}, {100 * gap['high']:.0f}]"


def _visited(traces: list[Trace], behaviours: tuple[str, ...]) -> dict[str, Any]:
    """Per behaviour: (front-sensor sums, E) of the states met while it was the running one
    (the state the next choice was made in)."""
    fronts: dict[str, list[np.ndarray]] = {c: [] for c in behaviours}
    energies: dict[str, list[np.ndarray]] = {c: [] for c in behaviours}
    for trace in traces:
        for copy in range(trace.active.shape[0]):
            active = trace.active[copy]
            n = int(np.argmax(active < 0)) if (active < 0).any() else active.size
            running = active[: n - 1]  # the behaviour running when step t + 1 was decided
            front = trace.sensors[copy, 1:n, :N_FRONT_SENSORS].sum(axis=1)
            energy = trace.battery[copy, 1:n]
            for k, code in enumerate(behaviours):
                fronts[code].append(front[running == k])
                energies[code].append(energy[running == k])
    return {
        c: (np.concatenate(fronts[c]), np.concatenate(energies[c])) for c in behaviours if fronts[c]
    }


def render_figures(numbers: StudyNumbers, statistics: dict[str, Any]) -> dict[str, bytes]:
    data, curves = numbers.data, numbers.curves
    configs = data["configs"]
    figures = {
        "basic-fitness.png": render_fitness_curves(
            {
                MEASURE_I_PANEL: dict(curves["basic/I"]),
                MEASURE_II_PANEL: dict(curves["basic/II"]),
            },
            ylabel="training fitness (m)",
        ),
        "generality-fitness.png": render_small_multiples(
            {
                combination_code(tuple(configs[c]["behaviours"])): {
                    "best of the generation": curves[c]["best"],
                    "population mean": curves[c]["mean"],
                }
                for c in data["generality"]
            },
            ylabel="training fitness (m)",
            title="16 combinations: training fitness per generation, mean over seeds (lines) "
            "and lowest to highest seed (bands)",
        ),
        **_validation_strips(data, statistics),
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
    if data.get("edition", 1) >= 3:
        figures |= third_figures(data, statistics)
    spec = numbers.analysed.run.spec
    world = world_for(spec)
    layout = genome_layout(spec.organiser)
    trace = numbers.traces[0]
    figures["best-arena.png"] = render_replay(
        world, trace, title=f"{numbers.analysed.run.key}: best organiser, validation episode 1"
    )
    longest = int((trace.active >= 0).sum(axis=1).argmax())
    behaviours, arena = layout.utility_behaviours, world.arena.arena
    figures["best-timeline.png"] = render_timeline(trace, longest, behaviours, arena)
    figures["best-timeline-zoom.png"] = render_timeline(
        trace, longest, behaviours, arena, window_s=busiest_window(trace, longest, ZOOM_S)
    )
    visited = _visited(numbers.traces, layout.behaviours)
    every_front = np.concatenate([f for f, _ in visited.values()] or [np.zeros(1)])
    front_max = max(0.1, 1.1 * float(np.quantile(every_front, 0.99)))
    figures["manifold.png"] = render_manifold(
        layout,
        numbers.analysed_chromosome,  # the run's reported organiser
        front_max,
        visited=visited,
        title=f"{numbers.analysed.run.key}: the analysed organiser",
    )
    return figures
