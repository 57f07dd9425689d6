"""Bearer-token checks on writes (and on reads with auth_reads); the generated token file;
per-user tokens (UMEVO_API_TOKENS_FILE): owners, 403 for other users, the admin token."""

from __future__ import annotations

import stat
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api import token as token_module
from server.api.token import (
    DEFAULT_IDENTITY,
    TokensFileError,
    TokenTable,
    hash_token,
    parse_tokens,
)
from server.app import create_app
from server.cli.main import main as cli_main
from server.settings import Settings
from tests.server.api.conftest import AUTH, TOKEN, submit, tiny_spec


def test_write_without_token_is_401_with_bearer_challenge(client: TestClient) -> None:
    response = client.post("/experiments", json=tiny_spec())
    assert response.status_code == 401
    assert response.headers["www-authenticate"] == "Bearer"
    assert "Authorization: Bearer" in response.json()["detail"][0]["fix"]
    assert client.get("/experiments").json()["total"] == 0


def test_write_with_wrong_token_is_401(client: TestClient) -> None:
    for header in ["Bearer wrong", "Basic dDBrOg==", "Bearer t0k0"]:
        response = client.post("/experiments", json=tiny_spec(), headers={"Authorization": header})
        assert response.status_code == 401, header
        assert response.headers["www-authenticate"] == "Bearer"
    experiment_id = submit(client)
    response = client.post(
        f"/experiments/{experiment_id}/cancel", headers={"Authorization": "Bearer nope"}
    )
    assert response.status_code == 401
    assert client.get(f"/experiments/{experiment_id}").json()["status"] == "queued"


def test_reads_are_open_by_default(client: TestClient) -> None:
    experiment_id = submit(client)
    for path in ["/experiments", f"/experiments/{experiment_id}", "/metrics", "/workers"]:
        assert client.get(path).status_code == 200, path


def test_auth_reads_closes_reads_but_not_health(make_client: Callable[..., TestClient]) -> None:
    client = make_client(auth_reads=True)
    experiment_id = submit(client)
    for path in [
        "/experiments",
        f"/experiments/{experiment_id}",
        "/metrics",
        "/workers",
        f"/experiments/{experiment_id}/generations",
    ]:
        response = client.get(path)
        assert response.status_code == 401, path
        assert response.headers["www-authenticate"] == "Bearer"
        assert client.get(path, headers=AUTH).status_code == 200, path
    assert client.get("/health").status_code == 200


def test_token_is_generated_once_into_data_dir(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path / "data", api_token=None)
    with TestClient(create_app(settings=settings)) as client:
        token_file = tmp_path / "data" / "api-token"
        token = token_file.read_text().strip()
        assert len(token) >= 32
        assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
        assert submit(client, headers={"Authorization": f"Bearer {token}"})
        assert client.post("/experiments", json=tiny_spec()).status_code == 401
    with TestClient(create_app(settings=settings)) as client:  # a restart keeps the token
        assert token_file.read_text().strip() == token
        assert submit(client, headers={"Authorization": f"Bearer {token}"})


def test_stranger_gets_401_before_any_validation(client: TestClient) -> None:
    body = '{"evaluation": {"dt_s": NaN}, "status": "running"}'
    response = client.post(
        "/experiments", content=body, headers={"Content-Type": "application/json"}
    )
    assert response.status_code == 401


# -- per-user tokens (UMEVO_API_TOKENS_FILE) ---------------------------------------------------

ALICE_TOKEN = "alice-s3cret-token"
BOB_TOKEN = "bob-s3cret-token"
ALICE = {"Authorization": f"Bearer {ALICE_TOKEN}"}
BOB = {"Authorization": f"Bearer {BOB_TOKEN}"}


def _tokens_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "tokens"
    path.write_text(text)
    return path


@pytest.fixture
def lab(tmp_path: Path, make_client: Callable[..., TestClient]) -> TestClient:
    """A server with the admin token TOKEN and two users, alice and bob, with their own."""
    text = (
        "# the lab's tokens: hashes only\n"
        f"alice: {hash_token(ALICE_TOKEN)}\n"
        "\n"
        f"bob:   {hash_token(BOB_TOKEN)}   # bob's laptop\n"
    )
    return make_client(api_tokens_file=_tokens_file(tmp_path, text))


def _status(client: TestClient, experiment_id: str) -> str:
    status: str = client.get(f"/experiments/{experiment_id}").json()["status"]
    return status


def test_each_users_token_submits_as_that_user_and_get_shows_the_owner(lab: TestClient) -> None:
    alices = submit(lab, headers=ALICE)
    bobs = submit(lab, headers=BOB)
    admins = submit(lab, headers=AUTH)
    assert lab.get(f"/experiments/{alices}").json()["owner"] == "alice"
    assert lab.get(f"/experiments/{bobs}").json()["owner"] == "bob"
    assert lab.get(f"/experiments/{admins}").json()["owner"] == DEFAULT_IDENTITY


def test_another_users_cancel_pause_resume_are_403_and_change_nothing(lab: TestClient) -> None:
    experiment_id = submit(lab, headers=ALICE)
    for action in ["cancel", "pause", "resume"]:
        response = lab.post(f"/experiments/{experiment_id}/{action}", headers=BOB)
        assert response.status_code == 403, action
        body = response.json()
        assert body["code"] == "forbidden"
        item = body["detail"][0]
        assert item["field"] == "Authorization"
        assert "belongs to 'alice'" in item["message"] and f"may not {action}" in item["message"]
        assert "owner's token" in item["fix"]
        assert _status(lab, experiment_id) == "queued", action
    assert lab.post(f"/experiments/{experiment_id}/pause", headers=ALICE).status_code == 200
    for action in ["resume", "cancel"]:  # also from paused, where both would be allowed moves
        assert lab.post(f"/experiments/{experiment_id}/{action}", headers=BOB).status_code == 403
        assert _status(lab, experiment_id) == "paused", action


def test_the_owner_can_pause_resume_and_cancel_their_experiment(lab: TestClient) -> None:
    experiment_id = submit(lab, headers=ALICE)
    for action, status in [("pause", "paused"), ("resume", "running"), ("cancel", "cancelled")]:
        response = lab.post(f"/experiments/{experiment_id}/{action}", headers=ALICE)
        assert response.status_code == 200, response.text
        assert response.json()["status"] == status


def test_the_admin_token_can_steer_any_users_experiment(lab: TestClient) -> None:
    experiment_id = submit(lab, headers=ALICE)
    for action, status in [("pause", "paused"), ("resume", "running"), ("cancel", "cancelled")]:
        response = lab.post(f"/experiments/{experiment_id}/{action}", headers=AUTH)
        assert response.status_code == 200, response.text
        assert response.json()["status"] == status
    assert lab.get(f"/experiments/{experiment_id}").json()["owner"] == "alice"


def test_a_user_cannot_steer_the_admins_experiment(lab: TestClient) -> None:
    experiment_id = submit(lab, headers=AUTH)
    assert lab.post(f"/experiments/{experiment_id}/cancel", headers=ALICE).status_code == 403
    assert _status(lab, experiment_id) == "queued"


def test_unknown_experiment_is_404_not_403_for_any_valid_token(lab: TestClient) -> None:
    # The dashboard checks a token this way: a valid one gets 404, a wrong one 401.
    for headers in [ALICE, BOB, AUTH]:
        assert lab.post("/experiments/exp-nope/pause", headers=headers).status_code == 404


def test_unknown_token_is_401_with_bearer_challenge_with_per_user_tokens(lab: TestClient) -> None:
    experiment_id = submit(lab, headers=ALICE)
    for token in ["carol-token", ALICE_TOKEN[:-1], ALICE_TOKEN + "x", hash_token(ALICE_TOKEN)]:
        headers = {"Authorization": f"Bearer {token}"}
        for path in ["/experiments", f"/experiments/{experiment_id}/cancel"]:
            response = lab.post(path, json=tiny_spec(), headers=headers)
            assert response.status_code == 401, (token, path)
            assert response.headers["www-authenticate"] == "Bearer"
            assert "your own token" in response.json()["detail"][0]["fix"]
    assert _status(lab, experiment_id) == "queued"
    assert lab.get("/experiments").json()["total"] == 1


def test_idempotency_keys_are_per_user(lab: TestClient) -> None:
    key = {"Idempotency-Key": "run-1"}
    alices = submit(lab, headers=ALICE | key)
    assert submit(lab, headers=ALICE | key) == alices  # a retry: the same experiment
    bobs = submit(lab, headers=BOB | key)
    assert bobs != alices
    assert lab.get(f"/experiments/{bobs}").json()["owner"] == "bob"


def test_auth_reads_accepts_any_users_token(
    tmp_path: Path, make_client: Callable[..., TestClient]
) -> None:
    path = _tokens_file(tmp_path, f"alice: {hash_token(ALICE_TOKEN)}\n")
    client = make_client(api_tokens_file=path, auth_reads=True)
    experiment_id = submit(client, headers=AUTH)
    assert client.get(f"/experiments/{experiment_id}").status_code == 401
    assert client.get(f"/experiments/{experiment_id}", headers=ALICE).status_code == 200
    assert client.get(f"/experiments/{experiment_id}", headers=BOB).status_code == 401


def test_openapi_documents_403_on_the_steering_routes(lab: TestClient) -> None:
    paths = lab.get("/openapi.json").json()["paths"]
    for action in ["cancel", "pause", "resume"]:
        responses = paths[f"/experiments/{{experiment_id}}/{action}"]["post"]["responses"]
        assert "403" in responses and "401" in responses, action
    assert "403" not in paths["/experiments"]["post"]["responses"]  # any valid token submits


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (f"alice: {hash_token('a')}\nalice: {hash_token('b')}\n", "line 2: the user 'alice' "),
        (f"alice: {hash_token('a')}\nbob: {hash_token('a')}\n", "line 2: 'bob' has the same token"),
        ("alice:\n", "line 1: the token of 'alice' is empty"),
        ("alice sha256:abc\n", "line 1 is not 'USER: sha256:HEX'"),
        ("alice = hunter2\n", "line 1 is not 'USER: sha256:HEX'"),
        ("# header\nalice: hunter2\n", "line 2: the token of 'alice' is not 'sha256:'"),
        ("alice: sha256:1234\n", "line 1: the token of 'alice' is not 'sha256:' and 64 hex"),
        (f": {hash_token('a')}\n", "line 1: the user name is empty"),
        (f"al/ice: {hash_token('a')}\n", "line 1: the user name 'al/ice' is not allowed"),
        (f"default: {hash_token('a')}\n", "line 1: the user name 'default' is reserved"),
        ("# nobody yet\n\n", "names no user"),
        (f"alice: {hash_token(TOKEN)}\n", "line 1: the token of 'alice' is the server's own"),
    ],
)
def test_bad_tokens_file_is_refused_at_startup_naming_the_line_and_the_fix(
    tmp_path: Path, text: str, problem: str
) -> None:
    settings = Settings(data_dir=tmp_path, api_token=TOKEN, api_tokens_file=tmp_path / "tokens")
    (tmp_path / "tokens").write_text(text)
    with pytest.raises(TokensFileError) as refused, TestClient(create_app(settings=settings)):
        pass
    message = str(refused.value)
    assert problem in message, message
    assert "; " in message  # and a fix after the problem
    assert "hunter2" not in message  # a token written in plain text is not echoed into logs


def test_missing_tokens_file_is_refused_at_startup(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, api_token=TOKEN, api_tokens_file=tmp_path / "nope")
    with pytest.raises(TokensFileError, match="does not exist; create it"):
        create_app(settings=settings)


def test_blank_tokens_file_setting_means_no_per_user_tokens(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("UMEVO_API_TOKENS_FILE", "")
    assert Settings().api_tokens_file is None
    monkeypatch.setenv("UMEVO_API_TOKENS_FILE", "/etc/umevo/tokens")
    assert Settings().api_tokens_file == Path("/etc/umevo/tokens")


def test_token_lookup_compares_against_every_entry_whichever_matches(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    users = parse_tokens(
        "".join(f"user{i}: {hash_token(f'token-{i}')}\n" for i in range(5)), "tokens"
    )
    table = TokenTable(TOKEN, users)
    calls: list[int] = []
    real = token_module.hmac.compare_digest

    def counting(a: bytes, b: bytes) -> bool:
        calls.append(len(a))
        return real(a, b)

    monkeypatch.setattr(token_module.hmac, "compare_digest", counting)
    for token, identity in [(TOKEN, DEFAULT_IDENTITY), ("token-0", "user0"), ("x", None)]:
        calls.clear()
        assert table.identify(token) == identity
        assert calls == [32] * 6, token  # six 32-byte digests compared, never fewer


def test_token_add_prints_a_token_whose_hash_alone_goes_into_the_file(
    tmp_path: Path, make_client: Callable[..., TestClient], capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "lab" / "tokens"
    assert cli_main(["token", "add", "alice", "--file", str(path)]) == 0
    token = capsys.readouterr().out.splitlines()[1].strip()
    assert len(token) >= 32
    stored = path.read_text()
    assert token not in stored
    assert stored == f"alice: {hash_token(token)}\n"
    client = make_client(api_tokens_file=path)
    experiment_id = submit(client, headers={"Authorization": f"Bearer {token}"})
    assert client.get(f"/experiments/{experiment_id}").json()["owner"] == "alice"


def test_token_add_without_file_prints_the_line_to_add(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["token", "add", "bob"]) == 0
    out = capsys.readouterr().out.splitlines()
    token, line = out[1].strip(), out[-1].strip()
    assert line == f"bob: {hash_token(token)}"


def test_token_add_refuses_a_user_already_in_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tokens_file(tmp_path, f"alice: {hash_token('a')}")  # no final newline
    assert cli_main(["token", "add", "bob", "--file", str(path)]) == 0
    assert [line.split(":")[0] for line in path.read_text().splitlines()] == ["alice", "bob"]
    before = path.read_text()
    assert cli_main(["token", "add", "alice", "--file", str(path)]) == 2
    assert "line 1 already gives 'alice' a token" in capsys.readouterr().err
    assert cli_main(["token", "add", "default", "--file", str(path)]) == 2
    assert "reserved" in capsys.readouterr().err
    assert path.read_text() == before


def test_another_users_labels_and_delete_are_403_and_change_nothing(lab: TestClient) -> None:
    experiment_id = submit(lab, headers=ALICE)
    assert lab.post(f"/experiments/{experiment_id}/cancel", headers=ALICE).status_code == 200
    patched = lab.patch(f"/experiments/{experiment_id}", json={"note": "bob's"}, headers=BOB)
    assert patched.status_code == 403
    assert "may not label it" in patched.json()["detail"][0]["message"]
    deleted = lab.delete(f"/experiments/{experiment_id}", headers=BOB)
    assert deleted.status_code == 403
    assert "belongs to 'alice'" in deleted.json()["detail"][0]["message"]
    assert lab.get(f"/experiments/{experiment_id}").json()["note"] is None
    assert (
        lab.patch(f"/experiments/{experiment_id}", json={"note": "a"}, headers=ALICE).json()["note"]
        == "a"
    )
    assert lab.delete(f"/experiments/{experiment_id}", headers=AUTH).status_code == 200  # admin


def test_a_users_sweep_belongs_to_them(lab: TestClient) -> None:
    body = {**tiny_spec(), "sweep": {"grid": {"ga.elitism": [0, 1]}}}
    sweep = lab.post("/sweeps", json=body, headers=ALICE).json()
    assert sweep["owner"] == "alice"
    for member in sweep["members"]:
        experiment_id = member["experiment"]["id"]
        assert lab.get(f"/experiments/{experiment_id}").json()["owner"] == "alice"
        assert lab.post(f"/experiments/{experiment_id}/cancel", headers=BOB).status_code == 403


def test_a_sweep_that_would_pass_a_users_quota_is_429_and_stores_nothing(
    tmp_path: Path, make_client: Callable[..., TestClient]
) -> None:
    path = _tokens_file(tmp_path, f"alice: {hash_token(ALICE_TOKEN)}\n")
    client = make_client(api_tokens_file=path, quota_experiments=3)
    submit(client, headers=ALICE)
    body = {**tiny_spec(), "sweep": {"grid": {"ga.elitism": [0, 1]}, "seeds": [1, 2]}}
    refused = client.post("/sweeps", json=body, headers=ALICE)
    assert refused.status_code == 429
    assert (
        "has 1 unfinished experiments and the sweep adds 4: 5 is above the quota"
        in (refused.json()["detail"][0]["message"])
    )
    assert client.get("/experiments").json()["total"] == 1
    assert client.post("/sweeps", json=body, headers=AUTH).status_code == 201  # the admin's
