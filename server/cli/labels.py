"""`umevo tag | note | archive | delete`: labels on experiments of a running server, and
deleting them (``PATCH`` / ``DELETE /experiments/{id}``; the token is required)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from rich.console import Console

from server.cli.remote import _handler
from server.client import DEFAULT_SERVER, Client


def _show(console: Console, labels: dict[str, Any]) -> None:
    tags = ", ".join(labels["tags"]) or "no tags"
    state = "archived" if labels["archived"] else "not archived"
    note = labels["note"]
    line = (
        f"{labels['id']}: {tags}; {state}; note: {note!r}"
        if note
        else f"{labels['id']}: {tags}; {state}; no note"
    )
    console.print(line, markup=False, highlight=False, soft_wrap=True)


def _tag(args: argparse.Namespace, client: Client, console: Console) -> int:
    change = client.untag if args.remove else client.tag
    labels = change(args.id, *args.tags)
    _show(console, labels)
    return 0


def _note(args: argparse.Namespace, client: Client, console: Console) -> int:
    _show(console, client.note(args.id, args.text))
    return 0


def _archive(args: argparse.Namespace, client: Client, console: Console) -> int:
    for experiment_id in args.ids:
        _show(
            console, client.unarchive(experiment_id) if args.undo else client.archive(experiment_id)
        )
    return 0


def _delete(args: argparse.Namespace, client: Client, console: Console) -> int:
    for experiment_id in args.ids:
        experiment = client.experiment(experiment_id)
        what = (
            f"experiment {experiment_id} ({experiment['name']!r}, {experiment['status']}, "
            f"{experiment['current_generation']} generations stored)"
        )
        if not args.yes and not _confirmed(f"Delete {what} and everything stored of it? [y/N] "):
            print(
                f"umevo: {experiment_id} was not deleted (answer y to delete, or pass --yes)",
                file=sys.stderr,
            )
            return 1
        removed = client.delete(experiment_id)
        rows = sum(removed["rows"].values())
        console.print(f"deleted {what}: {rows} rows", markup=False, highlight=False, soft_wrap=True)
    return 0


def _confirmed(question: str) -> bool:
    print(question, end="", file=sys.stderr, flush=True)
    answer = sys.stdin.readline()
    if not answer:
        print(file=sys.stderr)
    return answer.strip().lower() in ("y", "yes")


def add_label_commands(subparsers: Any) -> None:
    """Add tag, note, archive and delete to the ``umevo`` subcommand parsers."""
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

    tag = subparsers.add_parser(
        "tag", parents=[common], help="add tags to an experiment (or --remove them)"
    )
    tag.add_argument("id", help="the experiment's id (umevo status lists them)")
    tag.add_argument("tags", nargs="+", help="tags: letters, digits and _ . : / + -")
    tag.add_argument("--remove", action="store_true", help="remove these tags instead")
    tag.set_defaults(handler=_handler(_tag))

    note = subparsers.add_parser("note", parents=[common], help="set an experiment's note")
    note.add_argument("id", help="the experiment's id")
    note.add_argument("text", help="the note ('' clears it)")
    note.set_defaults(handler=_handler(_note))

    archive = subparsers.add_parser(
        "archive",
        parents=[common],
        help="hide experiments from the default list (--undo: show them)",
    )
    archive.add_argument("ids", nargs="+", metavar="id", help="the experiments' ids")
    archive.add_argument("--undo", action="store_true", help="unarchive them")
    archive.set_defaults(handler=_handler(_archive))

    delete = subparsers.add_parser(
        "delete", parents=[common], help="delete finished experiments and everything stored of them"
    )
    delete.add_argument("ids", nargs="+", metavar="id", help="the experiments' ids")
    delete.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    delete.set_defaults(handler=_handler(_delete))
