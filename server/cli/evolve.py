"""`umevo run SPEC` / `umevo demo`: one experiment in this process, with a progress bar, a
summary table and PNGs of the best individual's evaluation."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import yaml
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from core.evaluation.evaluate import replay, world_for
from core.evaluation.organiser import genome_layout
from core.evolution import EvolutionResult, GenerationSummary, evolve
from core.spec import ExperimentSpec
from core.um.genome import render_abstract_variables, render_utilities


def load_spec(path: Path) -> ExperimentSpec:
    """Read a YAML or JSON spec file and validate it."""
    if not path.exists():
        raise FileNotFoundError(f"no spec file at {path}")
    data: Any = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of spec fields, not {type(data).__name__}")
    return ExperimentSpec.model_validate(data)


def run_spec_file(path: Path, out_dir: Path, as_json: bool) -> int:
    spec = load_spec(path)
    console = Console(stderr=as_json)
    started = time.perf_counter()
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("best {task.fields[best]:.3f} m"),
        TimeElapsedColumn(),
        console=console,
        disable=as_json,
    ) as progress:
        task = progress.add_task(spec.name, total=spec.ga.generations, best=0.0)

        def advance(summary: GenerationSummary) -> None:
            progress.update(
                task, advance=1, best=max(summary.best, progress.tasks[0].fields["best"])
            )

        result = evolve(spec, on_generation=advance)
    wall_s = time.perf_counter() - started
    pictures = _write_pictures(result, out_dir)
    if as_json:
        print(json.dumps(_summary_json(result, wall_s, pictures)))
    else:
        _print_summary(console, result, wall_s, pictures)
    return 0


def _summary_json(result: EvolutionResult, wall_s: float, pictures: list[Path]) -> dict[str, Any]:
    best = result.best
    return {
        "experiment_id": None,
        "name": result.spec.name,
        "best_fitness": best.best,
        "best_generation": best.generation,
        "history": [{"best": g.best, "mean": g.mean, "min": g.min} for g in result.history],
        "wall_s": wall_s,
        "pictures": [str(p) for p in pictures],
    }


def _write_pictures(result: EvolutionResult, out_dir: Path) -> list[Path]:
    from core.render.replay import render_replay, render_timeline

    best = result.best
    trace = replay(result.spec, best.best_chromosome, best.seed)
    world = world_for(result.spec)
    out_dir.mkdir(parents=True, exist_ok=True)
    arena_png = out_dir / "best-arena.png"
    timeline_png = out_dir / "best-timeline.png"
    arena_png.write_bytes(render_replay(world, trace))
    timeline_png.write_bytes(render_timeline(trace))
    return [arena_png, timeline_png]


def _print_summary(
    console: Console, result: EvolutionResult, wall_s: float, pictures: list[Path]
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
    best = result.best
    layout = genome_layout(result.spec.organiser)
    console.print(
        f"best fitness {best.best:.3f} m in generation {best.generation}; {wall_s:.1f} s wall"
    )
    for text in render_utilities(layout, best.best_chromosome, precision=2, min_abs=0.5).values():
        console.print(f"  {text}")
    for text in render_abstract_variables(layout, best.best_chromosome).values():
        console.print(f"  {text}")
    for path in pictures:
        console.print(f"wrote {path}")
