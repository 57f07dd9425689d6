"""`server.client.Client` against the API (a TestClient; no coordinator, so experiments stay
where a test puts them): what it sends, what it reads back, and the errors it raises."""

from __future__ import annotations

import builtins
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fastapi.testclient import TestClient

from core.spec import ExperimentSpec
from server.client import (
    ApiError,
    Client,
    ClientError,
    ExperimentFailed,
    InvalidRequest,
    MissingDependency,
    NotFound,
    ServerUnreachable,
    SpecError,
    Unauthorized,
    WaitTimeout,
)
from tests.server.api.conftest import Seeded, tiny_spec
from tests.serving import free_port


def test_submit_takes_a_dict_a_spec_model_and_yaml_or_json_files(
    api: Client, tmp_path: Path
) -> None:
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(tiny_spec(name="from-yaml")))
    (tmp_path / "spec.json").write_text(json.dumps(tiny_spec(name="from-json")))
    model = ExperimentSpec.model_validate(tiny_spec(name="from-model"))
    sent = [tiny_spec(name="from-dict"), model, str(tmp_path / "spec.yaml"), tmp_path / "spec.json"]
    names = [api.submit(spec)["name"] for spec in sent]
    assert names == ["from-dict", "from-model", "from-yaml", "from-json"]
    assert api.experiments()["total"] == 4


def test_submit_with_the_same_idempotency_key_returns_the_same_experiment(api: Client) -> None:
    first = api.submit(tiny_spec(), idempotency_key="notebook-cell-3")
    again = api.submit(tiny_spec(), idempotency_key="notebook-cell-3")
    assert again["id"] == first["id"]
    assert api.experiments()["total"] == 1


def test_a_refused_spec_raises_with_the_status_field_and_fix(api: Client) -> None:
    with pytest.raises(InvalidRequest) as caught:
        api.submit(tiny_spec(ga={"generations": 10**9}))
    error = caught.value
    assert isinstance(error, ApiError) and isinstance(error, ClientError)
    assert (error.status, error.code, error.field) == (422, "invalid_request", "ga.generations")
    assert error.fix and "20000" in error.fix
    assert "ga.generations" in str(error) and error.fix in str(error)
    assert api.experiments()["total"] == 0


def test_a_spec_that_cannot_be_sent_is_a_spec_error_naming_the_field(
    api: Client, tmp_path: Path
) -> None:
    with pytest.raises(SpecError, match="no spec file at"):
        api.submit(tmp_path / "missing.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(SpecError, match="is a list, not a mapping of spec fields"):
        api.submit(tmp_path / "list.yaml")
    with pytest.raises(SpecError, match=r"evaluation\.dt_s is nan"):
        api.submit(tiny_spec(evaluation={"dt_s": float("nan")}))
    assert api.experiments()["total"] == 0


def test_a_write_without_a_token_is_unauthorized(client: TestClient) -> None:
    with pytest.raises(Unauthorized) as caught:
        Client(client).submit(tiny_spec())
    assert caught.value.status == 401 and caught.value.field == "Authorization"


def test_an_unknown_experiment_is_not_found(api: Client) -> None:
    with pytest.raises(NotFound) as caught:
        api.experiment("exp-000000000000")
    assert caught.value.status == 404
    with pytest.raises(NotFound):
        api.best("exp-000000000000")


def test_an_unreachable_server_raises_server_unreachable() -> None:
    url = f"http://127.0.0.1:{free_port()}"
    with Client(url, token="t") as nobody, pytest.raises(ServerUnreachable, match="cannot reach"):
        nobody.experiments()


def test_history_gives_numpy_arrays_per_generation(api: Client, seeded: Seeded) -> None:
    history = api.history(seeded.experiment_id)
    fitness = seeded.result.fitness
    assert len(history) == 1 and history.generation.tolist() == [0]
    assert history.best.dtype == np.float64
    assert history.best[0] == pytest.approx(fitness.max())
    assert history.mean[0] == pytest.approx(fitness.mean())
    assert history.min[0] == pytest.approx(fitness.min())
    assert history.std[0] == pytest.approx(fitness.std())
    expected = np.quantile(fitness, [0, 0.1, 0.25, 0.5, 0.75, 0.9, 1])
    np.testing.assert_allclose(history.quantiles, [expected])
    assert history.evaluations.tolist() == [len(fitness)]


def test_generations_frame_is_a_dataframe_indexed_by_generation(
    api: Client, seeded: Seeded
) -> None:
    pytest.importorskip("pandas")
    frame = api.generations_frame(seeded.experiment_id)
    assert list(frame.index) == [0]
    assert {"best", "mean", "min", "std", "wall_s", "p50"} <= set(frame.columns)
    assert frame.loc[0, "p50"] == pytest.approx(np.median(seeded.result.fitness))
    assert frame.loc[0, "best"] == pytest.approx(seeded.result.fitness.max())
    assert frame.equals(api.history(seeded.experiment_id).to_dataframe())


def test_without_pandas_the_frame_says_to_pip_install_it(
    api: Client, seeded: Seeded, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_import = builtins.__import__

    def no_pandas(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(MissingDependency, match="pip install pandas") as caught:
        api.generations_frame(seeded.experiment_id)
    assert isinstance(caught.value, ImportError)
    assert len(api.history(seeded.experiment_id)) == 1  # numpy needs nothing more


def test_best_organiser_has_the_chromosome_and_readable_polynomials(
    api: Client, seeded: Seeded
) -> None:
    organiser = api.best_organiser(seeded.experiment_id)
    assert organiser is not None
    assert organiser.index == seeded.best_index and organiser.generation == 0
    np.testing.assert_array_equal(organiser.chromosome, seeded.chromosomes[seeded.best_index])
    assert organiser.fitness == pytest.approx(seeded.result.fitness.max())
    assert organiser.utilities["B1.1"].startswith("U[B1.1] =")
    shown = str(organiser)
    assert "U[B1.1] =" in shown and f"individual {seeded.best_index}" in shown


def test_best_organiser_is_none_before_a_generation_completes(api: Client) -> None:
    experiment = api.submit(tiny_spec())
    assert api.best_organiser(experiment["id"]) is None


def test_replay_of_the_best_reproduces_its_stored_fitness(api: Client, seeded: Seeded) -> None:
    trace = api.replay(seeded.experiment_id, stride=10)
    assert (trace["generation"], trace["individual"]) == (0, seeded.best_index)
    assert trace["reproduces_stored_fitness"] is True
    assert len(trace["copies"]) == seeded.spec.evaluation.copies
    png = api.replay_png(seeded.experiment_id)
    assert png.startswith(b"\x89PNG")


def test_wait_gives_up_after_its_timeout_and_leaves_the_experiment(api: Client) -> None:
    experiment = api.submit(tiny_spec())  # no coordinator here: it stays queued
    seen: list[dict[str, Any]] = []
    with pytest.raises(WaitTimeout, match="still queued") as caught:
        api.wait(experiment["id"], timeout=0, progress=seen.append)
    assert caught.value.experiment["status"] == "queued"
    assert [e["id"] for e in seen] == [experiment["id"]]
    assert api.experiment(experiment["id"])["status"] == "queued"


def test_wait_raises_when_the_experiment_ends_cancelled(
    api: Client, capsys: pytest.CaptureFixture[str]
) -> None:
    experiment = api.submit(tiny_spec())
    api.cancel(experiment["id"])
    with pytest.raises(ExperimentFailed, match="ended cancelled") as caught:
        api.wait(experiment["id"], progress=True)
    assert caught.value.experiment["status"] == "cancelled"
    assert f"{experiment['id']} cancelled: 0/5 generations" in capsys.readouterr().err


@pytest.mark.parametrize("odd_id", ["exp-1?limit=1", "exp 1#x"])
def test_an_id_with_url_characters_is_sent_as_one_path_segment(api: Client, odd_id: str) -> None:
    # The id went into the path unquoted: "exp-1?limit=1" asked for exp-1 with a query
    # parameter, "exp 1#x" for "exp 1".
    with pytest.raises(NotFound) as caught:
        api.experiment(odd_id)
    assert (caught.value.field, caught.value.items[0].value) == ("experiment", odd_id)
    with pytest.raises(NotFound) as caught:
        api.generations(odd_id)
    assert caught.value.items[0].value == odd_id


def test_a_server_url_without_its_scheme_says_so_not_is_it_running() -> None:
    # "localhost:PORT" was "cannot reach the umevo server at localhost:PORT/ (Request URL is
    # missing an 'http://' or 'https://' protocol.); is it running?"
    typed = f"localhost:{free_port()}"
    with Client(typed, token="t") as client, pytest.raises(ServerUnreachable) as caught:
        client.experiments()
    message = str(caught.value)
    assert "does not start with http:// or https://" in message
    assert f"http://{typed}" in message and "is it running" not in message
