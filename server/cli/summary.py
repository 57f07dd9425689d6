"""What `umevo run` / `umevo demo` (and `umevo results`) print and draw once an experiment has
finished: the fitness table, how each copy of the best organiser ended, its dominant terms,
and PNGs of its replay (the arena and one timeline per copy)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from core.evaluation.evaluate import Trace, replay, world_for
from core.evaluation.organiser import genome_layout
from core.evaluation.outcome import CopyOutcome, copy_outcomes, outcome_counts
from core.evolution import EvolutionResult
from core.spec import ExperimentSpec
from core.um.dominant import DOMINANT_TERMS, dominant_utilities
from core.um.genome import render_abstract_variables


@dataclass(frozen=True)
class BestReplay:
    """The best organiser re-run in the environment of the generation that found it."""

    trace: Trace
    outcomes: list[CopyOutcome]
    generation: int


def replay_organiser(
    spec: ExperimentSpec, chromosome: np.ndarray, generation: int, generation_seed: int
) -> BestReplay:
    """One chromosome re-run in generation ``generation``'s environment (its seed)."""
    trace = replay(spec, chromosome, generation_seed)
    return BestReplay(trace, copy_outcomes(trace, spec.resolved_arena()), generation)


def replay_best(result: EvolutionResult) -> BestReplay:
    best = result.best
    return replay_organiser(result.spec, best.best_chromosome, best.generation, best.seed)


def outcome_lines(best: BestReplay) -> list[str]:
    """How each copy of the best organiser ended, in plain words."""
    n = len(best.outcomes)
    lines = [
        f"how the best organiser's {n} copies ended, replayed in generation "
        f"{best.generation}'s environment: {outcome_counts(best.outcomes)}",
    ]
    lines += [f"  copy {o.copy}: {o.describe()}" for o in best.outcomes]
    lines.append("  (distance: metres travelled while a task behaviour ran; the fitness sums them)")
    return lines


def dominant_term_lines(spec: ExperimentSpec, chromosome: np.ndarray) -> list[str]:
    """The organiser's largest terms per utility polynomial, then its abstract variables."""
    layout = genome_layout(spec.organiser)
    lines = [f"dominant terms of the best organiser (largest {DOMINANT_TERMS} per utility):"]
    lines += [f"  {text}" for text in dominant_utilities(layout, chromosome).values()]
    lines += [f"  {text}" for text in render_abstract_variables(layout, chromosome).values()]
    return lines


def write_pictures(spec: ExperimentSpec, best: BestReplay, out_dir: Path) -> list[Path]:
    """best-arena.png and best-timeline-copy{c}.png for every copy, in out_dir."""
    from core.render.replay import render_replay  # late: matplotlib is slow to import
    from core.render.timeline import render_timeline

    world = world_for(spec)
    utility_behaviours = genome_layout(spec.organiser).utility_behaviours
    out_dir.mkdir(parents=True, exist_ok=True)
    arena_png = out_dir / "best-arena.png"
    arena_png.write_bytes(render_replay(world, best.trace))
    pictures = [arena_png]
    for outcome in best.outcomes:
        path = out_dir / f"best-timeline-copy{outcome.copy}.png"
        path.write_bytes(
            render_timeline(
                best.trace,
                copy=outcome.copy,
                abstract_behaviours=utility_behaviours,
                arena=world.arena.arena,
            )
        )
        pictures.append(path)
    return pictures


def summary_json(
    result: EvolutionResult, best: BestReplay, wall_s: float, pictures: list[Path]
) -> dict[str, Any]:
    top = result.best
    return {
        "experiment_id": None,
        "name": result.spec.name,
        "best_fitness": top.best,
        "best_generation": top.generation,
        "best_copies": [
            {
                "copy": o.copy,
                "ending": o.ending,
                "hit": o.hit,
                "end_s": o.end_s,
                "distance_m": o.distance_m,
                "text": o.describe(),
            }
            for o in best.outcomes
        ],
        "best_outcome": outcome_counts(best.outcomes),
        "history": [{"best": g.best, "mean": g.mean, "min": g.min} for g in result.history],
        "wall_s": wall_s,
        "pictures": [str(p) for p in pictures],
    }


def print_summary(
    console: Console,
    result: EvolutionResult,
    best: BestReplay,
    wall_s: float,
    pictures: list[Path],
) -> None:
    table = Table(title=f"{result.spec.name}: fitness per generation (m)")
    for column in ("generation", "best", "mean", "min", *result.spec.organiser.behaviours):
        table.add_column(column, justify="right")
    history = result.history
    shown = sorted({0, len(history) - 1, *range(0, len(history), max(1, len(history) // 10))})
    for g in (history[k] for k in shown):
        shares = [f"{100 * s:.0f}%" for s in g.behaviour_share]
        table.add_row(str(g.generation), f"{g.best:.3f}", f"{g.mean:.3f}", f"{g.min:.3f}", *shares)
    console.print(table)
    top = result.best
    console.print(
        f"best fitness {top.best:.3f} m in generation {top.generation}; {wall_s:.1f} s wall"
    )
    for line in outcome_lines(best):
        console.print(line, highlight=False)
    for line in dominant_term_lines(result.spec, top.best_chromosome):
        console.print(line, markup=False, highlight=False)
    for path in pictures:
        console.print(f"wrote {path}")
