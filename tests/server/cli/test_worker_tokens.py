"""`umevo worker-token create | list | revoke` as an operator runs them, and a worker started
with a token that is not one."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from server.execution.signing import parse_token


def _umevo(tmp_path: Path, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    values = {**os.environ, "UMEVO_DATA_DIR": str(tmp_path / "data"), **env}
    values.pop("UMEVO_DATABASE_URL", None)
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        capture_output=True,
        text=True,
        env=values,
        timeout=120,
        check=False,
    )


def test_create_prints_a_token_once_list_shows_it_and_revoke_refuses_it(tmp_path: Path) -> None:
    created = _umevo(tmp_path, "worker-token", "create", "lab-1")
    assert created.returncode == 0, created.stderr
    found = re.search(r"UMEVO_WORKER_TOKEN=(\S+) umevo worker", created.stdout)
    assert found is not None, created.stdout
    token = parse_token(found.group(1))
    assert f"worker identity lab-1 ({token.identity}) created" in created.stdout

    listed = _umevo(tmp_path, "worker-token", "list")
    assert listed.returncode == 0, listed.stderr
    (row,) = [line for line in listed.stdout.splitlines() if line.startswith("lab-1 ")]
    assert token.identity in row and "active" in row
    assert token.secret not in listed.stdout  # the secret is shown once, at creation

    revoked = _umevo(tmp_path, "worker-token", "revoke", "lab-1")
    assert revoked.returncode == 0, revoked.stderr
    assert "revoked: its results are refused" in revoked.stdout
    assert "revoked" in _umevo(tmp_path, "worker-token", "list").stdout


def test_a_name_taken_or_malformed_and_an_unknown_revoke_exit_2_naming_the_fix(
    tmp_path: Path,
) -> None:
    assert _umevo(tmp_path, "worker-token", "create", "lab-1").returncode == 0
    again = _umevo(tmp_path, "worker-token", "create", "lab-1")
    assert again.returncode == 2
    assert "'lab-1' exists already (revoked or not); choose another name" in again.stderr
    bad = _umevo(tmp_path, "worker-token", "create", "lab 1")
    assert bad.returncode == 2 and "use 1 to 64 letters, digits and ._@+-" in bad.stderr
    unknown = _umevo(tmp_path, "worker-token", "revoke", "nobody")
    assert unknown.returncode == 2
    assert "no worker identity is named 'nobody'; `umevo worker-token list`" in unknown.stderr
    assert "Traceback" not in again.stderr + bad.stderr + unknown.stderr


def test_a_worker_given_something_else_than_a_token_exits_2_saying_what_to_ask_for(
    tmp_path: Path,
) -> None:
    started = _umevo(
        tmp_path,
        "worker",
        UMEVO_REDIS_URL="redis://127.0.0.1:1/0",
        UMEVO_WORKER_TOKEN="alice",
    )
    assert started.returncode == 2
    assert "UMEVO_WORKER_TOKEN is not a worker token" in started.stderr
    assert "ask the operator" in started.stderr and "Traceback" not in started.stderr
