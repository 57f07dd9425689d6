"""`umevo sweep FILE`: a grid of experiments from one file, as one group.

Without a server (no ``--server``, no ``UMEVO_SERVER``) the grid runs here, one experiment
after another on the local processes, and is stored in the local database like ``umevo
run``'s experiments (``umevo serve`` then shows it at ``#/sweeps/ID``). With a server it is
submitted there (``POST /sweeps``) and the command prints the sweep's id. Either way the
whole grid's estimated compute is printed first and, above ``UMEVO_CONFIRM_CORE_HOURS``,
nothing starts without ``--yes``.

The same sweep file is the same sweep: run again here, the command takes up the stored sweep
where it stopped (an interrupted one goes on, its paused experiments resumed, its completed ones
kept); submitted again, the server returns the sweep it stored (the file's digest is the
default ``--idempotency-key``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import threading
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from server.cli.compute import YES_HELP, NeedsConfirmation, estimate_line
from server.settings import Settings, get_settings
from server.specs import ComputeEstimate, describe_estimate
from server.specs.sweep import Sweep, describe_configuration, load_sweep_file


def confirm_sweep(sweep: Sweep, source: str, settings: Settings, yes: bool) -> ComputeEstimate:
    """The whole grid's estimate; :class:`NeedsConfirmation` above the threshold unless
    ``yes``."""
    estimate = ComputeEstimate(sweep.robot_steps(), settings.robot_steps_per_core_s)
    limit = settings.confirm_core_hours
    if yes or estimate.cpu_core_hours <= limit:
        return estimate
    raise NeedsConfirmation(
        f"{source} would take {describe_estimate(estimate)} over its {len(sweep.points)} "
        f"experiments: more than UMEVO_CONFIRM_CORE_HOURS={limit:g}, so nothing was started.\n"
        f"  To start it anyway, add --yes: umevo sweep {source} --yes\n"
        "  To make it cheaper, sweep fewer values or seeds, or lower the base spec's "
        "population, generations, copies or steps."
    )


def describe_sweep(sweep: Sweep) -> str:
    """'sigma-degree: 2 (ga.mutation_sigma) x 2 (organiser.degree) x 3 seeds = 12 experiments'."""
    sizes = [f"{len(values)} ({field})" for field, values in sweep.grid.items()]
    seeds = f"{len(sweep.seeds)} seed{'s' * (len(sweep.seeds) != 1)}"
    return f"{sweep.name}: {' x '.join([*sizes, seeds])} = {len(sweep.points)} experiments"


def run_sweep_command(args: argparse.Namespace) -> int:
    settings = get_settings()
    sweep = load_sweep_file(Path(args.file), settings.max_sweep_experiments)
    server = args.server or os.environ.get("UMEVO_SERVER")
    estimate = confirm_sweep(sweep, args.file, settings, args.yes)
    err = Console(stderr=True)
    err.print(describe_sweep(sweep), markup=False, highlight=False)
    processes = None if server else (args.workers or settings.workers or 1)
    err.print(estimate_line(estimate, processes), markup=False, highlight=False, soft_wrap=True)
    if args.dry_run:
        for point in sweep.points:
            print(point.spec.name)
        return 0
    if server:
        return _submit(args, sweep, server, err)
    return _run_here(sweep, args.file, settings, processes or 1, args.json, err)


def local_group_id(sweep: Sweep) -> str:
    """The id a sweep run here is stored under: the same sweep, the same group."""
    return f"swp-{sweep.digest[:24]}"


def _submit(args: argparse.Namespace, sweep: Sweep, server: str, err: Console) -> int:
    from server.cli.remote import cli_failure
    from server.client import Client, ClientError
    from server.specs.load import read_spec_file

    try:
        with Client(server, args.token) as client:
            created = client.submit_sweep(
                read_spec_file(Path(args.file)),
                args.idempotency_key or f"sweep-file-{sweep.digest}",
                confirm=args.yes,
            )
    except ClientError as exc:
        message, code = cli_failure(exc, args.token)
        print(f"umevo: {message}", file=sys.stderr)
        return code
    if args.json:
        print(json.dumps(created))
    else:
        print(created["id"])
        err.print(
            f"submitted {created['experiment_count']} experiments as sweep {created['id']}; "
            f"see {server.rstrip('/')}/#/sweeps/{created['id']}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    return 0


def _run_here(
    sweep: Sweep, source: str, settings: Settings, processes: int, as_json: bool, err: Console
) -> int:
    from server.api.services.sweeps import store
    from server.cli.evolve import stopping_on_signals
    from server.cli.service import open_storage
    from server.coordinator import Coordinator
    from server.coordinator.background import config_from
    from server.execution.local import LocalExecutor
    from server.storage.records import ExperimentStatus

    storage = open_storage(settings, migrate=False)
    group_id = local_group_id(sweep)
    stored = _stored(storage, group_id)
    group = store(storage, sweep, owner=None, group_id=group_id)
    if stored:
        err.print(_going_on(storage, group), markup=False, highlight=False, soft_wrap=True)
    started = time.perf_counter()
    executor = LocalExecutor(processes)
    coordinator = Coordinator(storage, executor, config_from(settings))
    generations = sum(point.spec.ga.generations for point in sweep.points)
    stop = threading.Event()
    try:
        with (
            stopping_on_signals(stop),
            Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[current]}"),
                TimeElapsedColumn(),
                console=err,
                disable=as_json,
            ) as progress,
        ):
            task = progress.add_task(f"sweep {group.id}", total=generations, current="")
            done = 0
            for member, point in zip(group.members, sweep.points, strict=True):
                if stop.is_set():
                    break
                progress.update(task, current=point.spec.name)
                while not stop.is_set() and coordinator.step(only=member.experiment_id):
                    record = storage.get_experiment(member.experiment_id)
                    progress.update(task, completed=done + record.current_generation)
                done += point.spec.ga.generations
                progress.update(task, completed=done)
    except KeyboardInterrupt:  # a second Ctrl-C: stop at once, all the same
        stop.set()
    finally:
        if stop.is_set():
            executor.terminate()
        coordinator.release_all()
        executor.close()
    if stop.is_set():
        print(f"umevo: {_interrupted(storage, group, settings, source)}", file=sys.stderr)
        return 130
    wall_s = time.perf_counter() - started
    records = [storage.get_experiment(m.experiment_id) for m in group.members]
    rows = [
        {
            "experiment_id": record.id,
            "configuration": point.configuration,
            "seed": point.seed,
            "status": record.status.value,
            "best_fitness": record.best_fitness,
        }
        for record, point in zip(records, sweep.points, strict=True)
    ]
    unfinished = [r for r in records if r.status != ExperimentStatus.COMPLETED]
    if as_json:
        print(json.dumps({"sweep_id": group.id, "experiments": rows, "wall_s": wall_s}))
    else:
        _print_table(Console(), sweep, rows)
        err.print(
            f"stored as sweep {group.id} in {settings.resolved_database_url()} ({wall_s:.0f} s); "
            f"'umevo serve' shows it at http://{settings.host}:{settings.port}/#/sweeps/{group.id}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    if unfinished:
        ids = ", ".join(f"{r.id} ({r.status.value})" for r in unfinished)
        print(f"umevo: {len(unfinished)} experiment(s) did not complete: {ids}", file=sys.stderr)
        return 1
    return 0


def _stored(storage: Any, group_id: str) -> bool:
    from server.storage import NotFound

    try:
        storage.get_group(group_id)
    except NotFound:
        return False
    return True


def _going_on(storage: Any, group: Any) -> str:
    """Resume the stored sweep's paused experiments (an interrupted run paused them) and say
    what is kept: 'going on with sweep swp-...: 1 of 4 completed, 3 paused resumed'."""
    from server.storage import ExperimentStatus, InvalidTransition

    completed = resumed = 0
    for member in group.members:
        record = storage.get_experiment(member.experiment_id)
        if record.status == ExperimentStatus.PAUSED:
            try:
                record = storage.set_status(record.id, ExperimentStatus.RUNNING)
            except InvalidTransition:  # cancelled meanwhile
                record = storage.get_experiment(record.id)
            resumed += record.status == ExperimentStatus.RUNNING
        completed += record.status == ExperimentStatus.COMPLETED
    return (
        f"going on with sweep {group.id}, stored from this file before: {completed} of "
        f"{len(group.members)} experiments completed (kept as they are), {resumed} paused "
        "resumed where they stopped"
    )


def _interrupted(storage: Any, group: Any, settings: Settings, source: str) -> str:
    """Pause the interrupted sweep's unfinished experiments (so that no coordinator takes
    them up unasked) and say what is stored and how to go on."""
    from server.storage import ExperimentStatus, InvalidTransition

    paused = 0
    completed = 0
    for member in group.members:
        record = storage.get_experiment(member.experiment_id)
        if record.status in (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING):
            try:
                record = storage.set_status(record.id, ExperimentStatus.PAUSED)
            except InvalidTransition:  # it ended meanwhile
                record = storage.get_experiment(record.id)
        paused += record.status == ExperimentStatus.PAUSED
        completed += record.status == ExperimentStatus.COMPLETED
    return (
        f"interrupted; sweep {group.id} has {completed} of {len(group.members)} experiments "
        f"completed and {paused} paused in {settings.resolved_database_url()}; to go on, run "
        f"the same command again (umevo sweep {source}: it takes up this sweep where it "
        "stopped), or resume them on a server of this data directory (umevo serve, then "
        "umevo resume ID or the dashboard's Resume)"
    )


def _print_table(console: Console, sweep: Sweep, rows: list[dict[str, Any]]) -> None:
    """One row per configuration: its best fitness over the seeds (median, min, max)."""
    table = Table(
        "configuration", "seeds", "median best", "min", "max", title=f"sweep {sweep.name}"
    )
    by_configuration: dict[str, list[float]] = {}
    for row in rows:
        label = describe_configuration(row["configuration"])
        by_configuration.setdefault(label, [])
        if row["best_fitness"] is not None:
            by_configuration[label].append(row["best_fitness"])
    for label, values in by_configuration.items():
        table.add_row(
            label,
            str(len(values)),
            *(
                ("-", "-", "-")
                if not values
                else (
                    f"{statistics.median(values):.3f}",
                    f"{min(values):.3f}",
                    f"{max(values):.3f}",
                )
            ),
        )
    console.print(table)


def add_sweep_command(subparsers: Any) -> None:
    sweep = subparsers.add_parser(
        "sweep",
        help="a grid of experiments over spec fields and seeds from one file, as one group",
        description="Expand FILE's sweep section (grid: {dotted.field: [values]}, seeds: "
        "[...]) to a grid of experiments. Without --server (or UMEVO_SERVER) they run here "
        "one after another and are stored in the local database; with one they are "
        "submitted there as one group. The same file is the same sweep: run again after an "
        "interruption, it goes on where it stopped.",
    )
    sweep.add_argument("file", help="a spec with a sweep section, YAML or JSON")
    sweep.add_argument(
        "--server",
        default=None,
        help="submit to this server instead of running here (default: UMEVO_SERVER if set)",
    )
    sweep.add_argument("--token", default=None, help="API token (with --server)")
    sweep.add_argument(
        "--idempotency-key",
        default=None,
        help="with --server: a retry with the same key returns the same sweep (default: the "
        "file's digest, so the same file is the same sweep)",
    )
    sweep.add_argument(
        "--workers", type=int, help="local evaluation processes (default UMEVO_WORKERS)"
    )
    sweep.add_argument(
        "--dry-run", action="store_true", help="print the experiments' names; run nothing"
    )
    sweep.add_argument("--json", action="store_true", help="print one JSON object")
    sweep.add_argument("--yes", action="store_true", help=YES_HELP)
    sweep.set_defaults(handler=run_sweep_command)
