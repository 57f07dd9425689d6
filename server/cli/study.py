"""`umevo study paper`: run the paper's study through the service and write its report.

Without ``--server`` the service is embedded in this process (SQLite in ``--data-dir`` and
local processes, or RQ workers when UMEVO_REDIS_URL is set); with it, every run is submitted
to that server and evaluated by its workers. Runs are submitted idempotently, so an
interrupted study continues where it stopped when run again against the same database.
"""

from __future__ import annotations

import argparse
import datetime as dt
import difflib
import json
import os
import platform
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from core.study.plan import BUDGETS, DEFAULT_EDITION, EDITIONS, budget_for
from server.cli.remote import cli_failure, make_client
from server.client import DEFAULT_SERVER, Client, ClientError
from server.study.editions import edition_flag, paper_command, report_folder
from server.study.provenance import PROVENANCE, evolved_since, write_provenance
from server.study.run_cache import RUNS, RunCache
from server.study.runner import StudyError, embedded_client

#: The libraries whose releases can move a committed number: scipy's bootstrap and exact
#: tests, numpy's generators (and Holm's correction), numba's compiled simulator.
NUMERIC_LIBRARIES = ("numpy", "scipy", "statsmodels", "numba")


def library_versions() -> dict[str, str]:
    """The installed release of each numeric library, as provenance.json records them."""
    return {name: metadata.version(name) for name in NUMERIC_LIBRARIES}


def library_changes(out_dir: Path) -> list[str]:
    """Each numeric library whose installed release is not the one the committed report in
    out_dir was computed with, as "scipy 1.17.1 (report) vs 1.18.0 (here)"; [] where they
    match or the report does not say."""
    try:
        recorded = json.loads((out_dir / PROVENANCE).read_text())["machine"]["libraries"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    here = library_versions()
    return [
        f"{name} {recorded[name]} (report) vs {here[name]} (here)"
        for name in NUMERIC_LIBRARIES
        if name in recorded and recorded[name] != here[name]
    ]


def _compared() -> tuple[str, str]:
    """The files --check compares. The report's modules are imported only when a study runs:
    they load scipy.stats and matplotlib, most of the import time of every other `umevo`
    command (`umevo worker` and `umevo serve` included)."""
    from server.study.report import DATA, REPORT

    return (REPORT, DATA)


@contextmanager
def _client(args: argparse.Namespace) -> Iterator[Client]:
    if args.server:
        yield make_client(args)
        return
    with embedded_client(Path(args.data_dir) if args.data_dir else None) as client:
        yield client


def _run(args: argparse.Namespace, out_dir: Path, console: Console) -> float:
    """Run (or pick up) every experiment of the study and write the report; wall seconds."""
    from server.study.pipeline import planned_cost, run_paper_study
    from server.study.report import write_report

    budget = budget_for(args.budget, args.edition)
    cores = os.cpu_count() or 1
    cost = planned_cost(budget, cores)
    started = time.perf_counter()
    since = dt.datetime.now(dt.UTC).replace(microsecond=0)  # the server's times are to the s
    console.print(
        f"study paper, {budget.name} budget, edition {budget.edition}, on "
        f"{args.server or 'an embedded server'}: {cost['total_robot_steps']:.3g} robot-steps "
        f"in all, about {_hours(cost['estimated_hours'])} on {cores} cores at "
        f"{cost['robot_steps_per_core_s']:.2g} robot-steps/s per core"
    )
    with _client(args) as client, Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[runs]} runs done"),
        TimeElapsedColumn(),
        console=console,
    ) as progress:  # fmt: skip

        def phase(name: str, runs: list[Any]) -> Any:
            console.print(f"{name}: {len(runs)} experiments")
            task = progress.add_task(f"{name} generations", total=None, runs=0)

            def report(done: int, total: int, runs_done: int) -> None:
                progress.update(task, completed=done, total=total, runs=runs_done)

            return report

        outcome = run_paper_study(
            client, budget, phase, cores, _cache(args, out_dir, console), _max_running(args)
        )
    numbers = outcome.numbers
    wall_s = time.perf_counter() - started
    written = write_report(numbers, out_dir)
    command = paper_command(budget.name, budget.edition)
    span = _span_s(outcome.results.values())
    busy = busy_s(outcome.results.values())
    steps = outcome.cost["total_robot_steps"]
    entry = {
        "command": command,
        "server": args.server or "embedded",
        "finished_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "wall_s": round(wall_s, 1),
        "experiments_span_s": span,
        "experiments_busy_s": busy,
        "robot_steps": steps,
        "robot_steps_per_s": round(steps / busy) if busy else None,
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "libraries": library_versions(),
        },
    }
    evolved = evolved_since(outcome.results.values(), since)
    said = write_provenance(out_dir, entry, evolved)
    for path in written[:2]:
        console.print(f"wrote {path}")
    console.print(f"and {len(written) - 2} figures in {out_dir / 'figures'}; {wall_s:.0f} s")
    console.print(said, markup=False, highlight=False, soft_wrap=True)
    if busy:
        console.print(f"{steps:.3g} robot-steps planned, {steps / busy:.3g} per second of the runs")
    return wall_s


def _cache(args: argparse.Namespace, out_dir: Path, console: Console) -> RunCache | None:
    """The completed-runs folder (out_dir/runs): kept by default for the full budget, whose
    study outlasts one machine; never for --check, which must run every experiment."""
    keep = args.keep_runs if args.keep_runs is not None else args.budget == "full"
    if args.check or not keep:
        return None
    folder = out_dir / RUNS
    console.print(f"completed runs are kept in {folder} (and loaded from it when they match)")
    return RunCache(folder, lambda line: console.print(line, markup=False, highlight=False))


def _max_running(args: argparse.Namespace) -> int | None:
    """Runs unfinished at once: --max-running, else 4 per core for an embedded server (enough
    experiments to keep its cores busy across generation boundaries, few enough that runs end
    one after another and are kept as they end), else all at once on a --server."""
    if args.max_running is not None:
        return int(args.max_running)
    return None if args.server else 4 * (os.cpu_count() or 1)


def _hours(hours: float) -> str:
    return f"{hours * 60:.0f} min" if hours < 1 else f"{hours:.1f} h"


def _span_s(results: Any) -> float | None:
    """From the first experiment's start to the last one's end, as the server recorded them:
    what the study's runs took, even when this command only picked up finished runs."""
    starts = [dt.datetime.fromisoformat(r.started_at) for r in results if r.started_at]
    ends = [dt.datetime.fromisoformat(r.finished_at) for r in results if r.finished_at]
    if not starts or not ends:
        return None
    return round((max(ends) - min(starts)).total_seconds(), 1)


def busy_s(results: Any) -> float | None:
    """The time at least one of the study's experiments was running, as the server recorded
    them: the union of their (start, end) intervals. A study run across several sessions
    (the full budget, from its kept runs) spans days, but computed only while a run was open;
    the time a run lost with its machine computed is not counted."""
    intervals = sorted(
        (dt.datetime.fromisoformat(r.started_at), dt.datetime.fromisoformat(r.finished_at))
        for r in results
        if r.started_at and r.finished_at
    )
    if not intervals:
        return None
    total = 0.0
    start, end = intervals[0]
    for next_start, next_end in intervals[1:]:
        if next_start > end:
            total += (end - start).total_seconds()
            start, end = next_start, next_end
        else:
            end = max(end, next_end)
    total += (end - start).total_seconds()
    return round(total, 1)


def _differences(expected_dir: Path, actual_dir: Path) -> list[str]:
    problems = []
    for name in _compared():
        expected, actual = expected_dir / name, actual_dir / name
        if not expected.is_file():
            problems.append(f"{expected} does not exist")
            continue
        a, b = expected.read_text().splitlines(), actual.read_text().splitlines()
        if a != b:
            diff = difflib.unified_diff(a, b, str(expected), "regenerated", lineterm="", n=0)
            problems.append("\n".join(list(diff)[:40]))
    return problems


def check_failure(out_dir: Path, problems: list[str], budget: str, edition: int) -> list[str]:
    """What `--check` prints when the regenerated report differs: each difference, the
    library releases that differ from the report's, and how to accept an intended change."""
    lines = [f"umevo: the regenerated report differs from {out_dir}:", *problems]
    changes = library_changes(out_dir)
    if changes:
        lines.append(
            f"The report was computed with other library releases: {'; '.join(changes)}. "
            "Install those releases to compare like with like."
        )
    lines.append(
        f"If the change is intended, run '{paper_command(budget, edition)}' and commit the new "
        "report."
    )
    return lines


def _study(args: argparse.Namespace) -> int:
    console = Console(stderr=True)
    out_dir = Path(args.out or report_folder(args.budget, args.edition))
    try:
        if not args.check:
            _run(args, out_dir, console)
            return 0
        with tempfile.TemporaryDirectory(prefix="umevo-study-") as tmp:
            _run(args, Path(tmp), console)
            problems = _differences(out_dir, Path(tmp))
    except StudyError as exc:
        print(f"umevo: {exc}", file=sys.stderr)
        return 1
    except ClientError as exc:
        message, code = cli_failure(exc, args.token)
        print(f"umevo: {message}", file=sys.stderr)
        return code
    if problems:
        print(
            "\n".join(check_failure(out_dir, problems, args.budget, args.edition)), file=sys.stderr
        )
        return 1
    console.print(f"{out_dir}: {', '.join(_compared())} regenerate identically")
    return 0


def _spec(args: argparse.Namespace) -> int:
    from server.study.run_specs import study_run_spec

    budget = budget_for(args.budget, args.edition)
    command = f"umevo study spec {args.key}"
    command += f" --budget {args.budget}" if args.budget != "full" else ""
    command += edition_flag(args.edition)
    try:
        text = study_run_spec(budget, args.key, Path(args.report) if args.report else None, command)
    except StudyError as exc:
        print(f"umevo: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


def add_study_command(sub: Any) -> None:
    parent = sub.add_parser(
        "study",
        help="run the paper's study and write its report; print the spec of one of its runs",
    )
    which = parent.add_subparsers(dest="which", required=True, metavar="WHAT")
    study = which.add_parser(
        "paper", help="run the paper's study through the service and write its report"
    )
    study.add_argument(
        "--budget",
        choices=sorted(BUDGETS),
        default="reduced",
        help="reduced: a few minutes; full: the paper's Table I, over an hour on two cores "
        "(default %(default)s)",
    )
    study.add_argument(
        "--edition",
        type=int,
        choices=EDITIONS,
        default=DEFAULT_EDITION,
        help="1: the first edition's settings exactly; 2: more seeds, the tuned search, the "
        "selected organiser, the re-tuned baseline and the seeded GA; 3: the hand-coded family "
        "re-tuned per combination, the oracle's ceiling, GA against CMA-ES, tests that can "
        "decide (default %(default)s)",
    )
    study.add_argument(
        "--server",
        default=None,
        help=f"a running umevo server (e.g. {DEFAULT_SERVER}); default: embed one here",
    )
    study.add_argument("--token", default=None, help="API token for --server")
    study.add_argument("--data-dir", default=None, help="embedded server's data dir")
    study.add_argument(
        "--out",
        default=None,
        help=f"report folder (default docs/results/BUDGET for edition {DEFAULT_EDITION}, "
        "docs/results/edition-N/BUDGET for the others)",
    )
    study.add_argument(
        "--check",
        action="store_true",
        help="regenerate into a temporary folder and fail if README.md or data.json differ "
        "from --out",
    )
    study.add_argument(
        "--keep-runs",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="write each completed run to OUT/runs/ and load the runs found there whose spec "
        "matches, so the study can finish across machines (default: on for the full budget, "
        "off for reduced; never with --check). Delete OUT/runs/ after changing the model",
    )
    study.add_argument(
        "--max-running",
        type=_positive,
        default=None,
        help="at most this many runs unfinished at once, the next submitted as one ends, so "
        "an interrupted study has kept most of what it computed (default: 4 per core embedded, "
        "all at once with --server)",
    )
    study.set_defaults(handler=_study)

    spec = which.add_parser(
        "spec",
        help="print the exact, complete spec (YAML) of one run of the study, for umevo run",
    )
    spec.add_argument("key", help="the run, e.g. basic/I/seed-1 (an unknown one lists them)")
    spec.add_argument(
        "--budget",
        choices=sorted(BUDGETS),
        default="full",
        help="the study's budget (default %(default)s: the paper's Table I sizes)",
    )
    spec.add_argument(
        "--edition",
        type=int,
        choices=EDITIONS,
        default=DEFAULT_EDITION,
        help="the study's edition, 1, 2 or 3 (default %(default)s)",
    )
    spec.add_argument(
        "--report",
        default=None,
        help="the study's report folder, whose data.json records the search options its "
        "tuning chose (default: the committed one, docs/results/BUDGET for the default "
        "edition, docs/results/edition-N/BUDGET for the others)",
    )
    spec.set_defaults(handler=_spec)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of runs: give 1 or more")
    return value
