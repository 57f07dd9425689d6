"""/health and the API when the database is not usable: a schema never migrated, dropped or
behind the head is told apart from an unreachable database, each with its fix; requests get a
503 naming `umevo db upgrade`, not a 500."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text

from server.app import create_app
from server.settings import Settings
from server.storage import SchemaNotReady, SqlStorage
from server.storage.migrate import MIGRATIONS_DIR_ENV, upgrade
from server.storage.models import Base
from tests.server.api.conftest import AUTH, TOKEN, tiny_spec
from tests.server.storage.conftest import (  # noqa: F401
    BACKENDS,
    empty_database_url,
    postgres_admin,
)
from tests.server.storage.test_readiness import HEAD, LATER, later_migrations

NOT_MIGRATED = (
    f"the database schema is not migrated (no revision, head {HEAD}): run umevo db upgrade"
)


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


@pytest.fixture
def served(empty_database_url: str, tmp_path: Path) -> Iterator[tuple[TestClient, str]]:  # noqa: F811
    """The app on a migrated database named by UMEVO_DATABASE_URL (not the embedded one)."""
    upgrade(empty_database_url)
    settings = Settings(data_dir=tmp_path, api_token=TOKEN, database_url=empty_database_url)
    with TestClient(create_app(settings)) as client:
        yield client, empty_database_url


def drop_schema(url: str) -> None:
    storage = SqlStorage.from_url(url)
    try:
        with storage.engine.begin() as connection:
            Base.metadata.drop_all(connection)
            connection.execute(text("DROP TABLE alembic_version"))
    finally:
        storage.close()


def test_health_says_the_schema_went_missing_and_how_to_fix_it(
    served: tuple[TestClient, str],
) -> None:
    client, url = served
    assert client.get("/health").json()["database"] == {"ok": True, "error": None}
    drop_schema(url)

    response = client.get("/health")
    assert response.status_code == 503
    assert response.json()["database"] == {"ok": False, "error": NOT_MIGRATED}


def test_requests_get_a_503_naming_db_upgrade_when_the_schema_goes_missing(
    served: tuple[TestClient, str],
) -> None:
    client, url = served
    drop_schema(url)

    for response in (
        client.post("/experiments", json=tiny_spec(), headers=AUTH),
        client.get("/experiments", headers=AUTH),
    ):
        assert response.status_code == 503, response.text
        body = response.json()
        assert body["code"] == "service_unavailable"
        (item,) = body["detail"]
        assert item["field"] == "database"
        assert item["message"] == NOT_MIGRATED
        assert "run umevo db upgrade" in item["fix"]


def test_health_says_a_schema_behind_the_head_with_both_revisions(
    served: tuple[TestClient, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    client, _ = served
    monkeypatch.setenv(MIGRATIONS_DIR_ENV, str(later_migrations(tmp_path)))  # a newer umevo
    response = client.get("/health")
    assert response.status_code == 503
    assert response.json()["database"]["error"] == (
        f"the database schema is behind (revision {HEAD}, head {LATER}): run umevo db upgrade"
    )


def test_health_calls_an_unreachable_database_unreachable(tmp_path: Path) -> None:
    storage = SqlStorage.from_url("postgresql+psycopg://nobody@127.0.0.1:1/umevo")
    settings = Settings(data_dir=tmp_path, api_token=TOKEN)
    with TestClient(create_app(settings, storage=storage)) as client:
        response = client.get("/health")
    assert response.status_code == 503
    assert response.json()["database"] == {"ok": False, "error": "unreachable (OperationalError)"}


def test_the_app_does_not_start_on_a_never_migrated_database(
    empty_database_url: str,  # noqa: F811
    tmp_path: Path,
) -> None:
    settings = Settings(data_dir=tmp_path, api_token=TOKEN, database_url=empty_database_url)
    app = create_app(settings)
    with pytest.raises(SchemaNotReady, match="run umevo db upgrade"), TestClient(app):
        pass
