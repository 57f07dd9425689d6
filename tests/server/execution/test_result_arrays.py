"""The arrays form of a result (`ResultArrays`, what workers send): exact, and checked
vectorised by `validate_result` with the rules (and messages) of the list form."""

from __future__ import annotations

import base64
import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from core.sim.env import RUNNING
from server.execution.batch import run_job
from server.execution.errors import InvalidResult
from server.execution.messages import BatchResult, EvaluationJob
from server.execution.result_arrays import TERMINATION_CODES, ResultArrays
from server.execution.validate import validate_result
from tests.worker.support import chromosomes, list_form, make_job, tiny_spec

Raw = dict[str, Any]


@pytest.fixture(scope="module")
def job() -> EvaluationJob:
    spec = tiny_spec()
    return make_job(spec, chromosomes(spec, 6), generation=1, batch=1, first_index=6)


@pytest.fixture(scope="module")
def good(job: EvaluationJob) -> Raw:
    return run_job(job.to_json_dict(), "host:1")


def _columns(raw: Raw) -> dict[str, np.ndarray]:
    c = BatchResult.model_validate(raw).columns()
    return {
        "fitness": c.fitness.copy(),
        "copy_fitness": c.copy_fitness.copy(),
        "behaviour_share": c.behaviour_share.copy(),
        "termination_step": c.termination_step.copy(),
        "termination": c.termination.copy(),
    }


def _with(raw: Raw, change: Callable[[dict[str, np.ndarray]], None]) -> Raw:
    columns = _columns(raw)
    change(columns)
    return raw | {"arrays": ResultArrays.encode(**columns)}


def test_the_arrays_form_is_what_the_list_form_says_bit_for_bit(
    job: EvaluationJob, good: Raw
) -> None:
    arrays = validate_result(job, copy.deepcopy(good))
    listed = validate_result(job, list_form(good))
    assert [arrays.individual(k) for k in range(arrays.rows)] == listed.results
    for name in ("fitness", "copy_fitness", "behaviour_share"):
        got = getattr(arrays.columns(), name)
        want = getattr(listed.columns(), name)
        np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))


def _negative(c: dict[str, np.ndarray]) -> None:
    c["copy_fitness"][2] = -1.0
    c["fitness"][2] = -1.0 * c["copy_fitness"].shape[1]


def _not_the_sum(c: dict[str, np.ndarray]) -> None:
    c["fitness"][3] += 0.5


def _unknown_code(c: dict[str, np.ndarray]) -> None:
    c["termination"][1, 0] = len(TERMINATION_CODES)


def _survivor_with_a_step(c: dict[str, np.ndarray]) -> None:
    c["termination"][4, 1] = RUNNING
    c["termination_step"][4, 1] = 7


def _ended_without_a_step(c: dict[str, np.ndarray]) -> None:
    c["termination"][0, 0] = TERMINATION_CODES.index("collision")
    c["termination_step"][0, 0] = -1


def _past_the_last_step(c: dict[str, np.ndarray]) -> None:
    c["termination"][5, 0] = TERMINATION_CODES.index("battery")
    c["termination_step"][5, 0] = 10**6


def _shares_not_a_distribution(c: dict[str, np.ndarray]) -> None:
    c["behaviour_share"][1] = 0.5 / c["behaviour_share"].shape[1]


def _negative_share(c: dict[str, np.ndarray]) -> None:
    c["behaviour_share"][2, 0] = -0.5
    c["behaviour_share"][2, 1] += 0.5


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_negative, r"results\[2\] has negative fitness"),
        (_not_the_sum, r"results\[3\]\.fitness=.* is not the sum"),
        (_unknown_code, r"results\[1\]\.termination\[0\] has code 4"),
        (_survivor_with_a_step, r"results\[4\]\.termination_step\[1\]=7 does not fit"),
        (_ended_without_a_step, r"results\[0\]\.termination_step\[0\]=-1 does not fit"),
        (_past_the_last_step, r"results\[5\]\.termination_step\[0\]=1000000 does not fit"),
        (_shares_not_a_distribution, r"results\[1\]\.behaviour_share=.* not a distribution"),
        (_negative_share, r"results\[2\]\.behaviour_share=.* not a distribution"),
    ],
    ids=lambda v: v.__name__.strip("_").replace("_", " ") if callable(v) else None,
)
def test_arrays_that_are_no_evaluation_are_refused_naming_the_individual(
    job: EvaluationJob, good: Raw, change: Callable[[dict[str, np.ndarray]], None], message: str
) -> None:
    with pytest.raises(InvalidResult, match=message):
        validate_result(job, _with(good, change))


def _arrays(raw: Raw, **fields: Any) -> Raw:
    return raw | {"arrays": raw["arrays"] | fields}


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda raw: _arrays(raw, data=raw["arrays"]["data"][:-8]), "bytes"),
        (lambda raw: _arrays(raw, data="not base64!"), "not valid base64"),
        (lambda raw: _arrays(raw, rows=5), "bytes"),
        (lambda raw: _arrays(raw, copies=raw["arrays"]["copies"] + 1), "bytes"),
        (lambda raw: raw | {"results": list_form(raw)["results"]}, "exactly one"),
        (lambda raw: {k: v for k, v in raw.items() if k != "arrays"}, "exactly one"),
        (lambda raw: _arrays(raw, extra=1), "extra"),
    ],
    ids=[
        "data cut short",
        "data not base64",
        "rows not what the data holds",
        "copies not what the data holds",
        "both forms",
        "neither form",
        "an extra field",
    ],
)
def test_malformed_arrays_are_refused_saying_what_is_wrong(
    job: EvaluationJob, good: Raw, mutate: Callable[[Raw], Raw], message: str
) -> None:
    with pytest.raises(InvalidResult, match=message):
        validate_result(job, mutate(copy.deepcopy(good)))


def test_arrays_with_nan_are_refused(job: EvaluationJob, good: Raw) -> None:
    # A worker's own encoding refuses NaN (test_jobs); a forger writes the bytes itself.
    c = _columns(good)
    c["copy_fitness"][0, 0] = np.nan
    raw = b"".join(
        np.ascontiguousarray(c[name], dtype=dtype).tobytes()
        for name, dtype in (
            ("fitness", "<f8"),
            ("copy_fitness", "<f8"),
            ("behaviour_share", "<f8"),
            ("termination_step", "<i4"),
            ("termination", "u1"),
        )
    )
    forged = _arrays(good, data=base64.b64encode(raw).decode("ascii"))
    with pytest.raises(InvalidResult, match="finite"):
        validate_result(job, forged)


def test_arrays_for_another_number_of_copies_are_refused(job: EvaluationJob, good: Raw) -> None:
    def one_copy_more(c: dict[str, np.ndarray]) -> None:
        for name in ("copy_fitness", "termination_step", "termination"):
            c[name] = np.concatenate([c[name], c[name][:, :1]], axis=1)
        c["fitness"] = c["copy_fitness"].sum(axis=1)

    with pytest.raises(InvalidResult, match="copies per individual; the spec evaluates"):
        validate_result(job, _with(good, one_copy_more))
