"""The client's sweep calls: submit a sweep file, read it back as a DataFrame, label runs."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from core.spec import ExperimentSpec
from server.client import Client, InvalidRequest, NotFound, WaitTimeout
from server.storage import ExperimentStatus
from tests.server.api.conftest import AUTH, seed_generation, storage_of

SWEEP = """\
name: grid
ga: {population_size: 4, generations: 1}
evaluation: {steps: 30, copies: 2}
sweep:
  grid:
    ga.elitism: [0, 1]
    organiser.degree: [1, 2]
  seeds: [4, 5]
"""


@pytest.fixture
def api(client: TestClient) -> Client:
    client.headers.update(AUTH)
    return Client(client)


def test_a_sweep_file_becomes_a_dataframe_of_its_experiments(
    api: Client, client: TestClient, tmp_path: Path
) -> None:
    path = tmp_path / "sweep.yaml"
    path.write_text(SWEEP)
    assert api.validate_sweep(str(path))["experiments"] == 8
    sweep = api.submit_sweep(str(path), idempotency_key="grid-1")
    assert api.submit_sweep(str(path), idempotency_key="grid-1")["id"] == sweep["id"]
    storage = storage_of(client)
    ran = sweep["members"][5]["experiment"]["id"]  # elitism 1, degree 1, seed 5
    spec = ExperimentSpec.model_validate(client.get(f"/experiments/{ran}").json()["spec"])
    seeded = seed_generation(storage, ran, spec)
    storage.set_status(ran, ExperimentStatus.RUNNING)
    storage.set_status(ran, ExperimentStatus.COMPLETED)

    frame = api.sweep_frame(sweep["id"])

    assert list(frame.columns) == [
        "experiment_id",
        "name",
        "configuration",
        "ga.elitism",
        "organiser.degree",
        "seed",
        "status",
        "best_fitness",
        "current_generation",
        "generations",
    ]
    assert len(frame) == 8 and list(frame.index) == list(range(8))
    assert list(frame["seed"]) == [4, 5] * 4
    assert list(frame["ga.elitism"]) == [0, 0, 0, 0, 1, 1, 1, 1]
    row = frame.loc[5]
    assert row["experiment_id"] == ran and row["status"] == "completed"
    assert row["configuration"] == "ga.elitism=1, organiser.degree=1"
    assert row["best_fitness"] == float(seeded.result.fitness[seeded.best_index])
    assert frame["best_fitness"].isna().sum() == 7
    by_configuration = frame.groupby("configuration")["best_fitness"].max()
    assert by_configuration["ga.elitism=1, organiser.degree=1"] == row["best_fitness"]
    assert [s["id"] for s in api.sweeps()["items"]] == [sweep["id"]]
    with pytest.raises(WaitTimeout, match=f"sweep {sweep['id']} has not ended after 0 s"):
        api.wait_sweep(sweep["id"], timeout=0, poll_interval=0)


def test_labels_from_the_client_and_a_refused_sweep(api: Client, client: TestClient) -> None:
    experiment_id = api.submit({"name": "one", "ga": {"population_size": 4, "generations": 1}})[
        "id"
    ]
    assert api.tag(experiment_id, "baseline", "x")["tags"] == ["baseline", "x"]
    assert api.untag(experiment_id, "x")["tags"] == ["baseline"]
    assert api.note(experiment_id, "first")["note"] == "first"
    assert api.archive(experiment_id)["archived"] is True
    assert api.experiments()["total"] == 0
    assert api.experiments(archived="any", tag="baseline")["total"] == 1
    assert api.unarchive(experiment_id)["archived"] is False
    api.cancel(experiment_id)
    assert api.delete(experiment_id)["rows"]["experiments"] == 1
    with pytest.raises(NotFound):
        api.experiment(experiment_id)
    with pytest.raises(InvalidRequest, match="not a field of ga"):
        api.submit_sweep({"name": "bad", "sweep": {"grid": {"ga.nope": [1]}}})
