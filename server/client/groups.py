"""The client's calls for sweeps (groups of experiments) and for experiment labels: tags,
notes, archiving and deletion. :class:`server.client.Client` has them all."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any
from urllib.parse import quote

from server.client.errors import SpecError, WaitTimeout
from server.client.progress import ProgressCallback
from server.client.results import import_pandas
from server.client.specs import SpecLike, spec_payload

FINAL = ("completed", "cancelled", "failed")
#: The DataFrame's columns besides the grid's fields (which come after ``configuration``).
SWEEP_COLUMNS = (
    "experiment_id",
    "name",
    "configuration",
    "seed",
    "status",
    "best_fitness",
    "current_generation",
    "generations",
)


def _segment(value: str) -> str:
    return quote(value, safe="")


class GroupCalls:
    """Sweeps and labels, on top of :meth:`Client._call`."""

    def _call(self, method: str, path: str, raw: bool = False, **kwargs: Any) -> Any:
        raise NotImplementedError  # Client's

    # -- sweeps --------------------------------------------------------------------------------

    def submit_sweep(
        self, sweep: SpecLike, idempotency_key: str | None = None, *, confirm: bool = False
    ) -> Any:
        """Submit a spec with a ``sweep`` section (a dict or a YAML/JSON file path): every
        experiment of its grid, as one group, or none. Returns the sweep (``id``,
        ``configurations``, ``members``). ``confirm=True`` starts a grid estimated above the
        server's UMEVO_CONFIRM_CORE_HOURS in all (``umevo sweep --yes``)."""
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        if confirm:
            headers["Confirm-Compute"] = "yes"
        try:
            return self._call("POST", "/sweeps", json=spec_payload(sweep), headers=headers)
        except ValueError as exc:
            raise SpecError(f"the sweep holds a value JSON cannot carry ({exc})") from exc

    def validate_sweep(self, sweep: SpecLike) -> Any:
        """What the sweep expands to and its estimated compute; nothing is stored."""
        return self._call("POST", "/sweeps/validate", json=spec_payload(sweep))

    def sweep(self, sweep_id: str) -> Any:
        return self._call("GET", f"/sweeps/{_segment(sweep_id)}")

    def sweeps(self, limit: int = 50, offset: int = 0) -> Any:
        return self._call("GET", "/sweeps", params={"limit": limit, "offset": offset})

    def sweep_frame(self, sweep_id: str) -> Any:
        """The sweep as a ``pandas.DataFrame``: one row per experiment, indexed by its
        position in the grid, with a column per grid field, then ``seed``, ``status``,
        ``best_fitness`` and progress. ``frame.groupby("configuration").best_fitness``
        summarises it by configuration."""
        pandas = import_pandas()
        return sweep_dataframe(pandas, self.sweep(sweep_id))

    def wait_sweep(
        self,
        sweep_id: str,
        *,
        timeout: float | None = None,
        progress: bool | ProgressCallback = False,
        poll_interval: float = 2.0,
    ) -> Any:
        """Block until every experiment of the sweep has ended (completed, cancelled or
        failed); returns the sweep as last read. ``progress=True`` prints a line when the
        counts change; :class:`WaitTimeout` after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        last = None
        while True:
            sweep = self.sweep(sweep_id)
            statuses = sweep["statuses"]
            if progress:
                line = ", ".join(f"{n} {status}" for status, n in statuses.items())
                if callable(progress):
                    progress(sweep)
                elif line != last:
                    print(f"{sweep_id}: {line}", file=sys.stderr)
                last = line
            if sum(statuses.get(s, 0) for s in FINAL) >= sweep["experiment_count"]:
                return sweep
            if deadline is not None and time.monotonic() >= deadline:
                raise WaitTimeout(
                    f"sweep {sweep_id} has not ended after {timeout} s ({last or statuses}); "
                    "wait again, or pass a longer timeout",
                    sweep,
                )
            time.sleep(poll_interval)

    # -- labels and deletion -------------------------------------------------------------------

    def label(
        self,
        experiment_id: str,
        *,
        add_tags: Sequence[str] = (),
        remove_tags: Sequence[str] = (),
        note: str | None = None,
        archived: bool | None = None,
    ) -> Any:
        """Change an experiment's labels in one call (each argument given); the labels
        after it: ``{id, tags, note, archived, archived_at, group_id}``."""
        body: dict[str, Any] = {}
        if add_tags:
            body["add_tags"] = list(add_tags)
        if remove_tags:
            body["remove_tags"] = list(remove_tags)
        if note is not None:
            body["note"] = note
        if archived is not None:
            body["archived"] = archived
        return self._call("PATCH", f"/experiments/{_segment(experiment_id)}", json=body)

    def tag(self, experiment_id: str, *tags: str) -> Any:
        return self.label(experiment_id, add_tags=tags)

    def untag(self, experiment_id: str, *tags: str) -> Any:
        return self.label(experiment_id, remove_tags=tags)

    def note(self, experiment_id: str, text: str) -> Any:
        """Set the experiment's note ("" clears it)."""
        return self.label(experiment_id, note=text)

    def archive(self, experiment_id: str) -> Any:
        """Hide it from the default list (``experiments(archived="any")`` still lists it)."""
        return self.label(experiment_id, archived=True)

    def unarchive(self, experiment_id: str) -> Any:
        return self.label(experiment_id, archived=False)

    def delete(self, experiment_id: str) -> Any:
        """Delete a completed, cancelled or failed experiment and everything stored of it
        (needs the token; irreversible). ``{id, deleted, rows}``: the rows per table."""
        return self._call("DELETE", f"/experiments/{_segment(experiment_id)}")


def sweep_dataframe(pandas: Any, sweep: Mapping[str, Any]) -> Any:
    """A sweep as the API gives it, one DataFrame row per experiment (see ``sweep_frame``)."""
    fields = list(sweep["fields"])
    labels = {c["index"]: c["label"] for c in sweep["configurations"]}
    rows = []
    for member in sweep["members"]:
        experiment = member["experiment"] or {}
        row: dict[str, Any] = {
            "position": member["position"],
            "experiment_id": experiment.get("id"),
            "name": experiment.get("name"),
            "configuration": labels[member["configuration_index"]],
            **{field: member["configuration"].get(field) for field in fields},
            "seed": member["seed"],
            "status": experiment.get("status", "deleted"),
            "best_fitness": experiment.get("best_fitness"),
            "current_generation": experiment.get("current_generation"),
            "generations": experiment.get("generations"),
        }
        rows.append(row)
    columns = ["position", *SWEEP_COLUMNS[:3], *fields, *SWEEP_COLUMNS[3:]]
    frame = pandas.DataFrame(rows, columns=columns)
    frame["best_fitness"] = frame["best_fitness"].astype(float)
    return frame.set_index("position")
