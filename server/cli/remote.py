"""`umevo submit | status | watch | results | pause | resume | cancel | extend`: httpx clients
of a running umevo server.

The server is ``--server`` (default ``UMEVO_SERVER`` or http://127.0.0.1:8000); the token is
``--token`` (default ``UMEVO_API_TOKEN``, else the token file of a local server's data_dir).
Errors print the server's field, message and fix; exit codes: 0 ok, 1 the experiment failed or
was cancelled (watch), 2 a refused request, 3 the server cannot be reached.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from server import specs
from server.cli.compute import YES_HELP, NeedsConfirmation, confirm_compute, estimate_line
from server.cli.progress import ExperimentBar, RunningClock
from server.cli.results import add_results_arguments, results_command
from server.cli.steer import HELP, RefusedTransition, steer_command
from server.client import (
    DEFAULT_SERVER,
    FINAL_STATUSES,
    Client,
    ClientError,
    NotFound,
    ServerUnreachable,
    SpecError,
    Unauthorized,
)
from server.client.client import find_token, local_token_file
from server.settings import get_settings


def cli_failure(exc: ClientError, explicit_token: str | None = None) -> tuple[str, int]:
    """What the CLI prints for an error of the client, and its exit code.

    A 401 names the CLI's ways to give the token (``--token``, ``UMEVO_API_TOKEN``, the token
    file of a local server), not the HTTP header the server's fix speaks of.
    """
    if isinstance(exc, ServerUnreachable):
        return f"{exc} Pass --server or set UMEVO_SERVER", 3
    if isinstance(exc, Unauthorized):
        return _token_advice(exc, explicit_token), 2
    if isinstance(exc, NotFound) and exc.field == "experiment":
        return f"{exc}\n  (umevo status lists the experiments and their ids)", 2
    return str(exc), 2


def _token_advice(exc: Unauthorized, explicit_token: str | None) -> str:
    _, source = find_token(explicit_token)
    path = local_token_file()
    where = (
        "'umevo serve' writes the token to <data_dir>/api-token, which the CLI reads from "
        f"{path} (set UMEVO_DATA_DIR to the server's data dir if it is elsewhere)"
    )
    if source is None:
        head = "this command needs the server's API token, and none was given"
        ways = f"pass --token TOKEN or set UMEVO_API_TOKEN; {where}"
    else:
        shown = "--token" if explicit_token else source
        head = f"the server does not know the API token from {shown}"
        ways = f"pass the server's token with --token TOKEN or UMEVO_API_TOKEN; {where}"
    lines = [
        f"the server refused the request ({exc.status} {exc.code}): {head}",
        f"  fix: {ways}",
    ]
    if exc.fix and "your own token" in exc.fix:
        lines.append("  (the server has per-user tokens: its operator gives you yours)")
    return "\n".join(lines)


def make_client(args: argparse.Namespace) -> Client:
    """The client for ``args.server`` / ``args.token`` (tests replace this function)."""
    return Client(args.server, args.token)


# -- commands ----------------------------------------------------------------------------------


def _submit(args: argparse.Namespace, client: Client, console: Console) -> int:
    path = Path(args.spec)
    try:
        loaded = specs.load_spec_file(path)  # the server validates it again
    except specs.SpecError as exc:
        raise SpecError(exc.render()) from None
    estimate = confirm_compute(loaded.spec, args.spec, get_settings(), args.yes, "submit")
    print(estimate_line(estimate), file=sys.stderr)  # stdout is the id alone
    # Asked here already (--yes, or within this machine's threshold); the server asks by its
    # own UMEVO_CONFIRM_CORE_HOURS, and only --yes answers it.
    created = client.submit(loaded.data, args.idempotency_key, confirm=args.yes)
    print(created["id"])
    return 0


WAITING = ("queued", "running")
NO_WORKERS = (
    "no live workers: nothing evaluates this experiment until a worker serves the server's "
    "queue {queue!r} (start one with umevo worker where Redis is reachable; README, Going "
    "distributed)"
)


def workers_note(client: Client, experiment: dict[str, Any]) -> str | None:
    """Why nothing may be computing a queued or running experiment: no live RQ worker serves
    the server's queue, or the server cannot tell (Redis unreachable); None otherwise."""
    if experiment["status"] not in WAITING:
        return None
    try:
        found = client.workers()
    except ServerUnreachable:
        raise
    except ClientError as exc:  # 503: the server cannot reach Redis
        return f"workers unknown: {exc}"
    if found.get("kind") != "rq":
        return None
    queue = found.get("queue")
    if any(queue in worker.get("queues", []) for worker in found.get("workers", [])):
        return None
    return NO_WORKERS.format(queue=queue)


def _fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def _status(args: argparse.Namespace, client: Client, console: Console) -> int:
    if args.id is None:
        page = client.experiments()
        if args.json:
            print(json.dumps(page))
            return 0
        table = Table("id", "name", "status", "progress", "best")
        for item in page["items"]:
            table.add_row(
                item["id"],
                item["name"],
                item["status"],
                f"{item['current_generation']}/{item['generations']}",
                _fmt(item["best_fitness"]),
            )
        console.print(table)
        console.print(f"{len(page['items'])} of {page['total']} experiments")
        return 0
    experiment = client.experiment(args.id)
    if args.json:
        print(json.dumps(experiment))
        return 0
    table = Table.grid(padding=(0, 2))
    for key, value in [
        ("id", experiment["id"]),
        ("name", experiment["name"]),
        ("status", experiment["status"]),
        (
            "progress",
            f"{experiment['current_generation']}/{experiment['generations']} "
            f"({experiment['progress']:.0%})",
        ),
        ("best fitness", _fmt(experiment["best_fitness"])),
        ("elapsed", _elapsed(experiment)),
        ("rejected results", _rejections(experiment)),
        ("error", experiment["error"] or "-"),
    ]:
        table.add_row(f"[bold]{key}", str(value))
    note = workers_note(client, experiment)
    if note is not None:
        table.add_row("[bold]workers", note)
    console.print(table)
    return 0


def _elapsed(experiment: dict[str, Any]) -> str:
    """'12.3 s running (time paused or queued not counted)', or 'not started'."""
    seconds = experiment["timings"]["elapsed_s"]
    if seconds is None:
        return "not started"
    return f"{seconds:.1f} s running (time paused or queued not counted)"


def _rejections(experiment: dict[str, Any]) -> str:
    """'20 (verification 1, quarantined 19) from 20 worker names', or '0'."""
    total = int(experiment["rejected_results"])
    by_reason = experiment.get("rejected_by_reason") or {}
    parts = [f"{reason} {count}" for reason, count in by_reason.items() if count]
    if not total or not parts:
        return str(total)
    workers = int(experiment.get("rejected_workers") or 0)
    named = f" from {workers} worker name{'s' if workers != 1 else ''}" if workers else ""
    return f"{total} ({', '.join(parts)}){named}"


def _watch(args: argparse.Namespace, client: Client, console: Console) -> int:
    experiment = client.experiment(args.id)
    # The clock starts from the stored generations' own time: the time paused is not in it.
    already_s = sum(g["wall_s"] or 0.0 for g in client.all_generations(args.id))
    bar = ExperimentBar(
        console,
        experiment["name"],
        experiment["generations"],
        running=RunningClock(already_s),
        show_status=True,
    )
    with bar:
        told: str | None = None
        while True:
            note = workers_note(client, experiment)
            if note != told and note is not None:  # once, above the bar, when it begins
                console.print(note, markup=False, highlight=False, soft_wrap=True)
            told = note
            bar.show(
                experiment["current_generation"], experiment["best_fitness"], experiment["status"]
            )
            if experiment["status"] in FINAL_STATUSES:
                break
            time.sleep(args.interval)
            experiment = client.experiment(args.id)
    status = experiment["status"]
    console.print(f"{experiment['id']} {status}; best fitness {_fmt(experiment['best_fitness'])}")
    if experiment["error"]:
        console.print(f"error: {experiment['error']}")
    return 0 if status == "completed" else 1


def _extend(args: argparse.Namespace, client: Client, console: Console) -> int:
    before = client.experiment(args.id)
    after = client.extend(args.id, args.generations, confirm=args.yes)
    console.print(
        f"{after['id']} extended from {before['generations']} to {after['generations']} "
        f"generations; {after['status']} at generation {after['current_generation']} "
        f"(follow it with umevo watch {after['id']})",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    return 0


# -- wiring ------------------------------------------------------------------------------------

Command = Callable[[argparse.Namespace, Client, Console], int]


def _handler(command: Command) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        console = Console()
        try:
            return command(args, make_client(args), console)
        except ClientError as exc:
            message, code = cli_failure(exc, args.token)
            print(f"umevo: {message}", file=sys.stderr)
            return code
        except NeedsConfirmation as exc:
            print(f"umevo: {exc}", file=sys.stderr)
            return exc.exit_code
        except RefusedTransition as exc:
            print(f"umevo: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            return 130

    return run


def add_remote_commands(subparsers: Any) -> None:
    """Add submit, status, watch, results, pause, resume, cancel and extend to ``umevo``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--server",
        default=os.environ.get("UMEVO_SERVER", DEFAULT_SERVER),
        help="server URL (default: UMEVO_SERVER or %(default)s)",
    )
    common.add_argument(
        "--token",
        default=None,
        help="API token (default: UMEVO_API_TOKEN or the data_dir token file)",
    )

    submit = subparsers.add_parser(
        "submit", parents=[common], help="submit a spec (YAML or JSON) to the server"
    )
    submit.add_argument("spec", help="experiment spec file, YAML or JSON")
    submit.add_argument(
        "--idempotency-key",
        default=None,
        help="retrying with the same key returns the same experiment",
    )
    submit.add_argument("--yes", action="store_true", help=YES_HELP)
    submit.set_defaults(handler=_handler(_submit))

    status = subparsers.add_parser("status", parents=[common], help="list experiments, or show one")
    status.add_argument(
        "id", nargs="?", default=None, help="an experiment's id (default: list them all)"
    )
    status.add_argument("--json", action="store_true", help="print the server's JSON")
    status.set_defaults(handler=_handler(_status))

    watch = subparsers.add_parser(
        "watch", parents=[common], help="follow an experiment with a progress bar until it ends"
    )
    watch.add_argument("id", help="the experiment's id (umevo status lists them)")
    watch.add_argument("--interval", type=float, default=2.0, help="seconds between polls")
    watch.set_defaults(handler=_handler(_watch))

    results = subparsers.add_parser(
        "results",
        parents=[common],
        help="what an experiment found: status, best fitness, its copies and dominant terms",
    )
    add_results_arguments(results)
    results.set_defaults(handler=_handler(results_command))

    for action in ("pause", "resume", "cancel"):
        steering = subparsers.add_parser(action, parents=[common], help=HELP[action])
        steering.add_argument("id", help="the experiment's id (umevo status lists them)")
        steering.set_defaults(handler=_handler(steer_command(action)))

    extend = subparsers.add_parser(
        "extend",
        parents=[common],
        help="give a completed, cancelled or paused experiment more generations",
    )
    extend.add_argument("id", help="the experiment's id (umevo status lists them)")
    extend.add_argument(
        "--generations",
        type=int,
        required=True,
        metavar="N",
        help="the new total of generations (more than it asks for now)",
    )
    extend.add_argument(
        "--yes",
        action="store_true",
        help="start generations the server estimates above its UMEVO_CONFIRM_CORE_HOURS",
    )
    extend.set_defaults(handler=_handler(_extend))
