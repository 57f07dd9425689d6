"""Bad UMEVO_* values and folders end a command in one line naming the variable and the fix."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from server.cli.main import main
from tests.serving import free_port


def test_a_cors_origins_that_is_not_a_json_list_names_the_variable_and_the_form(
    settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    # pydantic-settings' own words were printed: 'error parsing value for field
    # "cors_origins" from source "EnvSettingsSource"', naming neither the variable nor the form.
    settings_env(CORS_ORIGINS="https://lab.example")
    assert main(["status", "--server", f"http://127.0.0.1:{free_port()}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("umevo: the UMEVO_* settings are invalid:")
    assert "UMEVO_CORS_ORIGINS" in err and '["https://lab.example"]' in err
    assert "EnvSettingsSource" not in err


def test_serve_with_a_data_dir_it_cannot_create_is_one_line_naming_umevo_data_dir(
    tmp_path: Path, settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    # The server's start failed inside uvicorn's lifespan with a FileExistsError traceback.
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    settings_env(DATA_DIR=str(blocker / "data"))
    with pytest.raises(SystemExit) as stopped:
        main(["serve", "--port", str(free_port()), "--no-coordinator"])
    message = str(stopped.value.code)
    assert message.startswith("umevo: cannot use the data folder")
    assert "UMEVO_DATA_DIR" in message and str(blocker) in message
    assert "Traceback" not in capsys.readouterr().err
