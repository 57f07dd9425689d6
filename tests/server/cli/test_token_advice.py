"""A CLI command that writes, refused for want of a token, tells a CLI user what to do:
``--token``, ``UMEVO_API_TOKEN`` or the token file `umevo serve` wrote, by its full path; not
the HTTP header. Through the real `umevo` command against a real `umevo serve`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.server.api.conftest import tiny_spec
from tests.serving import REPO, free_port, start_serve, stop, wait_until_serving

pytestmark = pytest.mark.slow


@dataclass(frozen=True)
class Served:
    url: str
    home: Path  # the server's data dir is home/data: `umevo` run in home finds its token
    spec: Path


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    home = tmp_path_factory.mktemp("home")
    spec = home / "spec.json"
    spec.write_text(json.dumps(tiny_spec()))
    port = free_port()
    log = home / "serve.log"
    variables = {"UMEVO_WORKERS": "1"}
    with pytest.MonkeyPatch.context() as patch:
        patch.delenv("UMEVO_API_TOKEN", raising=False)  # serve generates home/data/api-token
        process = start_serve(home / "data", port, log, variables)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(url, process, log)
        yield Served(url, home, spec)
    finally:
        stop(process)


def umevo(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    variables = {
        k: v
        for k, v in os.environ.items()
        if k not in ("UMEVO_API_TOKEN", "UMEVO_DATA_DIR", "UMEVO_SERVER")
    }
    variables |= {"PYTHONPATH": str(REPO), **env}
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=cwd,
        env=variables,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_submit_without_a_token_names_token_env_and_the_token_file_path(
    served: Served, tmp_path: Path
) -> None:
    done = umevo(["submit", str(served.spec), "--server", served.url], cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    err = done.stderr
    assert "401" in err and "none was given" in err
    assert "--token" in err and "UMEVO_API_TOKEN" in err
    assert str((tmp_path / "data" / "api-token").resolve()) in err
    assert "Authorization: Bearer" not in err and "Traceback" not in err


def test_submit_with_an_unknown_token_says_where_that_token_came_from(
    served: Served, tmp_path: Path
) -> None:
    flag = umevo(["submit", str(served.spec), "--server", served.url, "--token", "x"], tmp_path)
    assert flag.returncode == 2
    assert "does not know the API token from --token" in flag.stderr
    env = umevo(["submit", str(served.spec), "--server", served.url], tmp_path, UMEVO_API_TOKEN="x")
    assert env.returncode == 2
    assert "does not know the API token from UMEVO_API_TOKEN" in env.stderr
    assert "Authorization: Bearer" not in flag.stderr + env.stderr


def test_submit_run_where_the_named_token_file_is_finds_it(served: Served) -> None:
    done = umevo(["submit", str(served.spec), "--server", served.url], cwd=served.home)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()


def test_study_against_a_server_without_a_token_gives_the_same_advice(
    served: Served, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    done = umevo(["study", "paper", "--server", served.url, "--out", str(out)], cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "--token" in done.stderr and "UMEVO_API_TOKEN" in done.stderr
    assert str((tmp_path / "data" / "api-token").resolve()) in done.stderr
    assert not out.exists()
