"""`umevo run SPEC` / `umevo demo`: one experiment in this process, with a progress bar; the
summary and PNGs of the best individual's evaluation are `server.cli.summary`'s."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from core.evolution import EvolutionResult, GenerationSummary
from core.spec import ExperimentSpec
from server.cli.progress import ExperimentBar
from server.cli.summary import print_summary, replay_best, summary_json, write_pictures
from server.specs import load_spec_file
from server.storage.records import ExperimentRecord, ExperimentStatus


def run_spec_file(
    path: Path,
    out_dir: Path,
    as_json: bool,
    workers: int | None = None,
    yes: bool = False,
    command: str = "run",
) -> int:
    """Store the experiment, drive it with the coordinator and local processes, summarise.

    The spec's estimated compute is printed first; above UMEVO_CONFIRM_CORE_HOURS nothing
    starts unless ``yes`` (:class:`~server.cli.compute.NeedsConfirmation`).
    """
    from server.cli.compile_cache import compile_note, kernels_compiled
    from server.cli.compute import confirm_compute, estimate_line
    from server.cli.service import open_storage
    from server.coordinator import Coordinator
    from server.coordinator.background import config_from
    from server.execution.local import LocalExecutor
    from server.heap import freeze_startup_heap
    from server.settings import get_settings

    spec = load_spec_file(path).spec
    settings = get_settings()
    processes = settings.workers if workers is None else workers
    estimate = confirm_compute(spec, str(path), settings, yes, command)
    console = Console(stderr=as_json)
    line = estimate_line(estimate, processes or 1)
    if kernels_compiled() is False:
        line += "; " + compile_note(processes or 1, os.cpu_count() or 1)
    console.print(line, markup=False, highlight=False, soft_wrap=True)
    storage = open_storage(settings, migrate=False)
    experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    started = time.perf_counter()
    executor = LocalExecutor(processes)
    coordinator = Coordinator(storage, executor, config_from(settings))
    freeze_startup_heap()
    try:
        description = f"{spec.name} ({experiment.id})"
        with ExperimentBar(console, description, spec.ga.generations, disable=as_json) as bar:
            bar.show(0, None, "running")
            while coordinator.step(only=experiment.id):
                record = storage.get_experiment(experiment.id)
                bar.show(record.current_generation, record.best_fitness, record.status.value)
            record = storage.get_experiment(experiment.id)  # the last step's generation
            bar.show(record.current_generation, record.best_fitness, record.status.value)
    finally:
        coordinator.release_all()
        executor.close()
    wall_s = time.perf_counter() - started
    record = storage.get_experiment(experiment.id)
    if record.status != ExperimentStatus.COMPLETED:
        database = settings.resolved_database_url()
        print(f"umevo: {_unfinished(record, spec.ga.generations, database)}", file=sys.stderr)
        return 1
    result = stored_result(storage, experiment.id, spec)
    best = replay_best(result)
    pictures = write_pictures(spec, best, out_dir)
    if as_json:
        summary = summary_json(result, best, wall_s, pictures)
        print(json.dumps(summary | {"experiment_id": experiment.id}))
    else:
        print_summary(console, result, best, wall_s, pictures)
        console.print(f"stored as experiment {experiment.id} in {settings.resolved_database_url()}")
    return 0


def _unfinished(record: ExperimentRecord, generations: int, database: str) -> str:
    """Why this process stopped driving the experiment before it completed, and what next."""
    where = f"experiment {record.id} ({record.current_generation}/{generations} generations)"
    if record.status == ExperimentStatus.FAILED:
        return f"{where} failed: {record.error or 'no error recorded'}"
    if record.status in (ExperimentStatus.CANCELLED, ExperimentStatus.PAUSED):
        return (
            f"{where} was {record.status.value} from outside this run (the API or the "
            "dashboard), so there is nothing to summarise here"
        )
    return (
        f"{where} is being run by another coordinator on {database} (a umevo serve or umevo "
        f"coordinator on the same database); it goes on there: follow it with umevo watch "
        f"{record.id}, or set UMEVO_DATA_DIR to another folder to run here"
    )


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
