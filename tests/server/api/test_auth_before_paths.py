"""A write needs a valid token before anything looks at its path: without one, a control
character, a malformed id or a path no route serves is a 401, as over HTTP to `umevo serve`
(the real app, a real socket: what a client sees). With the token the same requests get the
path's own answer, 404 or 422, and reads keep theirs."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from tests.serving import serving

TOKEN = "auth-first-token"
WRITES = [
    "/experiments/%00/cancel",  # NUL
    "/experiments/%07x/pause",  # a bell
    "/experiments/exp-1%0A/resume",  # a newline
    "/experiments/" + "x" * 65 + "/cancel",  # longer than any id
    "/experiments/a/b/cancel",  # no route serves it
    "/experiments//pause",  # an empty id
    "/experiments/%ZZ/cancel",  # a broken escape
    "/experiments%00",  # the submission route with a NUL
    "/experiments/exp-1/explode",  # no such action
]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The URL of a real `umevo serve` (embedded default) whose token is TOKEN."""
    data = tmp_path_factory.mktemp("auth-first")
    env = {"UMEVO_API_TOKEN": TOKEN, "UMEVO_WORKERS": "1"}
    with serving(data, data / "serve.log", env) as url:
        yield url


def _post(server: str, path: str, token: str | None = None) -> httpx.Response:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    # Sent as written: httpx would re-quote a path it is given as text.
    request = httpx.Request("POST", server + "/", headers=headers)
    request.url = request.url.copy_with(raw_path=path.encode("ascii"))
    with httpx.Client(timeout=30) as client:
        return client.send(request)


@pytest.mark.parametrize("path", WRITES)
def test_a_write_without_a_token_is_401_whatever_its_path_holds(server: str, path: str) -> None:
    for token in (None, "wrong-token"):
        response = _post(server, path, token)
        assert response.status_code == 401, (path, token, response.text)
        assert response.headers["www-authenticate"] == "Bearer"
        (item,) = response.json()["detail"]
        assert item["field"] == "Authorization"
        assert "token" in item["fix"]


def test_with_the_token_the_same_paths_get_their_own_404_or_422(server: str) -> None:
    answers = {path: _post(server, path, TOKEN).status_code for path in WRITES}
    assert answers == {
        "/experiments/%00/cancel": 404,
        "/experiments/%07x/pause": 404,
        "/experiments/exp-1%0A/resume": 404,
        "/experiments/" + "x" * 65 + "/cancel": 422,
        "/experiments/a/b/cancel": 404,
        "/experiments//pause": 404,
        "/experiments/%ZZ/cancel": 404,
        "/experiments%00": 404,
        "/experiments/exp-1/explode": 404,
    }


def test_reads_and_the_open_validate_route_keep_their_answers_without_a_token(
    server: str,
) -> None:
    with httpx.Client(base_url=server, timeout=30) as client:
        assert client.get("/experiments/%00").status_code == 404
        assert client.get("/experiments/nope").status_code == 404
        assert client.get("/health").status_code == 200
        checked = client.post("/experiments/validate", content=b"name: x\n")
        assert checked.status_code == 200, checked.text
