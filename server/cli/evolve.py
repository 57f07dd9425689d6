"""`umevo run SPEC` / `umevo demo`: one experiment in this process, with a progress bar; the
summary and PNGs of the best individual's evaluation are `server.cli.summary`'s."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from core.evolution import EvolutionResult, GenerationSummary
from core.spec import ExperimentSpec
from server.cli.progress import ExperimentBar, RunningClock
from server.cli.summary import print_summary, replay_best, summary_json, write_pictures
from server.specs import load_spec_file
from server.storage.records import ExperimentRecord, ExperimentStatus

#: What ends `umevo run` cleanly: Ctrl-C, `kill`, and a closed terminal.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def run_spec_file(
    path: Path,
    out_dir: Path,
    as_json: bool,
    workers: int | None = None,
    yes: bool = False,
    command: str = "run",
    resume: bool = False,
    generations: int | None = None,
) -> int:
    """Store the experiment, drive it with the coordinator and local processes, summarise.

    The spec's estimated compute is printed first; above UMEVO_CONFIRM_CORE_HOURS nothing
    starts unless ``yes`` (:class:`~server.cli.compute.NeedsConfirmation`). ``resume`` goes on
    with the stored experiment of the same name instead of starting one
    (`server.cli.resume`); ``generations`` replaces the spec's ``ga.generations``. A SIGINT
    (Ctrl-C), SIGTERM or SIGHUP stops the run: its processes end, the experiment is paused,
    and one line says what is stored and how to go on (exit 130).
    """
    from server.cli.compile_cache import compile_note, kernels_compiled
    from server.cli.compute import confirm_compute, estimate_line
    from server.cli.resume import ResumeRefused, resume_target
    from server.cli.service import open_storage
    from server.coordinator import Coordinator
    from server.coordinator.background import config_from
    from server.coordinator.identity import claim_identity
    from server.execution.local import LocalExecutor
    from server.heap import freeze_startup_heap
    from server.settings import get_settings

    spec = load_spec_file(path).spec
    if generations is not None:
        spec = with_generations(spec, generations)
    settings = get_settings()
    processes = settings.workers if workers is None else workers
    estimate = confirm_compute(spec, str(path), settings, yes, command)
    console = Console(stderr=as_json)
    line = estimate_line(estimate, processes or 1)
    if kernels_compiled(spec.evaluation.kernel) is False:
        line += "; " + compile_note(processes or 1, os.cpu_count() or 1)
    console.print(line, markup=False, highlight=False, soft_wrap=True)
    storage = open_storage(settings, migrate=False)
    if resume:
        try:
            experiment = resume_target(storage, spec, str(path), generations is not None)
        except ResumeRefused as refused:
            print(f"umevo: {refused}", file=sys.stderr)
            return 2
        console.print(
            f"resuming experiment {experiment.id} ({experiment.status}) at generation "
            f"{experiment.current_generation} of {spec.ga.generations}",
            markup=False,
            highlight=False,
        )
    else:
        _hint_paused(console, storage, spec, str(path), generations)
        experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    started = time.perf_counter()
    executor = LocalExecutor(processes)
    # The deployment's identity (its data directory's lock): a run killed outright leaves its
    # lease behind, and the next process of this data directory takes it back at once.
    identity = claim_identity(settings.data_dir)
    coordinator = Coordinator(
        storage,
        executor,
        config_from(settings),
        owner=identity.owner,
        predecessors=identity.predecessors,
    )
    freeze_startup_heap()
    stop = threading.Event()
    try:
        description = f"{spec.name} ({experiment.id})"
        # A resumed run's clock starts from its stored generations' own time, so the ETA is
        # the pace of the whole run, not of this process's share of it.
        already_s = sum(g.wall_s or 0.0 for g in storage.generation_history(experiment.id))
        with (
            stopping_on_signals(stop),
            ExperimentBar(
                console,
                description,
                spec.ga.generations,
                running=RunningClock(already_s),
                disable=as_json,
            ) as bar,
        ):
            bar.show(experiment.current_generation, experiment.best_fitness, "running")
            while not stop.is_set() and coordinator.step(only=experiment.id):
                record = storage.get_experiment(experiment.id)
                bar.show(record.current_generation, record.best_fitness, record.status.value)
            record = storage.get_experiment(experiment.id)  # the last step's generation
            bar.show(record.current_generation, record.best_fitness, record.status.value)
    except KeyboardInterrupt:  # a second Ctrl-C: stop at once, all the same
        stop.set()
    finally:
        # Once stopping, more Ctrl-C must not cut the cleanup short (orphaned processes, an
        # experiment left running).
        previous = (
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            if stop.is_set() and threading.current_thread() is threading.main_thread()
            else None
        )
        try:
            if stop.is_set():
                executor.terminate()
            coordinator.release_all()
            executor.close()
            identity.release()
            if stop.is_set():
                interrupted = _interrupted(storage, experiment.id, str(path), generations)
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
    if stop.is_set():
        return interrupted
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


def with_generations(spec: ExperimentSpec, generations: int) -> ExperimentSpec:
    """``spec`` asking for ``generations`` (ValidationError naming ga.generations if out of
    bounds)."""
    data = spec.model_dump(mode="json")
    data["ga"]["generations"] = generations
    return ExperimentSpec.model_validate(data)


@contextmanager
def stopping_on_signals(stop: threading.Event) -> Iterator[None]:
    """Within: SIGINT, SIGTERM and SIGHUP set ``stop`` (the run stops between two steps); a
    second SIGINT raises KeyboardInterrupt, which ends a step waiting in Python at once (a
    batch run inline, in a compiled kernel, still finishes first)."""

    def handle(signum: int, frame: object) -> None:
        if stop.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.set()

    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may handle signals (a run driven from a library's thread)
        return
    previous = {sig: signal.signal(sig, handle) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _hint_paused(
    console: Console, storage: Any, spec: ExperimentSpec, spec_path: str, generations: int | None
) -> None:
    """Say so when the newest experiment of this name is paused (an interrupted run, say):
    this command starts a new one, --resume would go on with it."""
    from server.cli.resume import go_on_command, latest_named

    latest = latest_named(storage, spec.name)
    if latest is not None and latest.status == ExperimentStatus.PAUSED:
        console.print(
            f"note: experiment {latest.id} of this name is paused at generation "
            f"{latest.current_generation}; this starts a new one from generation 0 "
            f"({go_on_command(spec_path, generations)} goes on with it instead)",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )


def _interrupted(storage: Any, experiment_id: str, spec_path: str, generations: int | None) -> int:
    """Pause the interrupted experiment and say in one line what is stored and how to go on."""
    from server.cli.resume import go_on_command, stored_range
    from server.events import experiment_event
    from server.storage import InvalidTransition

    record = storage.get_experiment(experiment_id)
    if record.status in (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING):
        try:
            record = storage.set_status(experiment_id, ExperimentStatus.PAUSED)
            experiment_event("paused", experiment_id, record.current_generation, by="interrupt")
        except InvalidTransition:  # it ended (completed, cancelled) in the meantime
            record = storage.get_experiment(experiment_id)
    total = record.spec["ga"]["generations"]
    line = (
        f"umevo: interrupted; experiment {record.id} is {record.status} with "
        f"{stored_range(record)} stored ({record.current_generation}/{total})"
    )
    if record.status == ExperimentStatus.PAUSED:
        line += f"; go on with: {go_on_command(spec_path, generations)}"
    with suppress(OSError):  # the terminal is gone (SIGHUP): the stored state says it all
        print(line, file=sys.stderr, flush=True)
    return 130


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
    from core.search.protocol import state_from_dict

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
    state = state_from_dict(experiment.ga_state)
    return EvolutionResult(spec=spec, history=tuple(history), state=state)
