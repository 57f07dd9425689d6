"""`umevo run` on an experiment it cannot finish here ends in one line naming why and what to
do, not a traceback from summarising a run that never ran."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from server.cli import service
from server.cli.main import main
from tests.server.cli.conftest import write

TINY = (
    "name: tiny\nseed: 3\nevaluation: {steps: 20, copies: 1}\n"
    "ga: {population_size: 4, generations: 2}\n"
)


def test_a_run_whose_lease_another_coordinator_holds_is_one_line_naming_umevo_watch(
    tmp_path: Path,
    settings_env: Callable[..., None],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # As when `umevo serve` runs on the same data dir: its coordinator takes the new
    # experiment's lease first. umevo run then summarised an unevaluated generation and died
    # with "TypeError: 'NoneType' object is not subscriptable".
    real_open = service.open_storage

    def open_with_a_rival(settings: Any, migrate: bool) -> Any:
        storage = real_open(settings, migrate=migrate)
        create = storage.create_experiment

        def create_and_lose_the_lease(*args: Any, **kwargs: Any) -> Any:
            record = create(*args, **kwargs)
            assert storage.acquire_lease(record.id, "umevo-serve-elsewhere", 600.0)
            return record

        monkeypatch.setattr(storage, "create_experiment", create_and_lose_the_lease)
        return storage

    monkeypatch.setattr(service, "open_storage", open_with_a_rival)
    path = write(tmp_path / "tiny.yaml", TINY)
    assert main(["run", path, "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith("umevo: experiment exp-") and "another coordinator" in last
    assert "umevo watch exp-" in last and "UMEVO_DATA_DIR" in last
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_ctrl_c_during_a_run_is_one_line_and_exit_130(
    tmp_path: Path,
    settings_env: Callable[..., None],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from server.coordinator import Coordinator

    def pressed_ctrl_c(self: Coordinator, only: str | None = None) -> bool:
        raise KeyboardInterrupt

    monkeypatch.setattr(Coordinator, "step", pressed_ctrl_c)
    path = write(tmp_path / "tiny.yaml", TINY)
    assert main(["run", path, "--out", str(tmp_path / "out")]) == 130
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith("umevo: interrupted; experiment exp-")
    assert last.endswith(
        f"is paused with no complete generation yet stored (0/2); go on with: umevo run {path} "
        "--resume"
    )
    assert "Traceback" not in err


def test_running_a_spec_again_without_resume_says_that_its_interrupted_run_is_paused(
    tmp_path: Path,
    settings_env: Callable[..., None],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from server.coordinator import Coordinator

    def pressed_ctrl_c(self: Coordinator, only: str | None = None) -> bool:
        raise KeyboardInterrupt

    monkeypatch.setattr(Coordinator, "step", pressed_ctrl_c)
    path = write(tmp_path / "tiny.yaml", TINY)
    assert main(["run", path, "--out", str(tmp_path / "out")]) == 130
    first = capsys.readouterr().err.split("experiment ")[1].split()[0]
    assert main(["run", path, "--out", str(tmp_path / "out")]) == 130
    out = " ".join(capsys.readouterr().out.split())
    assert (
        f"note: experiment {first} of this name is paused at generation 0; this starts a new "
        f"one from generation 0 (umevo run {path} --resume goes on with it instead)"
    ) in out
