"""Real `umevo serve` processes for tests: a free port, start with the embedded default
(SQLite in a data dir, local processes) unless the caller's variables say otherwise, wait
until it answers, stop it."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx

from tests.services import deadline_s

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_serve(
    data_dir: Path, port: int, log_path: Path, env: Mapping[str, str]
) -> subprocess.Popen[bytes]:
    """`umevo serve --port PORT` in its own session (so killpg reaches its process pool)."""
    variables = dict(os.environ)
    for name in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL"):
        variables.pop(name, None)  # the embedded default, unless env names them
    variables |= {"UMEVO_DATA_DIR": str(data_dir), **env}
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--port", str(port)],
        cwd=REPO,
        env=variables,
        stdout=log_path.open("wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def wait_until_serving(
    url: str, process: subprocess.Popen[bytes], log_path: Path, timeout_s: float = 60.0
) -> None:
    limit_s = deadline_s(timeout_s)
    deadline = time.monotonic() + limit_s
    while True:
        try:
            if httpx.get(f"{url}/health", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        assert process.poll() is None, f"umevo serve exited early: {log_path.read_text()}"
        assert time.monotonic() < deadline, (
            f"timed out after {limit_s:g} s waiting for umevo serve at {url}"
        )
        time.sleep(0.1)


def stop(process: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> None:
    if process.poll() is None:
        os.killpg(process.pid, sig)
        process.wait(timeout=30)


@contextmanager
def serving(data_dir: Path, log_path: Path, env: Mapping[str, str]) -> Iterator[str]:
    """A `umevo serve` on a free port (start_serve's defaults), its URL once it answers;
    stopped on leaving."""
    port = free_port()
    process = start_serve(data_dir, port, log_path, env)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(url, process, log_path)
        yield url
    finally:
        stop(process)
