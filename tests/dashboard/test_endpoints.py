"""The dashboard's server side, without a browser: the page and its files, the arena route and
spec checking from YAML or JSON text (``POST /experiments/validate``)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from core.sim.arena import default_arena
from server.app import create_app
from server.dashboard import STATIC_DIR
from server.settings import Settings

TOKEN = "t0k"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
YAML = {"Content-Type": "application/yaml"}


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(settings=Settings(data_dir=tmp_path, api_token=TOKEN, workers=1))
    with TestClient(app) as test_client:
        yield test_client


def _submit(client: TestClient, spec: dict[str, Any]) -> str:
    response = client.post("/experiments", json=spec, headers=AUTH)
    assert response.status_code == 201, response.text
    experiment_id: str = response.json()["id"]
    return experiment_id


# -- the page and its static files ---------------------------------------------------------------


def test_root_serves_the_page_with_a_strict_content_security_policy(client: TestClient):
    response = client.get("/")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/dashboard/app.js">' in response.text
    policy = response.headers["content-security-policy"]
    assert "script-src 'self'" in policy and "connect-src 'self'" in policy
    assert response.headers["x-content-type-options"] == "nosniff"


def test_modules_are_served_as_javascript_and_a_missing_file_is_a_json_404(client: TestClient):
    module = client.get("/dashboard/app.js")
    assert module.status_code == 200
    assert module.headers["content-type"].startswith("text/javascript")
    assert module.headers["cache-control"] == "no-cache"
    assert client.get("/dashboard/style.css").headers["content-type"].startswith("text/css")
    missing = client.get("/dashboard/nope.js")
    assert missing.status_code == 404
    assert missing.json()["code"] == "not_found"


def test_every_module_import_and_page_reference_names_a_shipped_file():
    """Catches a renamed module (and a file left out of the package data)."""
    referenced = set(
        re.findall(r'(?:href|src)="/dashboard/([\w.-]+)"', (STATIC_DIR / "index.html").read_text())
    )
    for module in STATIC_DIR.glob("*.js"):
        imports = re.findall(
            r'^import [^;]*? from "\./([\w.-]+)";', module.read_text(), re.MULTILINE | re.DOTALL
        )
        pure = ("api.js", "specdiff.js")  # modules that need no other
        assert imports or module.name in pure, f"{module.name} imports nothing?"
        referenced.update(imports)
    missing = sorted(name for name in referenced if not (STATIC_DIR / name).is_file())
    assert not missing, f"referenced but not in {STATIC_DIR}: {missing}"
    assert {"app.js", "style.css"} <= referenced


def test_no_module_loads_anything_from_another_origin():
    for path in STATIC_DIR.iterdir():
        text = path.read_text()
        assert not re.search(
            r"(?:src|href)=\"https?://|import\s.*https?://|fetch\(\s*[\"']https?://", text
        ), path.name


def test_behaviour_colours_and_names_match_the_png_renderer_and_the_registry():
    from core.behaviours.registry import BEHAVIOURS
    from core.render.colours import BEHAVIOUR_COLOURS

    text = (STATIC_DIR / "behaviours.js").read_text()
    found = {
        code: (name.replace("\\'", "'"), colour)
        for code, name, colour in re.findall(
            r'"(B\d\.\d)": \{ name: "([^"]+)", colour: "(#[0-9a-f]{6})" \}', text
        )
    }
    assert found == {code: (BEHAVIOURS[code].name, BEHAVIOUR_COLOURS[code]) for code in BEHAVIOURS}


def test_the_openapi_schema_does_not_list_the_dashboard(client: TestClient):
    paths = client.get("/openapi.json").json()["paths"]
    assert "/" not in paths
    assert "/experiments/{experiment_id}/arena" in paths
    assert "/experiments/validate" in paths


# -- GET /experiments/{id}/arena -----------------------------------------------------------------


def test_arena_is_the_default_one_with_the_robot_geometry(client: TestClient):
    experiment_id = _submit(client, {"name": "a", "ga": {"population_size": 4, "generations": 2}})
    body = client.get(f"/experiments/{experiment_id}/arena").json()
    arena = default_arena()
    assert (body["width_m"], body["height_m"]) == (arena.width_m, arena.height_m)
    assert len(body["obstacles"]) == len(arena.obstacles)
    assert len(body["robot_starts"]) == len(arena.robot_starts)
    assert len(body["moving_obstacle_starts"]) == len(arena.moving_obstacle_starts)
    assert body["body_radius_m"] == pytest.approx(0.0275)
    assert len(body["sensor_poses"]) == 8
    assert body["moving_obstacle_sensors"] == 6
    for obstacle in body["obstacles"]:
        assert (obstacle["polygon"] is None) != (obstacle["circle"] is None)


def test_arena_of_a_spec_with_its_own_arena(client: TestClient):
    custom = {
        "name": "box",
        "width_m": 2.0,
        "height_m": 1.0,
        "obstacles": [{"circle": {"center": [1.0, 0.5], "radius": 0.1}}],
        "robot_starts": [[0.2, 0.2, 0.0]],
    }
    experiment_id = _submit(client, {"name": "c", "arena": custom, "evaluation": {"copies": 1}})
    body = client.get(f"/experiments/{experiment_id}/arena").json()
    assert body["name"] == "box" and body["width_m"] == 2.0
    assert body["obstacles"] == [{"polygon": None, "circle": {"center": [1.0, 0.5], "radius": 0.1}}]
    assert body["moving_obstacle_starts"] == []


def test_arena_of_an_unknown_experiment_is_404(client: TestClient):
    response = client.get("/experiments/exp-nope/arena")
    assert response.status_code == 404
    assert response.json()["code"] == "not_found"


# -- POST /experiments/validate ------------------------------------------------------------------


def test_yaml_spec_is_validated_with_its_defaults_and_nothing_is_stored(client: TestClient):
    text = "name: y\nseed: 3\nga:\n  population_size: 10\n  generations: 4\n"
    response = client.post("/experiments/validate", content=text, headers=YAML)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["spec"]["ga"]["generations"] == 4
    assert body["spec"]["organiser"]["zero_utility"] == "B3.1"  # resolved
    assert body["robot_steps"] == 10 * 4 * 5 * 2000
    assert client.get("/experiments").json()["total"] == 0
    # the answer is a valid submission as it is
    assert client.post("/experiments", json=body["spec"], headers=AUTH).status_code == 201


def test_json_text_is_accepted_too(client: TestClient):
    response = client.post(
        "/experiments/validate",
        content='{"name": "j", "ga": {"generations": 3}}',
        headers={"Content-Type": "application/json"},
    )
    assert response.status_code == 200
    assert response.json()["spec"]["name"] == "j"


@pytest.mark.parametrize(
    ("text", "field", "words"),
    [
        ("ga:\n  generations: 1000000000\n", "ga.generations", "exceeds the limit"),
        ("ga: {generationz: 3}\n", "ga.generationz", "is not a spec field"),
        ("evaluation:\n  dt_s: .nan\n", "evaluation.dt_s", "not a finite number"),
        ("organiser: {behaviours: [B2.1]}\n", "organiser.behaviours", "B1"),
    ],
)
def test_invalid_spec_names_the_field(client: TestClient, text: str, field: str, words: str):
    response = client.post("/experiments/validate", content=text, headers=YAML)
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["code"] == "invalid_request"
    item = next(i for i in body["detail"] if i["field"] == field)
    assert words in item["message"]


def test_server_limits_are_checked_like_a_submission(tmp_path: Path):
    app = create_app(settings=Settings(data_dir=tmp_path, api_token=TOKEN, max_generations=50))
    with TestClient(app) as client:
        response = client.post(
            "/experiments/validate", content="ga: {generations: 51}", headers=YAML
        )
    assert response.status_code == 422
    item = response.json()["detail"][0]
    assert item["field"] == "ga.generations"
    assert "UMEVO_MAX_GENERATIONS" in item["message"]


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("name: [unclosed\n", "not valid YAML or JSON at line 2"),
        ("- a\n- b\n", "is a list, not a mapping"),
        ("", "the body is empty"),
        ("a: &x [1, 2]\nb: *x\n", "aliases (*name) are not accepted"),
        ("a: " + "[" * 40 + "]" * 40 + "\n", "nests deeper than 32 levels"),
        ("name: !!python/object:os.system ls\n", "not valid YAML or JSON"),
        ("name: a\x07b\n", "not valid YAML or JSON"),
    ],
)
def test_unusable_text_is_refused_with_what_is_wrong(client: TestClient, text: str, words: str):
    response = client.post("/experiments/validate", content=text, headers=YAML)
    assert response.status_code == 422, response.text
    assert words in response.json()["detail"][0]["message"]


def test_body_that_is_not_utf8_is_refused(client: TestClient):
    response = client.post("/experiments/validate", content=b"name: \xff\xfe", headers=YAML)
    assert response.status_code == 422
    assert "not UTF-8" in response.json()["detail"][0]["message"]


def test_validate_is_a_read_it_needs_the_token_only_with_auth_reads(tmp_path: Path):
    app = create_app(settings=Settings(data_dir=tmp_path, api_token=TOKEN, auth_reads=True))
    with TestClient(app) as client:
        assert (
            client.post("/experiments/validate", content="name: a", headers=YAML).status_code == 401
        )
        ok = client.post("/experiments/validate", content="name: a", headers={**YAML, **AUTH})
        assert ok.status_code == 200
        # the page itself and its files stay open: they hold no data
        assert client.get("/").status_code == 200
        assert client.get("/dashboard/app.js").status_code == 200


def test_body_above_the_size_limit_is_413(tmp_path: Path):
    app = create_app(settings=Settings(data_dir=tmp_path, api_token=TOKEN, max_body_bytes=1000))
    with TestClient(app) as client:
        response = client.post("/experiments/validate", content="#" * 2000, headers=YAML)
    assert response.status_code == 413
