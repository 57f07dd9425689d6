"""Fixtures: the CLI's settings from a clean environment, its data in a temporary folder."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.cli import remote
from server.client import Client
from server.settings import get_settings
from tests.server.api.conftest import AUTH, client, make_client  # noqa: F401 (the API's fixtures)


@pytest.fixture
def settings_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[..., None]]:
    """Set UMEVO_* variables for the CLI (UMEVO_DATA_DIR is tmp_path/data unless given)."""

    def set_env(**values: str) -> None:
        for name, value in {"DATA_DIR": str(tmp_path / "data"), **values}.items():
            monkeypatch.setenv(f"UMEVO_{name}", value)
        get_settings.cache_clear()

    for name in ("CONFIRM_CORE_HOURS", "ROBOT_STEPS_PER_CORE_S", "DATABASE_URL", "REDIS_URL"):
        monkeypatch.delenv(f"UMEVO_{name}", raising=False)
    set_env()
    yield set_env
    get_settings.cache_clear()


@pytest.fixture
def api(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> TestClient:  # noqa: F811
    """The API with the token; the CLI's remote commands talk to it instead of a server."""
    client.headers.update(AUTH)
    monkeypatch.setattr(remote, "make_client", lambda args: Client(client))
    return client


def write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)
