"""The study report's figures, as PNG bytes keyed by file name, drawn from the study's numbers."""

from __future__ import annotations

from core.evaluation.evaluate import world_for
from core.evaluation.organiser import genome_layout
from core.render.replay import render_replay
from core.render.study import render_bars, render_fitness_curves
from core.render.timeline import render_timeline
from core.study.plan import combination_code
from server.study.numbers import StudyNumbers

MEASURE_I_PANEL = "trained with measure I (sum over copies)"
MEASURE_II_PANEL = "trained with measure II (worst copy)"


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
