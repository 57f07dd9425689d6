"""`umevo pause | resume | cancel ID`: steer an experiment on a server, as the dashboard does.

Each reads the experiment first (an unknown id is refused before anything is written), then
asks the server for the change with the API token, and says in one line what happened and
what to do next. A change the lifecycle forbids (anything to a completed, cancelled or failed
experiment) is refused with the experiment's status and exit code 2.
"""

from __future__ import annotations

import argparse
from typing import Any, Literal

from rich.console import Console

from server.client import Client, Conflict

Action = Literal["pause", "resume", "cancel"]
FINAL = ("completed", "cancelled", "failed")
_DONE = {"pause": "paused", "resume": "running", "cancel": "cancelled"}


class RefusedTransition(Exception):  # noqa: N818 (reads as what happened)
    """The experiment's status does not allow the change; the message says why and what next."""


def _progress(experiment: dict[str, Any]) -> str:
    return f"{experiment['current_generation']}/{experiment['generations']} generations"


def refusal(action: Action, experiment: dict[str, Any]) -> str:
    """Why ``action`` cannot apply to ``experiment`` (in a final status), and what to do."""
    eid, status = experiment["id"], experiment["status"]
    return (
        f"cannot {action} {eid}: it is {status} ({_progress(experiment)}), which is final; "
        f"its stored results stay (umevo results {eid}). To run it again, submit its spec "
        f"anew (umevo status {eid} --json shows it)"
    )


def steer(action: Action, client: Client, experiment_id: str) -> str:
    """Ask the server to ``action`` the experiment; the line to print. Raises
    :class:`RefusedTransition` for a change its status forbids."""
    before = client.experiment(experiment_id)
    if before["status"] in FINAL:
        raise RefusedTransition(refusal(action, before))
    if before["status"] == _DONE[action]:
        state = f"{before['status']} ({_progress(before)})"
        return f"{experiment_id} is already {state}; nothing changed"
    try:
        after = getattr(client, action)(experiment_id)
    except Conflict as exc:  # it reached a final status between the read and the write
        raise RefusedTransition(refusal(action, client.experiment(experiment_id))) from exc
    return _said(action, after)


def _said(action: Action, experiment: dict[str, Any]) -> str:
    eid, done = experiment["id"], _progress(experiment)
    if action == "pause":
        return (
            f"{eid} paused at {done} (a generation being evaluated is finished first); "
            f"umevo resume {eid} continues it"
        )
    if action == "resume":
        if experiment["status"] == "queued":
            return f"{eid} is queued ({done}); the coordinator starts it in turn"
        return f"{eid} running again from {done}; umevo watch {eid} follows it"
    return f"{eid} cancelled at {done}, for good; its stored results stay: umevo results {eid}"


def steer_command(action: Action) -> Any:
    def command(args: argparse.Namespace, client: Client, console: Console) -> int:
        console.print(steer(action, client, args.id), markup=False, highlight=False)
        return 0

    return command


HELP: dict[Action, str] = {
    "pause": "pause a queued or running experiment after its current generation",
    "resume": "continue a paused experiment on the server",
    "cancel": "stop an experiment for good (its stored results stay)",
}
