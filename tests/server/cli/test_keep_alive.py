"""`umevo serve` keeps idle connections open longer than client pools keep them.

The race (docs/RELIABILITY.md row 11): a client pool reuses an idle connection just as the
server closes it for idleness. Its liveness check ("is the socket readable?", i.e. has the
server closed it) passes an instant before the close, the request goes out on a dead
connection, and the client gets a `ReadError` or `RemoteProtocolError`. Under load it happens
now and then (a client thread descheduled between the check and its write); here it happens
every time: the pool's streams answer the check as it was just before the close.

A server whose keep-alive timeout is below the client pool's expiry lets the race happen;
`umevo serve`'s default (`UMEVO_KEEP_ALIVE_S`, 75 s) is far above httpx's 5 s, so the pool
drops an idle connection before the server would.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import httpcore
import httpx
import pytest

from tests.serving import free_port, start_serve, stop, wait_until_serving

UVICORN_DEFAULT_S = 5  # what `umevo serve` used to keep idle connections open
CLIENT_EXPIRY_S = UVICORN_DEFAULT_S + 1.0  # a pool's keep-alive expiry a bit above it
IDLE_S = UVICORN_DEFAULT_S + 0.5  # the client idles just over the old server timeout


class CheckBeforeTheClose(httpcore.NetworkStream):
    """A TCP stream whose liveness check always sees the connection as open, as a pool's
    check does in the instant before the server's close reaches it."""

    def __init__(self, inner: httpcore.NetworkStream) -> None:
        self.inner = inner

    def read(self, max_bytes: int, timeout: float | None = None) -> bytes:
        return self.inner.read(max_bytes, timeout)

    def write(self, buffer: bytes, timeout: float | None = None) -> None:
        self.inner.write(buffer, timeout)

    def close(self) -> None:
        self.inner.close()

    def get_extra_info(self, info: str) -> Any:
        if info == "is_readable":
            return False
        return self.inner.get_extra_info(info)

    def closed_by_server(self) -> bool:
        """The true answer: the server's close (EOF) has arrived."""
        return bool(self.inner.get_extra_info("is_readable"))


class Backend(httpcore.SyncBackend):
    """httpcore's own TCP connections, each wrapped and remembered."""

    def __init__(self) -> None:
        self.streams: list[CheckBeforeTheClose] = []

    def connect_tcp(
        self,
        host: str,
        port: int,
        timeout: float | None = None,
        local_address: str | None = None,
        socket_options: Iterable[Any] | None = None,
    ) -> httpcore.NetworkStream:
        stream = CheckBeforeTheClose(
            super().connect_tcp(host, port, timeout, local_address, socket_options)
        )
        self.streams.append(stream)
        return stream


def pooled_client(base: str, backend: Backend) -> httpx.Client:
    """An httpx client (one pool, keep-alive expiry CLIENT_EXPIRY_S) over ``backend``."""
    transport = httpx.HTTPTransport()
    transport._pool = httpcore.ConnectionPool(  # httpx offers no way to pass a backend
        keepalive_expiry=CLIENT_EXPIRY_S, network_backend=backend
    )
    return httpx.Client(base_url=base, transport=transport, timeout=10)


@pytest.fixture
def serve(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """Start `umevo serve` with the given UMEVO_KEEP_ALIVE_S (None: the default); its URL."""
    monkeypatch.delenv("UMEVO_KEEP_ALIVE_S", raising=False)
    servers = []

    def start(keep_alive_s: int | None) -> str:
        env = {"UMEVO_API_TOKEN": "keep-alive-token", "UMEVO_WORKERS": "1"}
        if keep_alive_s is not None:
            env["UMEVO_KEEP_ALIVE_S"] = str(keep_alive_s)
        port, log = free_port(), tmp_path / "serve.log"
        servers.append(start_serve(tmp_path / "data", port, log, env))
        base = f"http://127.0.0.1:{port}"
        wait_until_serving(base, servers[-1], log)
        return base

    yield start
    for server in servers:
        stop(server)


def test_a_client_reusing_a_connection_as_the_old_server_timeout_closes_it_fails(
    serve: Any,
) -> None:
    """The race, reproduced: with uvicorn's 5 s the server closes the idle connection while
    the client's pool (6 s expiry) still holds it as reusable; the next request fails."""
    base = serve(UVICORN_DEFAULT_S)
    backend = Backend()
    with pooled_client(base, backend) as client:
        assert client.get("/health").status_code == 200
        time.sleep(IDLE_S)
        # On a loaded machine the server's timer may fire late: wait for its close to arrive.
        deadline = time.monotonic() + 30
        while not backend.streams[0].closed_by_server():
            assert time.monotonic() < deadline, "the server never closed the idle connection"
            time.sleep(0.05)
        with pytest.raises((httpx.ReadError, httpx.RemoteProtocolError)) as failed:
            client.get("/health")
    assert len(backend.streams) == 1, "the request went out on the kept-alive connection"
    print(f"\nold server timeout: {type(failed.value).__name__}: {failed.value}")


def test_a_client_reusing_an_idle_connection_succeeds_with_the_default_keep_alive(
    serve: Any,
) -> None:
    """The same client and the same idle time against `umevo serve`'s default: the
    connection is still open and the request succeeds on it."""
    base = serve(None)
    backend = Backend()
    with pooled_client(base, backend) as client:
        assert client.get("/health").status_code == 200
        time.sleep(IDLE_S)
        second = client.get("/health")  # before the fix: RemoteProtocolError
    assert second.status_code == 200, second.text
    assert second.json()["status"] == "ok"
    assert len(backend.streams) == 1, "the request went out on the kept-alive connection"
