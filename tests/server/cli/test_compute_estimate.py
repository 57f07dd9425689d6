"""`umevo run` and `umevo submit` say what a spec will cost, and ask for --yes above a limit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from server.cli import remote
from server.cli.main import main
from server.client import Client
from tests.server.api.conftest import AUTH
from tests.server.cli.conftest import write
from tests.serving import REPO, serving

WEEK = (  # 10^12 robot-steps: about a week on one core
    "name: week\nga: {population_size: 2000, generations: 20000}\n"
    "evaluation: {copies: 5, steps: 5000}\n"
)
TINY = (
    "name: tiny\nseed: 3\nevaluation: {steps: 50, copies: 2}\n"
    "ga: {population_size: 4, generations: 2}\n"
)


@pytest.mark.parametrize("command", ["run", "submit"])
def test_a_week_long_spec_is_refused_without_yes_saying_the_cost_and_how_to_proceed(
    command: str,
    tmp_path: Path,
    settings_env: Callable[..., None],
    api: TestClient,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = write(tmp_path / "week.yaml", WEEK)
    assert main([command, path]) == 2
    err = capsys.readouterr().err
    assert f"umevo: {path} would take up to 1,000,000,000,000 robot-steps" in err
    assert "about 154 CPU core-hours (6.4 days on one core at 1.8M robot-steps/s)" in err
    assert "more than UMEVO_CONFIRM_CORE_HOURS=1, so it was not started" in err
    assert f"To start it anyway, add --yes: umevo {command} {path} --yes" in err
    assert "lower ga.population_size (2000), ga.generations (20000)" in err
    assert api.get("/experiments").json()["total"] == 0
    assert not (tmp_path / "data").exists()


def test_submit_with_yes_sends_it_and_prints_the_estimate_apart_from_the_id(
    tmp_path: Path,
    settings_env: Callable[..., None],
    api: TestClient,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["submit", write(tmp_path / "week.yaml", WEEK), "--yes"]) == 0
    out, err = capsys.readouterr()
    experiment = api.get(f"/experiments/{out.strip()}").json()
    assert experiment["name"] == "week"
    assert "estimated compute: up to 1,000,000,000,000 robot-steps" in err
    assert "about 154 CPU core-hours" in err


def test_run_prints_the_estimate_before_it_starts(
    tmp_path: Path, settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path / "tiny.yaml", TINY)
    assert main(["run", path, "--workers", "0", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    estimate = out.index("estimated compute: up to 800 robot-steps")
    assert "under 0.01 CPU core-hours (under 1 s on one core at 1.8M robot-steps/s)" in out
    assert estimate < out.index("fitness per generation")


def test_the_threshold_and_the_throughput_are_settings(
    tmp_path: Path, settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    settings_env(CONFIRM_CORE_HOURS="0.0001", ROBOT_STEPS_PER_CORE_S="1")
    assert main(["run", write(tmp_path / "tiny.yaml", TINY)]) == 2
    err = capsys.readouterr().err
    assert "about 0.22 CPU core-hours (13 min on one core at 1 robot-steps/s)" in err
    assert "more than UMEVO_CONFIRM_CORE_HOURS=0.0001" in err


def test_submit_to_a_server_with_a_lower_threshold_prints_its_refusal_and_yes_confirms_it(
    tmp_path: Path,
    settings_env: Callable[..., None],
    make_client: Callable[..., TestClient],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    server = make_client(confirm_core_hours=0)  # the server asks for everything; this CLI not
    server.headers.update(AUTH)
    monkeypatch.setattr(remote, "make_client", lambda args: Client(server))
    path = write(tmp_path / "tiny.yaml", TINY)
    assert main(["submit", path]) == 2
    err = capsys.readouterr().err
    assert "428 confirmation_required" in err
    assert "more than UMEVO_CONFIRM_CORE_HOURS=0, so it needs confirming" in err
    assert "'Confirm-Compute: yes' (umevo submit --yes" in err
    assert server.get("/experiments").json()["total"] == 0
    assert main(["submit", path, "--yes"]) == 0
    assert server.get("/experiments").json()["total"] == 1


def test_umevo_submit_against_a_real_server_that_asks_for_confirmation_says_so_and_yes_starts_it(
    tmp_path: Path,
) -> None:
    data = tmp_path / "server"
    data.mkdir()
    env = {"UMEVO_API_TOKEN": "cli-confirm", "UMEVO_CONFIRM_CORE_HOURS": "0", "UMEVO_WORKERS": "1"}
    spec = write(tmp_path / "tiny.yaml", TINY)
    with serving(data, tmp_path / "serve.log", env) as url:
        cli_env = os.environ | {
            "UMEVO_SERVER": url,
            "UMEVO_API_TOKEN": "cli-confirm",
            "UMEVO_CONFIRM_CORE_HOURS": "1",  # this machine would not ask
            "UMEVO_DATA_DIR": str(tmp_path / "cli"),
        }

        def umevo(*args: str) -> subprocess.CompletedProcess[str]:
            return subprocess.run(
                [sys.executable, "-m", "server.cli.main", *args],
                env=cli_env,
                capture_output=True,
                text=True,
                timeout=120,
            )

        refused = umevo("submit", spec)
        assert refused.returncode == 2, refused.stderr
        assert "428 confirmation_required" in refused.stderr
        assert "more than UMEVO_CONFIRM_CORE_HOURS=0, so it needs confirming" in refused.stderr
        assert "umevo submit --yes" in refused.stderr
        assert refused.stdout == ""
        started = umevo("submit", spec, "--yes")
        assert started.returncode == 0, started.stderr
        experiment_id = started.stdout.strip()
        shown = httpx.get(f"{url}/experiments/{experiment_id}", timeout=30).json()
        assert shown["name"] == "tiny"
        assert httpx.get(f"{url}/experiments", timeout=30).json()["total"] == 1


def _umevo_run(spec: Path, data_dir: Path, **env: str) -> subprocess.Popen[str]:
    variables = {
        k: v for k, v in os.environ.items() if k not in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL")
    }
    variables |= {"UMEVO_DATA_DIR": str(data_dir), "UMEVO_WORKERS": "1", **env}
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "run", str(spec), "--out", str(data_dir)],
        cwd=REPO,
        env=variables,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # so the kill reaches its process pool
    )


def _estimate_line(process: subprocess.Popen[str]) -> str:
    """The first line `umevo run` prints, the run then stopped (it need not compile)."""
    assert process.stdout is not None
    line = process.stdout.readline()
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    return line


@pytest.mark.slow
def test_the_first_runs_estimate_adds_the_compile_when_numbas_cache_is_cold(
    tmp_path: Path,
) -> None:
    spec = Path(write(tmp_path / "tiny.yaml", TINY))
    cold = _estimate_line(_umevo_run(spec, tmp_path / "cold", NUMBA_CACHE_DIR=str(tmp_path / "nb")))
    assert cold.startswith("estimated compute: up to 800 robot-steps"), cold
    assert cold.rstrip().endswith(
        "; plus about 20 s first to compile the simulator, whose numba cache is cold (20 s of "
        "CPU per process, measured; longer on a busy machine; later runs load it)"
    ), cold

    from worker.jobs import warm_up

    warm_up()  # this process's cache is the one a `umevo run` here loads
    warm = _estimate_line(_umevo_run(spec, tmp_path / "warm"))
    assert warm.startswith("estimated compute: up to 800 robot-steps"), warm
    assert "compile" not in warm
