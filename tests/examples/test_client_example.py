"""examples/client.py, run as a user runs it, against a real `umevo serve`: it submits, waits
with progress, reads the history, the DataFrame, the best organiser and its replay; run again
it picks up the same experiment (idempotency key) instead of submitting another."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.serving import REPO, serving

TOKEN = "example-token"
pytestmark = pytest.mark.slow


@pytest.fixture
def server(tmp_path: Path) -> Iterator[str]:
    env = {"UMEVO_API_TOKEN": TOKEN, "UMEVO_WORKERS": "1"}
    with serving(tmp_path / "data", tmp_path / "serve.log", env) as url:
        yield url


def run_example(server: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "UMEVO_API_TOKEN": TOKEN}
    return subprocess.run(
        [sys.executable, str(REPO / "examples" / "client.py"), server],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_client_example_runs_an_experiment_and_reads_everything_back(server: str) -> None:
    done = run_example(server)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    experiment_id = lines[0].split()[1]
    assert lines[0].startswith(f"submitted {experiment_id}")
    assert f"{experiment_id} completed after 4 generations" in lines
    stored = httpx.get(f"{server}/experiments/{experiment_id}/generations").json()["items"]
    for g in stored:
        assert f"generation {g['generation']}: best {g['best']:.3f}, mean {g['mean']:.3f}" in lines
    assert "DataFrame: 4 rows, columns seed, status, size, evaluations, best, mean, ..." in lines
    best = httpx.get(f"{server}/experiments/{experiment_id}/best").json()
    assert f"best of {experiment_id}: fitness {best['fitness']:.3f}" in done.stdout
    assert f"  {best['utilities']['B1.1']}" in lines
    assert "reproduces the stored one: True" in lines[-1]
    assert f"{experiment_id} completed: 4/4 generations" in done.stderr  # the progress lines

    again = run_example(server)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines()[0] == f"submitted {experiment_id} (completed)"
    assert httpx.get(f"{server}/experiments").json()["total"] == 1
