"""POST /sweeps, /sweeps/validate and GET /sweeps[/{id}]: a grid of experiments as one group."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.server.api.conftest import AUTH, tiny_spec


def sweep_body(**sweep: Any) -> dict[str, Any]:
    body = tiny_spec(name="grid")
    body["ga"] = {**body["ga"], "mutation": "gaussian"}
    body["sweep"] = sweep or {
        "grid": {"ga.mutation_sigma": [0.05, 0.2], "organiser.degree": [1, 2]},
        "seeds": [1, 2, 3],
    }
    return body


def _problems(response: Any) -> list[dict[str, Any]]:
    assert response.status_code == 422, response.text
    detail: list[dict[str, Any]] = response.json()["detail"]
    return detail


def test_a_sweep_is_stored_as_one_group_of_every_configuration_and_seed(client: TestClient):
    response = client.post("/sweeps", json=sweep_body(), headers=AUTH)

    assert response.status_code == 201, response.text
    sweep = response.json()
    assert response.headers["Location"] == f"/sweeps/{sweep['id']}"
    assert sweep["experiment_count"] == 12 and sweep["configuration_count"] == 4
    assert sweep["fields"] == ["ga.mutation_sigma", "organiser.degree"]
    assert sweep["seeds"] == [1, 2, 3] and sweep["statuses"] == {"queued": 12}
    assert [c["label"] for c in sweep["configurations"]] == [
        "ga.mutation_sigma=0.05, organiser.degree=1",
        "ga.mutation_sigma=0.05, organiser.degree=2",
        "ga.mutation_sigma=0.2, organiser.degree=1",
        "ga.mutation_sigma=0.2, organiser.degree=2",
    ]
    first = sweep["members"][0]
    assert first["configuration"] == {"ga.mutation_sigma": 0.05, "organiser.degree": 1}
    assert first["experiment"]["name"] == "grid mutation_sigma=0.05 degree=1 seed 1"
    # each experiment's stored spec is the base spec with its configuration and seed
    for member in sweep["members"]:
        experiment = client.get(f"/experiments/{member['experiment']['id']}").json()
        assert experiment["group_id"] == sweep["id"]
        assert experiment["seed"] == member["seed"]
        spec = experiment["spec"]
        assert spec["ga"]["mutation_sigma"] == member["configuration"]["ga.mutation_sigma"]
        assert spec["organiser"]["degree"] == member["configuration"]["organiser.degree"]
        assert spec["ga"]["population_size"] == 4 and spec["ga"]["mutation"] == "gaussian"
    assert client.get(f"/sweeps/{sweep['id']}").json() == sweep
    assert client.get("/sweeps").json()["items"][0]["id"] == sweep["id"]
    listed = client.get("/experiments", params={"sweep": sweep["id"], "limit": 200}).json()
    assert listed["total"] == 12


def test_a_sweep_in_yaml_is_read_like_a_spec_file(client: TestClient):
    text = (
        "name: yaml-grid\nga: {population_size: 4, generations: 2}\n"
        "evaluation: {steps: 20, copies: 1}\nsweep:\n  grid:\n    ga.elitism: [0, 1]\n"
    )
    response = client.post(
        "/sweeps", content=text, headers={**AUTH, "Content-Type": "application/yaml"}
    )
    assert response.status_code == 201, response.text
    assert response.json()["experiment_count"] == 2
    assert response.json()["seeds"] == [0]  # the spec's seed when sweep.seeds is not given


def test_validate_says_what_the_sweep_expands_to_and_costs_and_stores_nothing(
    client: TestClient,
):
    response = client.post("/sweeps/validate", json=sweep_body())
    assert response.status_code == 200, response.text
    check = response.json()
    assert check["experiments"] == 12 and check["configurations"] == 4
    assert check["robot_steps"] == 12 * 4 * 5 * 2 * 50  # population x gens x copies x steps
    assert check["names"][-1] == "grid mutation_sigma=0.2 degree=2 seed 3"
    assert client.get("/sweeps").json()["total"] == 0
    assert client.get("/experiments").json()["total"] == 0


def test_an_unknown_grid_field_is_a_422_naming_it_and_the_closest_one(client: TestClient):
    body = sweep_body(grid={"ga.mutaton_sigma": [0.1]})
    [problem] = _problems(client.post("/sweeps", json=body, headers=AUTH))
    assert problem["field"] == "sweep.grid.ga.mutaton_sigma"
    assert (
        "'mutaton_sigma' is not a field of ga; did you mean ga.mutation_sigma?"
        in (problem["message"])
    )
    assert client.get("/experiments").json()["total"] == 0  # nothing stored


def test_a_grid_value_the_spec_refuses_names_its_configuration(client: TestClient):
    body = sweep_body(grid={"organiser.degree": [2, 9]}, seeds=[1])
    [problem] = _problems(client.post("/sweeps", json=body, headers=AUTH))
    assert problem["field"] == "organiser.degree"
    assert problem["message"].startswith("with organiser.degree=9: organiser.degree=9 exceeds")
    assert client.get("/experiments").json()["total"] == 0  # not even the valid degree 2


def test_a_grid_above_the_server_limit_is_refused_whole(make_client: Any):
    client = make_client(max_sweep_experiments=10)
    [problem] = _problems(client.post("/sweeps", json=sweep_body(), headers=AUTH))
    assert problem["field"] == "sweep"
    assert "= 12 experiments, above the limit 10" in problem["message"]
    assert "UMEVO_MAX_SWEEP_EXPERIMENTS" in problem["fix"]
    assert client.get("/experiments").json()["total"] == 0


def test_a_server_limit_on_one_configuration_refuses_the_sweep(make_client: Any):
    client = make_client(max_generations=4)
    body = sweep_body(grid={"ga.generations": [3, 5]})
    [problem] = _problems(client.post("/sweeps", json=body, headers=AUTH))
    assert problem["message"].startswith("with ga.generations=5: ga.generations=5 exceeds")


def test_bad_sweep_sections_are_explained(client: TestClient):
    cases = {
        "sweep.seeds": sweep_body(grid={}, seeds=[1, 1]),
        "sweep.grid.seed": sweep_body(grid={"seed": [1, 2]}),
        "sweep.grid.ga.elitism": sweep_body(grid={"ga.elitism": []}),
        "sweep.sizes": sweep_body(grid={}, sizes=[1]),
    }
    for field, body in cases.items():
        [problem] = _problems(client.post("/sweeps", json=body, headers=AUTH))
        assert problem["field"] == field, problem
    no_section = tiny_spec()
    [problem] = _problems(client.post("/sweeps", json=no_section, headers=AUTH))
    assert problem["field"] == "sweep" and "has no sweep section" in problem["message"]


def test_submitting_a_sweep_needs_the_token_and_its_key_makes_it_idempotent(
    client: TestClient,
):
    assert client.post("/sweeps", json=sweep_body()).status_code == 401
    key = {**AUTH, "Idempotency-Key": "grid-1"}
    first = client.post("/sweeps", json=sweep_body(), headers=key).json()
    again = client.post("/sweeps", json=sweep_body(), headers=key)
    assert again.status_code == 201 and again.json()["id"] == first["id"]
    assert client.get("/experiments", params={"limit": 200}).json()["total"] == 12
    other = sweep_body(grid={"ga.elitism": [0, 1]})
    conflict = client.post("/sweeps", json=other, headers=key)
    assert conflict.status_code == 409
    assert conflict.json()["detail"][0]["field"] == "Idempotency-Key"


def test_an_unknown_sweep_or_query_parameter_is_named(client: TestClient):
    missing = client.get("/sweeps/swp-nope")
    assert missing.status_code == 404
    assert missing.json()["detail"][0]["message"] == "no sweep 'swp-nope'"
    assert "GET /sweeps lists the sweeps" in missing.json()["detail"][0]["fix"]
    unknown = client.get("/sweeps", params={"offest": 1})
    assert unknown.status_code == 422
    assert "did you mean 'offset'?" in unknown.json()["detail"][0]["message"]


def test_a_grid_above_the_confirmation_threshold_in_all_needs_confirming(make_client: Any):
    # each experiment is 4 x 5 x 2 x 50 = 2,000 robot-steps: 12 of them 24,000, above 20,000
    client = make_client(confirm_core_hours=20_000 / 3600, robot_steps_per_core_s=1.0)
    refused = client.post("/sweeps", json=sweep_body(), headers=AUTH)
    assert refused.status_code == 428
    [problem] = refused.json()["detail"]
    assert problem["field"] == "Confirm-Compute"
    assert problem["message"].startswith("the sweep's 12 experiments would take up to 24,000")
    assert "umevo sweep --yes" in problem["fix"]
    assert client.get("/experiments").json()["total"] == 0
    confirmed = client.post(
        "/sweeps", json=sweep_body(), headers={**AUTH, "Confirm-Compute": "yes"}
    )
    assert confirmed.status_code == 201
