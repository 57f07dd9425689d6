"""`Client`: the umevo REST API from Python, for notebooks, scripts, the CLI and the study::

    from server.client import Client

    client = Client("http://127.0.0.1:8000")   # token: UMEVO_API_TOKEN or ./data/api-token
    experiment = client.submit("examples/demo.yaml", idempotency_key="demo-1")
    done = client.wait(experiment["id"], progress=True, timeout=600)
    history = client.history(done["id"])         # numpy arrays: .best .mean .min .std
    frame = client.generations_frame(done["id"]) # pandas, when installed
    sweep = client.submit_sweep("examples/sweep.yaml")  # a grid of experiments, one group
    table = client.sweep_frame(sweep["id"])      # one row per experiment: fields, seed, best
    print(client.best_organiser(done["id"]))     # fitness and the utility polynomials
    trace = client.replay(done["id"])

Plain calls return the server's JSON (dicts and lists, as docs/API.md describes them);
``history`` and ``best_organiser`` shape it for analysis (:mod:`server.client.results`).
Every failure raises an exception of :mod:`server.client.errors`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Literal
from urllib.parse import quote

import httpx

from server.api.token import read_token_file, token_path
from server.client.errors import (
    ExperimentFailed,
    NotFound,
    ServerUnreachable,
    SpecError,
    WaitTimeout,
    api_error,
    is_umevo_error,
)
from server.client.groups import GroupCalls
from server.client.progress import ProgressCallback, bar, printer
from server.client.results import History, Organiser, dataframe, import_pandas
from server.client.specs import SpecLike, spec_payload
from server.settings import get_settings

DEFAULT_SERVER = "http://127.0.0.1:8000"
FINAL_STATUSES = ("completed", "cancelled", "failed")
TIMEOUT_S = 30.0
GENERATIONS_PAGE = 20_000  # the API's largest page


def find_token(explicit: str | None = None) -> tuple[str | None, str | None]:
    """The token to send and where it came from: ``explicit`` ('the token argument'), else
    ``UMEVO_API_TOKEN``, else the file ``<data_dir>/api-token`` that a local ``umevo serve``
    wrote (its path); ``(None, None)`` when there is none."""
    if explicit:
        return explicit, "the token argument"
    if env := os.environ.get("UMEVO_API_TOKEN"):
        return env, "UMEVO_API_TOKEN"
    path = local_token_file()
    token = read_token_file(path.parent)
    return (token, str(path)) if token else (None, None)


def resolve_token(explicit: str | None = None) -> str | None:
    """The token :func:`find_token` finds, or None."""
    return find_token(explicit)[0]


def local_token_file() -> Path:
    """The absolute path of the token file of a server on this machine with these settings:
    ``<UMEVO_DATA_DIR, default ./data>/api-token``."""
    return token_path(get_settings().data_dir).resolve()


class Client(GroupCalls):
    """A client of one umevo server.

    ``server`` is its URL (default ``UMEVO_SERVER`` or http://127.0.0.1:8000), or an
    ``httpx.Client`` already pointed at it (a FastAPI ``TestClient`` works too; its headers
    are used as they are). ``token`` defaults to ``UMEVO_API_TOKEN``, else the token file
    that ``umevo serve`` wrote in the local data_dir; reads need no token unless the server
    closes them.
    """

    def __init__(
        self,
        server: str | httpx.Client | None = None,
        token: str | None = None,
        *,
        timeout: float = TIMEOUT_S,
    ) -> None:
        if isinstance(server, httpx.Client):
            self.http = server
            return
        headers = {}
        if token := resolve_token(token):
            headers["Authorization"] = f"Bearer {token}"
        url = server or os.environ.get("UMEVO_SERVER", DEFAULT_SERVER)
        self.http = httpx.Client(base_url=url, headers=headers, timeout=timeout)

    @property
    def server(self) -> str:
        return str(self.http.base_url)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _call(self, method: str, path: str, raw: bool = False, **kwargs: Any) -> Any:
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.UnsupportedProtocol as exc:
            given = str(self.http.base_url).rstrip("/")
            raise ServerUnreachable(
                f"the server URL {given!r} does not start with http:// or https://; give it "
                f"whole (e.g. http://{given.split('://')[-1]}).",
                url=given,
            ) from exc
        except httpx.TransportError as exc:
            raise ServerUnreachable(
                f"cannot reach the umevo server at {self.http.base_url} ({exc}); is it running?",
                url=str(self.http.base_url),
            ) from exc
        if response.is_error:
            if response.status_code < 500 and not is_umevo_error(response):
                raise self._not_umevo(response, method, path)
            raise api_error(response)
        if raw:
            return response.content
        try:
            return response.json()
        except ValueError as exc:
            raise self._not_umevo(response, method, path) from exc

    def _not_umevo(self, response: httpx.Response, method: str, path: str) -> ServerUnreachable:
        """Another web server answered at the URL (HTML, or an error without umevo's body)."""
        kind = response.headers.get("content-type", "no content type")
        return ServerUnreachable(
            f"the server at {self.http.base_url} answered {method} {path} with "
            f"{response.status_code} ({kind}): it is not a umevo server; is the URL right?",
            url=str(self.http.base_url),
        )

    # -- experiments ---------------------------------------------------------------------------

    def submit(
        self, spec: SpecLike, idempotency_key: str | None = None, *, confirm: bool = False
    ) -> Any:
        """Submit ``spec`` (a dict, an ``ExperimentSpec``, or a YAML/JSON file path); returns
        the new experiment. With ``idempotency_key``, submitting again (after a lost answer,
        or from a rerun notebook) returns the experiment the first call created.
        ``confirm=True`` starts a spec estimated above the server's UMEVO_CONFIRM_CORE_HOURS
        (else :class:`ConfirmationRequired`), as ``umevo submit --yes``."""
        payload = spec_payload(spec)
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        if confirm:
            headers["Confirm-Compute"] = "yes"
        try:
            return self._call("POST", "/experiments", json=payload, headers=headers)
        except ValueError as exc:  # httpx refuses what JSON cannot carry
            raise SpecError(f"the spec holds a value JSON cannot carry ({exc})") from exc

    def experiment(self, experiment_id: str) -> Any:
        return self._call("GET", f"/experiments/{_segment(experiment_id)}")

    def experiments(
        self,
        limit: int = 50,
        offset: int = 0,
        status: str | None = None,
        *,
        archived: str = "false",
        tag: str | None = None,
        sweep: str | None = None,
    ) -> Any:
        """A page ``{items, total, limit, offset}`` of experiments, newest first: not
        archived ones unless ``archived`` is "true" (only those) or "any"; only those with
        ``tag`` or of the ``sweep``, if given."""
        params: dict[str, Any] = {"limit": limit, "offset": offset}
        if status is not None:
            params["status"] = status
        if archived != "false":
            params["archived"] = archived
        if tag is not None:
            params["tag"] = tag
        if sweep is not None:
            params["sweep"] = sweep
        return self._call("GET", "/experiments", params=params)

    def pause(self, experiment_id: str) -> Any:
        return self._call("POST", f"/experiments/{_segment(experiment_id)}/pause")

    def resume(self, experiment_id: str) -> Any:
        return self._call("POST", f"/experiments/{_segment(experiment_id)}/resume")

    def cancel(self, experiment_id: str) -> Any:
        return self._call("POST", f"/experiments/{_segment(experiment_id)}/cancel")

    def workers(self) -> Any:
        """The server's evaluation workers (``GET /workers``): its local pool, or the live RQ
        workers and the queue it dispatches to."""
        return self._call("GET", "/workers")

    def extend(self, experiment_id: str, generations: int, *, confirm: bool = False) -> Any:
        """Give a completed, cancelled or paused experiment ``generations`` generations in
        all; it goes on from its stored GA state (``POST /experiments/{id}/extend``). It is
        admitted as a submission is: ``confirm=True`` starts generations estimated above the
        server's UMEVO_CONFIRM_CORE_HOURS (else :class:`ConfirmationRequired`), and the
        token's quotas hold (:class:`QuotaExceeded`)."""
        return self._call(
            "POST",
            f"/experiments/{_segment(experiment_id)}/extend",
            json={"generations": generations},
            headers={"Confirm-Compute": "yes"} if confirm else {},
        )

    def wait(
        self,
        experiment_id: str,
        *,
        timeout: float | None = None,
        progress: bool | Literal["bar"] | ProgressCallback = False,
        poll_interval: float = 1.0,
    ) -> Any:
        """Block until the experiment completes; returns it as last read.

        ``progress``: True prints a line to stderr whenever the generation or the best
        fitness changes; ``"bar"`` draws a progress bar with an ETA and the best fitness (a
        widget in a notebook); a callable is called with the experiment at every poll. Raises
        :class:`ExperimentFailed` when it ends failed or cancelled, and :class:`WaitTimeout`
        after ``timeout`` seconds (the experiment runs on).
        """
        if progress == "bar":
            show: ProgressCallback | None = bar()
        elif progress is True:
            show = printer()
        else:
            show = progress or None
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            experiment = self.experiment(experiment_id)
            if show is not None:
                show(experiment)
            status = experiment["status"]
            if status == "completed":
                return experiment
            if status in FINAL_STATUSES:
                raise ExperimentFailed(
                    f"experiment {experiment_id} ended {status}: "
                    f"{experiment.get('error') or 'no error recorded'}",
                    experiment,
                )
            if deadline is not None and time.monotonic() >= deadline:
                raise WaitTimeout(
                    f"experiment {experiment_id} is still {status} after {timeout} s "
                    f"({experiment['current_generation']}/{experiment['generations']} "
                    "generations); wait again, or pass a longer timeout",
                    experiment,
                )
            pause_s = poll_interval
            if deadline is not None:
                pause_s = max(0.0, min(pause_s, deadline - time.monotonic()))
            time.sleep(pause_s)

    # -- results -------------------------------------------------------------------------------

    def generations(self, experiment_id: str, limit: int = 1000, offset: int = 0) -> Any:
        """One page ``{items, total, limit, offset}`` of generations, as the API gives it."""
        return self._call(
            "GET",
            f"/experiments/{_segment(experiment_id)}/generations",
            params={"limit": limit, "offset": offset},
        )

    def all_generations(self, experiment_id: str) -> list[dict[str, Any]]:
        """Every generation stored so far (all pages), oldest first."""
        items: list[dict[str, Any]] = []
        while True:
            page = self.generations(experiment_id, limit=GENERATIONS_PAGE, offset=len(items))
            items.extend(page["items"])
            if not page["items"] or len(items) >= page["total"]:
                return items

    def history(self, experiment_id: str) -> History:
        """best, mean, min and std fitness per completed generation, as numpy arrays."""
        return History.of(self.all_generations(experiment_id))

    def generations_frame(self, experiment_id: str) -> Any:
        """Every stored generation as a ``pandas.DataFrame`` indexed by generation (needs
        pandas: :class:`MissingDependency` names the install when it is missing)."""
        import_pandas()  # before any request: a missing pandas is said first
        return dataframe(self.all_generations(experiment_id))

    def individuals(
        self,
        experiment_id: str,
        generation: int,
        limit: int = 50,
        offset: int = 0,
        chromosomes: bool = True,
    ) -> Any:
        """One page ``{items, total, limit, offset}`` of a generation's individuals by index
        (fitness, copies, and the chromosome unless ``chromosomes=False``)."""
        return self._call(
            "GET",
            f"/experiments/{_segment(experiment_id)}/generations/{generation}/individuals",
            params={"limit": limit, "offset": offset, "chromosomes": chromosomes},
        )

    def best(self, experiment_id: str) -> Any | None:
        """The best individual so far as the API gives it, or None while no generation has
        completed."""
        try:
            return self._call("GET", f"/experiments/{_segment(experiment_id)}/best")
        except NotFound:
            self.experiment(experiment_id)  # an unknown experiment is NotFound, raised here
            return None

    def best_organiser(self, experiment_id: str) -> Organiser | None:
        """The best organiser so far (chromosome as an array, readable polynomials), or None
        while no generation has completed."""
        best = self.best(experiment_id)
        return None if best is None else Organiser.of(experiment_id, best)

    def replay(
        self,
        experiment_id: str,
        generation: int | None = None,
        individual: int | None = None,
        stride: int | None = None,
    ) -> Any:
        """The full trace of one individual re-evaluated (default: the best so far; with only
        ``generation``, that generation's fittest); docs/API.md describes its fields."""
        params = _present(generation=generation, individual=individual, stride=stride)
        return self._call("GET", f"/experiments/{_segment(experiment_id)}/replay", params=params)

    def replay_png(
        self, experiment_id: str, generation: int | None = None, individual: int | None = None
    ) -> bytes:
        """The replayed copies' trails in the arena as PNG bytes (same defaults as replay)."""
        params = _present(generation=generation, individual=individual)
        return bytes(
            self._call(
                "GET",
                f"/experiments/{_segment(experiment_id)}/replay/arena.png",
                params=params,
                raw=True,
            )
        )


def _segment(experiment_id: str) -> str:
    """The id as one path segment: a '/', '?' or '#' in it must not name another route."""
    return quote(experiment_id, safe="")


def _present(**params: int | None) -> dict[str, int]:
    return {key: value for key, value in params.items() if value is not None}
