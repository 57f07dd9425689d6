"""`Client`: the umevo REST API from Python, for notebooks, scripts, the CLI and the study.

    >>> from server.client import Client
    >>> client = Client("http://127.0.0.1:8000")       # token: UMEVO_API_TOKEN or data_dir
    >>> experiment = client.submit("examples/quick.yaml")
    >>> client.wait(experiment["id"], progress=True)

Every call returns the server's JSON (dicts and lists, as docs/API.md describes them); every
failure raises an exception of :mod:`server.client.errors`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import httpx

from server.api.token import read_token_file, token_path
from server.client.errors import NotFound, ServerUnreachable, api_error
from server.settings import get_settings

DEFAULT_SERVER = "http://127.0.0.1:8000"
FINAL_STATUSES = ("completed", "cancelled", "failed")
TIMEOUT_S = 30.0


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


class Client:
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

    def _call(self, method: str, path: str, **kwargs: Any) -> Any:
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise ServerUnreachable(
                f"cannot reach the umevo server at {self.http.base_url} ({exc}); is it running?",
                url=str(self.http.base_url),
            ) from exc
        if response.is_error:
            raise api_error(response)
        return response.json()

    # -- the API -------------------------------------------------------------------------------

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
        """The best individual so far, or None while no generation has completed."""
        try:
            return self._call("GET", f"/experiments/{experiment_id}/best")
        except NotFound:  # the experiment exists (read first) but has no best yet
            return None
