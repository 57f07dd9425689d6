"""Generations, individuals, the best individual and replays of a seeded generation."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from core.evaluation.evaluate import evaluate
from server.api.services import results as results_service
from server.storage import EvaluationRecord
from tests.server.api.conftest import Seeded, storage_of, submit


def test_generations_report_statistics(client: TestClient, seeded: Seeded) -> None:
    page = client.get(f"/experiments/{seeded.experiment_id}/generations").json()
    assert page["total"] == 1
    (generation,) = page["items"]
    fitness = seeded.result.fitness
    assert generation["status"] == "complete"
    assert generation["evaluations"] == generation["size"] == 4
    assert generation["best"] == pytest.approx(fitness.max())
    assert generation["mean"] == pytest.approx(fitness.mean())
    assert generation["min"] == pytest.approx(fitness.min())
    assert generation["std"] == pytest.approx(fitness.std())
    assert generation["wall_s"] == pytest.approx(0.5)
    assert generation["seed"] == seeded.seed

    experiment = client.get(f"/experiments/{seeded.experiment_id}").json()
    assert experiment["current_generation"] == 1
    assert experiment["progress"] == pytest.approx(1 / 5)
    assert experiment["best"] == {
        "fitness": pytest.approx(fitness.max()),
        "generation": 0,
        "index": seeded.best_index,
    }


def test_generation_quantiles_match_numpy_quantile_of_the_stored_fitness(
    client: TestClient, seeded: Seeded
) -> None:
    url = f"/experiments/{seeded.experiment_id}/generations"
    (generation,) = client.get(url).json()["items"]
    individuals = client.get(f"{url}/0/individuals?chromosomes=false").json()["items"]
    stored = np.array([ind["fitness"] for ind in individuals])
    names = ["p0", "p10", "p25", "p50", "p75", "p90", "p100"]
    levels = [0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0]
    expected = dict(zip(names, np.quantile(stored, levels).tolist(), strict=True))
    assert generation["quantiles"] == expected
    assert generation["quantiles"]["p0"] == generation["min"]
    assert generation["quantiles"]["p100"] == generation["best"]


def test_generation_quantiles_are_null_until_the_generation_completes(
    client: TestClient, seeded: Seeded
) -> None:
    storage = storage_of(client)
    storage.start_generation(seeded.experiment_id, 1, 7, seeded.chromosomes, batch_size=2)
    page = client.get(f"/experiments/{seeded.experiment_id}/generations?offset=1").json()
    (evaluating,) = page["items"]
    assert evaluating["status"] == "pending"
    assert evaluating["quantiles"] is None and evaluating["best"] is None


def test_individuals_page_with_chromosomes(client: TestClient, seeded: Seeded) -> None:
    url = f"/experiments/{seeded.experiment_id}/generations/0/individuals"
    page = client.get(url, params={"limit": 2, "offset": 1}).json()
    assert (page["total"], page["limit"], page["offset"]) == (4, 2, 1)
    assert [item["index"] for item in page["items"]] == [1, 2]
    first = page["items"][0]
    np.testing.assert_array_equal(first["chromosome"], seeded.chromosomes[1])
    assert first["fitness"] == seeded.result.fitness[1]
    assert first["copy_fitness"] == seeded.result.copy_fitness[1].tolist()
    assert len(first["termination"]["reason"]) == len(first["termination"]["step"]) == 2
    assert set(first["behaviour_share"]) == {"B1.1", "B2.1", "B3.1", "B4.1"}

    bare = client.get(url, params={"chromosomes": "false"}).json()
    assert all(item["chromosome"] is None for item in bare["items"])
    assert (
        client.get(f"/experiments/{seeded.experiment_id}/generations/7/individuals").status_code
        == 404
    )


def test_best_renders_polynomials_and_layout(client: TestClient, seeded: Seeded) -> None:
    best = client.get(f"/experiments/{seeded.experiment_id}/best").json()
    assert (best["generation"], best["index"]) == (0, seeded.best_index)
    assert best["fitness"] == pytest.approx(seeded.result.fitness.max())
    assert len(best["chromosome"]) == best["layout"]["n_genes"]
    assert best["utilities"]["B3.1"] == "U[B3.1] = 0"
    assert best["utilities"]["B1.1"].startswith("U[B1.1] = ")
    assert " S0" in best["utilities"]["B1.1"] and " E" in best["utilities"]["B1.1"]
    assert "exp(-" in best["abstract_variables"]["B1.1"]
    assert best["layout"]["variables"][:2] == ["S0", "S1"]


def test_best_before_any_generation_is_404(client: TestClient) -> None:
    experiment_id = submit(client)
    response = client.get(f"/experiments/{experiment_id}/best")
    assert response.status_code == 404
    assert "no best individual yet" in response.json()["detail"][0]["message"]


def test_replay_of_best_reproduces_stored_fitness(client: TestClient, seeded: Seeded) -> None:
    trace = client.get(f"/experiments/{seeded.experiment_id}/replay").json()
    assert (trace["generation"], trace["individual"]) == (0, seeded.best_index)
    assert trace["stored_fitness"] > 0  # a non-trivial fitness to reproduce
    assert trace["reproduces_stored_fitness"] is True
    assert trace["fitness"] == trace["stored_fitness"]
    assert trace["generation_seed"] == seeded.seed
    assert trace["stride"] == 1 and trace["behaviours"] == ["B1.1", "B2.1", "B3.1", "B4.1"]
    assert len(trace["copies"]) == 2
    copy = trace["copies"][0]
    end = copy["termination_step"] if copy["termination_step"] >= 0 else 50
    assert len(copy["poses"]) == 51 and len(copy["poses"][0]) == 3
    assert len(copy["active"]) == 50 and set(copy["active"][:end]) <= {0, 1, 2, 3}
    assert len(copy["battery"]) == 51 and len(copy["sensors"][0]) == 8
    assert len(copy["utilities"][0]) == 4 and len(copy["abstract"][0]) == 3
    assert sum(c["fitness"] for c in trace["copies"]) == pytest.approx(trace["fitness"])
    assert len(trace["moving_obstacles"]) == 51


def test_replay_detects_a_stored_fitness_it_cannot_reproduce(
    client: TestClient, seeded: Seeded
) -> None:
    storage = storage_of(client)
    spec = seeded.spec
    chromosomes = seeded.chromosomes + 0.5
    storage.start_generation(seeded.experiment_id, 1, 99, chromosomes, batch_size=4)
    honest = evaluate(spec, chromosomes, 99).fitness
    storage.record_results(
        seeded.experiment_id,
        1,
        [
            EvaluationRecord(index=i, fitness=float(honest[i]) + (7.0 if i == 2 else 0.0))
            for i in range(4)
        ],
        worker="liar",
    )
    url = f"/experiments/{seeded.experiment_id}/replay"
    assert (
        client.get(url, params={"generation": 1, "individual": 2}).json()[
            "reproduces_stored_fitness"
        ]
        is False
    )
    assert (
        client.get(url, params={"generation": 1, "individual": 1}).json()[
            "reproduces_stored_fitness"
        ]
        is True
    )
    fittest = client.get(url, params={"generation": 1}).json()
    assert fittest["individual"] == 2  # the generation's highest stored fitness


def test_replay_stride_subsamples_and_is_bounded(
    client: TestClient, seeded: Seeded, monkeypatch: pytest.MonkeyPatch
) -> None:
    url = f"/experiments/{seeded.experiment_id}/replay"
    coarse = client.get(url, params={"stride": 10}).json()
    assert coarse["stride"] == 10
    assert len(coarse["copies"][0]["poses"]) == 6 and len(coarse["copies"][0]["active"]) == 5

    monkeypatch.setattr(results_service, "MAX_REPLAY_VALUES", 1_000)
    response = client.get(url, params={"stride": 1})
    assert response.status_code == 422
    item = response.json()["detail"][0]
    assert item["field"] == "stride" and "stride >=" in item["fix"]
    automatic = client.get(url).json()
    assert automatic["stride"] > 1


def test_replay_parameters_are_checked(client: TestClient, seeded: Seeded) -> None:
    url = f"/experiments/{seeded.experiment_id}/replay"
    response = client.get(url, params={"individual": 1})
    assert response.status_code == 422
    assert response.json()["detail"][0]["field"] == "generation"
    response = client.get(url, params={"generation": 0, "individual": 9})
    assert response.status_code == 404
    assert "0..3" in response.json()["detail"][0]["fix"]
    assert client.get(url, params={"generation": 3}).status_code == 404
    assert client.get(url, params={"stride": 0}).status_code == 422


def test_arena_png(client: TestClient, seeded: Seeded) -> None:
    url = f"/experiments/{seeded.experiment_id}/replay/arena.png"
    response = client.get(url)
    assert response.status_code == 200
    assert response.headers["content-type"] == "image/png"
    assert response.content.startswith(b"\x89PNG\r\n\x1a\n")
    other = client.get(url, params={"generation": 0, "individual": 0})
    assert other.content.startswith(b"\x89PNG") and other.content != response.content
