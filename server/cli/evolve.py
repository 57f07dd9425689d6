"""`umevo run SPEC` / `umevo demo`: one experiment in this process, with a progress bar, a
summary table and PNGs of the best individual's evaluation."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from core.evaluation.evaluate import replay, world_for
from core.evaluation.organiser import genome_layout
from core.evolution import EvolutionResult, GenerationSummary
from core.spec import ExperimentSpec
from core.um.genome import render_abstract_variables, render_utilities

DOMINANT_TERMS = 6


def load_spec(path: Path) -> ExperimentSpec:
    """Read a YAML or JSON spec file and validate it."""
    if not path.exists():
        raise FileNotFoundError(f"no spec file at {path}")
    data: Any = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of spec fields, not {type(data).__name__}")
    return ExperimentSpec.model_validate(data)


def run_spec_file(path: Path, out_dir: Path, as_json: bool, workers: int | None = None) -> int:
    """Store the experiment, drive it with the coordinator and local processes, summarise."""
    from server.cli.service import open_storage
    from server.coordinator import Coordinator
    from server.coordinator.background import config_from
    from server.execution.local import LocalExecutor
    from server.heap import freeze_startup_heap
    from server.settings import get_settings

    spec = load_spec(path)
    settings = get_settings()
    storage = open_storage(settings, migrate=False)
    experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    console = Console(stderr=as_json)
    started = time.perf_counter()
    executor = LocalExecutor(settings.workers if workers is None else workers)
    coordinator = Coordinator(storage, executor, config_from(settings))
    freeze_startup_heap()
    try:
        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("best {task.fields[best]:.3f} m"),
            TimeElapsedColumn(),
            console=console,
            disable=as_json,
        ) as progress:
            task = progress.add_task(
                f"{spec.name} ({experiment.id})", total=spec.ga.generations, best=0.0
            )
            while coordinator.step(only=experiment.id):
                record = storage.get_experiment(experiment.id)
                progress.update(
                    task, completed=record.current_generation, best=record.best_fitness or 0.0
                )
    finally:
        coordinator.release_all()
        executor.close()
    wall_s = time.perf_counter() - started
    result = stored_result(storage, experiment.id, spec)
    pictures = _write_pictures(result, out_dir)
    if as_json:
        print(
            json.dumps(_summary_json(result, wall_s, pictures) | {"experiment_id": experiment.id})
        )
    else:
        _print_summary(console, result, wall_s, pictures)
        console.print(f"stored as experiment {experiment.id} in {settings.resolved_database_url()}")
    return 0


def stored_result(storage: Any, experiment_id: str, spec: ExperimentSpec) -> EvolutionResult:
    """Rebuild the run's history from the database: the numbers a user can query later."""
    from core.ga import GAState

    history = []
    for record in storage.generation_history(experiment_id):
        individuals = storage.get_individuals(experiment_id, record.generation)
        fitness = np.array([ind.fitness for ind in individuals], dtype=np.float64)
        best = int(np.argmax(fitness))
        shares = np.array(
            [[ind.behaviour_share[c] for c in spec.organiser.behaviours] for ind in individuals]
        )
        history.append(
            GenerationSummary(
                generation=record.generation,
                seed=record.seed,
                best=float(fitness[best]),
                mean=float(fitness.mean()),
                min=float(fitness.min()),
                std=float(fitness.std()),
                best_index=best,
                best_chromosome=np.array(individuals[best].chromosome),
                behaviour_share=shares.mean(axis=0),
            )
        )
    experiment = storage.get_experiment(experiment_id)
    state = GAState.from_dict(experiment.ga_state)
    return EvolutionResult(spec=spec, history=tuple(history), state=state)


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
    labels = [f"x[{code}]" for code in genome_layout(result.spec.organiser).utility_behaviours]
    timeline_png.write_bytes(render_timeline(trace, abstract_labels=labels))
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
    console.print(f"dominant terms of the best organiser (largest {DOMINANT_TERMS} per utility):")
    for code in layout.utility_behaviours:
        coefficients = np.abs(best.best_chromosome[layout.gene_slice(code)][: layout.n_monomials])
        threshold = float(np.sort(coefficients)[-min(DOMINANT_TERMS, len(coefficients))])
        text = render_utilities(layout, best.best_chromosome, precision=2, min_abs=threshold)[code]
        console.print(f"  {text}")
    for text in render_abstract_variables(layout, best.best_chromosome).values():
        console.print(f"  {text}")
    for path in pictures:
        console.print(f"wrote {path}")
