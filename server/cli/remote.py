"""`umevo submit | status | watch | results`: httpx clients of a running umevo server.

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
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import httpx
import yaml
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

DEFAULT_SERVER = "http://127.0.0.1:8000"
FINAL_STATUSES = ("completed", "cancelled", "failed")
TIMEOUT_S = 30.0


class RemoteError(Exception):
    """A request the server refused or could not answer; ``exit_code`` is the CLI's status."""

    def __init__(self, message: str, exit_code: int = 2, status_code: int | None = None) -> None:
        super().__init__(message)
        self.exit_code = exit_code
        self.status_code = status_code


class ApiClient:
    """The few calls the CLI needs, over any ``httpx.Client`` (a test passes a TestClient)."""

    def __init__(self, http: httpx.Client) -> None:
        self.http = http

    def _call(self, method: str, path: str, **kwargs: Any) -> Any:
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise RemoteError(
                f"cannot reach the umevo server at {self.http.base_url} ({exc}); is it "
                "running? Pass --server or set UMEVO_SERVER",
                exit_code=3,
            ) from exc
        if response.is_error:
            raise RemoteError(describe_error(response), status_code=response.status_code)
        return response.json()

    def submit(self, spec: Mapping[str, Any], idempotency_key: str | None = None) -> Any:
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        return self._call("POST", "/experiments", json=dict(spec), headers=headers)

    def experiment(self, experiment_id: str) -> Any:
        return self._call("GET", f"/experiments/{experiment_id}")

    def experiments(self, limit: int = 50) -> Any:
        return self._call("GET", "/experiments", params={"limit": limit})

    def generations(self, experiment_id: str) -> Any:
        return self._call("GET", f"/experiments/{experiment_id}/generations")

    def best(self, experiment_id: str) -> Any | None:
        try:
            return self._call("GET", f"/experiments/{experiment_id}/best")
        except RemoteError as exc:
            if exc.status_code == 404:  # the experiment exists (read first) but has no best yet
                return None
            raise


def describe_error(response: httpx.Response) -> str:
    """The server's error body as lines 'field: message (fix: ...)'."""
    try:
        body = response.json()
        items = body["detail"]
    except (ValueError, KeyError, TypeError):
        return f"the server answered {response.status_code}: {response.text[:500]}"
    if not isinstance(items, list):
        return f"the server answered {response.status_code}: {items}"
    lines = [f"the server refused the request ({response.status_code} {body.get('code', '')}):"]
    for item in items:
        field = item.get("field")
        message = item.get("message", "")
        lines.append(f"  {field}: {message}" if field else f"  {message}")
        fix = item.get("fix")
        if fix and fix not in message:
            lines.append(f"    fix: {fix}")
    return "\n".join(lines)


# -- configuration -----------------------------------------------------------------------------


def resolve_token(explicit: str | None) -> str | None:
    if explicit:
        return explicit
    if env := os.environ.get("UMEVO_API_TOKEN"):
        return env
    from server.api.token import read_token_file
    from server.settings import get_settings

    return read_token_file(get_settings().data_dir)


def make_client(args: argparse.Namespace) -> ApiClient:
    """The client for ``args.server`` / ``args.token`` (tests replace this function)."""
    headers = {}
    token = resolve_token(args.token)
    if token:
        headers["Authorization"] = f"Bearer {token}"
    return ApiClient(httpx.Client(base_url=args.server, headers=headers, timeout=TIMEOUT_S))


def load_spec_file(path: Path) -> dict[str, Any]:
    """A YAML or JSON spec file as a mapping (validated by the server, not here)."""
    if not path.is_file():
        raise RemoteError(f"no spec file at {path}; pass the path of a YAML or JSON spec")
    try:
        data: Any = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RemoteError(f"{path} is not valid YAML or JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise RemoteError(f"{path} must hold a mapping of spec fields, not {type(data).__name__}")
    return data


# -- commands ----------------------------------------------------------------------------------


def _submit(args: argparse.Namespace, client: ApiClient, console: Console) -> int:
    spec = load_spec_file(Path(args.spec))
    try:
        created = client.submit(spec, args.idempotency_key)
    except ValueError as exc:  # httpx refuses NaN / Infinity while encoding
        raise RemoteError(
            f"{args.spec} holds a value JSON cannot carry ({exc}); use finite numbers"
        ) from exc
    print(created["id"])
    return 0


def _fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def _status(args: argparse.Namespace, client: ApiClient, console: Console) -> int:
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
        ("elapsed", _fmt(experiment["timings"]["elapsed_s"], ".1f") + " s"),
        ("rejected results", str(experiment["rejected_results"])),
        ("error", experiment["error"] or "-"),
    ]:
        table.add_row(f"[bold]{key}", str(value))
    console.print(table)
    return 0


def _watch(args: argparse.Namespace, client: ApiClient, console: Console) -> int:
    experiment = client.experiment(args.id)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("best {task.fields[best]}"),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
        console=console,
    ) as progress:
        task = progress.add_task(
            experiment["name"],
            total=experiment["generations"],
            best="-",
            status=experiment["status"],
        )
        while True:
            progress.update(
                task,
                completed=experiment["current_generation"],
                best=_fmt(experiment["best_fitness"]),
                status=experiment["status"],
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


def _results(args: argparse.Namespace, client: ApiClient, console: Console) -> int:
    experiment = client.experiment(args.id)
    generations = client.generations(args.id)
    best = client.best(args.id)
    if args.json:
        print(
            json.dumps(
                {"experiment": experiment, "generations": generations["items"], "best": best}
            )
        )
        return 0
    table = Table(
        "generation",
        "best",
        "mean",
        "min",
        "std",
        "evaluations",
        "wall s",
        title=f"{experiment['name']} ({experiment['id']}, {experiment['status']})",
    )
    for g in generations["items"]:
        table.add_row(
            str(g["generation"]),
            _fmt(g["best"]),
            _fmt(g["mean"]),
            _fmt(g["min"]),
            _fmt(g["std"]),
            str(g["evaluations"]),
            _fmt(g["wall_s"], ".2f"),
        )
    console.print(table)
    if best is None:
        console.print("no generation has completed yet")
        return 0
    console.print(
        f"[bold]best[/] fitness {best['fitness']:.3f} (generation "
        f"{best['generation']}, individual {best['index']})"
    )
    for line in [*best["utilities"].values(), *best["abstract_variables"].values()]:
        console.print(f"  {line}", markup=False, highlight=False)
    return 0


# -- wiring ------------------------------------------------------------------------------------

Command = Callable[[argparse.Namespace, ApiClient, Console], int]


def _handler(command: Command) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        console = Console()
        try:
            return command(args, make_client(args), console)
        except RemoteError as exc:
            print(f"umevo: {exc}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:
            return 130

    return run


def add_remote_commands(subparsers: Any) -> None:
    """Add submit, status, watch and results to the ``umevo`` subcommand parsers."""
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
    submit.add_argument("spec")
    submit.add_argument(
        "--idempotency-key",
        default=None,
        help="retrying with the same key returns the same experiment",
    )
    submit.set_defaults(handler=_handler(_submit))

    status = subparsers.add_parser("status", parents=[common], help="list experiments, or show one")
    status.add_argument("id", nargs="?", default=None)
    status.add_argument("--json", action="store_true", help="print the server's JSON")
    status.set_defaults(handler=_handler(_status))

    watch = subparsers.add_parser(
        "watch", parents=[common], help="follow an experiment with a progress bar until it ends"
    )
    watch.add_argument("id")
    watch.add_argument("--interval", type=float, default=2.0, help="seconds between polls")
    watch.set_defaults(handler=_handler(_watch))

    results = subparsers.add_parser(
        "results", parents=[common], help="generation statistics and the best individual"
    )
    results.add_argument("id")
    results.add_argument("--json", action="store_true", help="print one JSON object")
    results.set_defaults(handler=_handler(_results))
