"""PATCH /experiments/{id} (tags, note, archive) and DELETE /experiments/{id}."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.server.api.conftest import AUTH, Seeded, storage_of, submit


def _patch(client: TestClient, experiment_id: str, body: Any, **kw: Any) -> Any:
    return client.patch(f"/experiments/{experiment_id}", json=body, headers=AUTH, **kw)


def test_tags_and_a_note_are_kept_and_shown_in_the_list_and_the_detail(client: TestClient):
    experiment_id = submit(client)
    response = _patch(client, experiment_id, {"add_tags": ["baseline", "sigma:0.1"]})
    assert response.status_code == 200, response.text
    assert response.json()["tags"] == ["baseline", "sigma:0.1"]
    response = _patch(client, experiment_id, {"remove_tags": ["sigma:0.1"], "note": "first"})
    assert response.json() | {"archived_at": None} == {
        "id": experiment_id,
        "tags": ["baseline"],
        "note": "first",
        "archived": False,
        "archived_at": None,
        "group_id": None,
    }
    detail = client.get(f"/experiments/{experiment_id}").json()
    assert detail["tags"] == ["baseline"] and detail["note"] == "first"
    [item] = client.get("/experiments", params={"tag": "baseline"}).json()["items"]
    assert item["id"] == experiment_id and item["tags"] == ["baseline"]
    assert client.get("/experiments", params={"tag": "other"}).json()["total"] == 0


def test_an_archived_experiment_leaves_the_default_list_until_unarchived(client: TestClient):
    archived, shown = submit(client), submit(client)
    assert _patch(client, archived, {"archived": True}).json()["archived"] is True

    def ids(**params: str) -> list[str]:
        return [e["id"] for e in client.get("/experiments", params=params).json()["items"]]

    assert ids() == [shown]
    assert ids(archived="true") == [archived]
    assert set(ids(archived="any")) == {archived, shown}
    assert client.get(f"/experiments/{archived}").json()["archived_at"] is not None
    assert _patch(client, archived, {"archived": False}).json()["archived"] is False
    assert set(ids()) == {archived, shown}


def test_bad_labels_are_a_422_naming_the_field(client: TestClient):
    experiment_id = submit(client)
    [problem] = _patch(client, experiment_id, {"add_tags": ["two words"]}).json()["detail"]
    assert problem["field"] == "add_tags"
    assert "'two words' is not a tag" in problem["message"]
    [problem] = _patch(client, experiment_id, {"nte": "x"}).json()["detail"]
    assert problem["message"] == 'nte="x" is not a label; did you mean `note`?'
    [problem] = _patch(client, experiment_id, {"note": "x" * 10_001}).json()["detail"]
    assert problem["field"] == "note"
    assert client.get(f"/experiments/{experiment_id}").json()["tags"] == []


def test_labels_and_deletion_need_the_token(client: TestClient):
    experiment_id = submit(client)
    assert client.patch(f"/experiments/{experiment_id}", json={"note": "x"}).status_code == 401
    assert client.delete(f"/experiments/{experiment_id}").status_code == 401
    assert client.get(f"/experiments/{experiment_id}").json()["note"] is None


def test_deleting_removes_the_experiment_and_everything_of_it(client: TestClient, seeded: Seeded):
    experiment_id = seeded.experiment_id
    _patch(client, experiment_id, {"add_tags": ["doomed"], "note": "bye"})
    busy = client.delete(f"/experiments/{experiment_id}", headers=AUTH)
    assert busy.status_code == 409
    assert "cancel it first" in busy.json()["detail"][0]["message"]
    assert client.post(f"/experiments/{experiment_id}/cancel", headers=AUTH).status_code == 200

    response = client.delete(f"/experiments/{experiment_id}", headers=AUTH)

    assert response.status_code == 200, response.text
    rows = response.json()["rows"]
    assert rows["experiments"] == 1 and rows["generations"] == 1
    assert rows["populations"] == 1 and rows["result_chunks"] >= 1
    assert rows["experiment_tags"] == 1
    for path in ("", "/generations", "/best", "/generations/0/individuals"):
        assert client.get(f"/experiments/{experiment_id}{path}").status_code == 404
    assert client.get("/experiments", params={"archived": "any"}).json()["total"] == 0
    again = client.delete(f"/experiments/{experiment_id}", headers=AUTH)
    assert again.status_code == 404
    assert storage_of(client).labels([experiment_id])[experiment_id].tags == ()
