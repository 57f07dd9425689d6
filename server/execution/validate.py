"""`validate_result`: the coordinator's gate for untrusted worker results.

A worker can be buggy, stale or hostile, so its result is checked against the job it claims to
answer before anything is stored: its size, its shape, its ids, and that its numbers are
consistent with the spec (copies, fitness measure, termination names, behaviour shares).
A result from an earlier *attempt* of the same batch is accepted: evaluation is a pure
function of (spec, generation seed, chromosome), so a late answer is still the right answer.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from pydantic import ValidationError

from core.evaluation.organiser import genome_layout
from core.sim.env import RUNNING, TERMINATION_NAMES
from core.spec import ExperimentSpec
from server.execution.columns_check import check_columns
from server.execution.errors import InvalidResult
from server.execution.messages import (
    BatchFailure,
    BatchIds,
    BatchResult,
    EvaluationJob,
    IndividualResult,
)
from server.execution.signing import SIGNATURE_FIELDS

MAX_RESULT_BYTES = 64 * 1024 * 1024
SUM_REL_TOL = 1e-9  # numpy's pairwise sum may differ from another summation order by ulps
SHARE_TOL = 1e-6
_ID_FIELDS = ("experiment_id", "generation", "batch", "first_index", "attempt", "epoch")


@dataclass(frozen=True)
class Expectation:
    """What a valid result of a job must look like, derived from its spec."""

    copies: int
    steps: int
    fitness_measure: str
    behaviours: tuple[str, ...]

    @classmethod
    def of(cls, job: EvaluationJob) -> Expectation:
        # A coordinator's jobs of one experiment share its spec dict: known by identity, it
        # is not dumped to JSON again for each result (the entry holds the dict, so its id
        # is not reused while cached).
        spec = job.spec
        known = _BY_IDENTITY.get(id(spec))
        if known is not None and known[0] is spec:
            return known[1]
        expectation = _expectation(json.dumps(spec, sort_keys=True))
        with _BY_IDENTITY_LOCK:
            if len(_BY_IDENTITY) >= 32:
                _BY_IDENTITY.pop(next(iter(_BY_IDENTITY)))
            _BY_IDENTITY[id(spec)] = (spec, expectation)
        return expectation

    def max_bytes(self, rows: int) -> int:
        """A generous bound on the JSON size of a valid result with ``rows`` individuals."""
        per_row = 512 + 128 * self.copies + 64 * len(self.behaviours)
        return 4096 + rows * per_row


_BY_IDENTITY: dict[int, tuple[dict[str, Any], Expectation]] = {}
_BY_IDENTITY_LOCK = threading.Lock()


@lru_cache(maxsize=32)
def _expectation(spec_json: str) -> Expectation:
    spec = ExperimentSpec.model_validate(json.loads(spec_json))
    return Expectation(
        copies=spec.evaluation.copies,
        steps=spec.evaluation.steps,
        fitness_measure=spec.evaluation.fitness_measure,
        behaviours=genome_layout(spec.organiser).behaviours,
    )


def validate_result(
    job: EvaluationJob, raw: object, max_bytes: int = MAX_RESULT_BYTES
) -> BatchResult:
    """The ``BatchResult`` in ``raw`` (a decoded JSON value, or JSON text as str/bytes) if it
    is a valid answer to ``job``; raises ``InvalidResult(reason)`` otherwise."""
    expected = Expectation.of(job)
    limit = min(max_bytes, expected.max_bytes(job.n_chromosomes))
    data = _decode(raw, limit)
    if not isinstance(data, Mapping):
        raise InvalidResult(
            f"the result is a JSON {_json_kind(data)}, not an object with the BatchResult fields"
        )
    # The signature is the envelope's (`signing`), checked before: not part of the result.
    data = {k: v for k, v in data.items() if k not in SIGNATURE_FIELDS}
    if "error" in data:
        raise InvalidResult(_failure_reason(data))
    try:
        result = BatchResult.model_validate(data, strict=True)
    except ValidationError as exc:
        raise InvalidResult(f"malformed result: {_describe(exc)}") from None
    _check_ids(job, result)
    if result.rows != job.n_chromosomes:
        raise InvalidResult(
            f"the result has {result.rows} individuals; the job sent "
            f"{job.n_chromosomes} chromosomes"
        )
    if result.results is None:
        check_columns(expected, result)
    else:  # the list form of earlier workers
        for position, individual in enumerate(result.results):
            _check_individual(expected, job.first_index + position, position, individual)
    return result


def claimed_job_id(raw: object) -> str | None:
    """The job id a raw result (or failure) says it answers, or None if it names none.

    Only for finding the job to validate against: the claim itself proves nothing.
    """
    if not isinstance(raw, Mapping):
        return None
    try:
        ids = BatchIds.model_validate({k: raw[k] for k in _ID_FIELDS if k in raw}, strict=True)
    except ValidationError:
        return None
    return ids.job_id()


class DecodedJSON(dict[str, Any]):
    """A JSON object decoded from ``json_bytes`` bytes of text (``text``, if kept): its size
    and its signature are checked without encoding it again."""

    def __init__(
        self, value: Mapping[str, Any], *, json_bytes: int, text: bytes | None = None
    ) -> None:
        super().__init__(value)
        self.json_bytes = json_bytes
        self.text = text


def _decode(raw: object, limit: int) -> object:
    if isinstance(raw, DecodedJSON):
        _check_size(raw.json_bytes, limit)
        return raw
    if isinstance(raw, bytes | bytearray | str):
        size = len(raw.encode("utf-8", "surrogatepass") if isinstance(raw, str) else raw)
        _check_size(size, limit)
        try:
            return json.loads(raw)
        except (ValueError, RecursionError) as exc:
            raise InvalidResult(f"the result is not valid JSON: {exc}") from None
    try:
        text = json.dumps(raw, separators=(",", ":"), ensure_ascii=False, allow_nan=True)
    except (TypeError, ValueError, RecursionError) as exc:
        raise InvalidResult(f"the result is not a JSON value: {exc}") from None
    _check_size(len(text.encode("utf-8", "surrogatepass")), limit)
    return raw


def _check_size(size: int, limit: int) -> None:
    if size > limit:
        raise InvalidResult(
            f"the result is {size} bytes of JSON, above the limit {limit} for this job"
        )


def _json_kind(value: object) -> str:
    kinds: tuple[tuple[type | tuple[type, ...], str], ...] = (
        (list, "array"),
        (str, "string"),
        (bool, "boolean"),
        ((int, float), "number"),
        (type(None), "null"),
    )
    return next((name for kind, name in kinds if isinstance(value, kind)), type(value).__name__)


def _failure_reason(data: Mapping[str, Any]) -> str:
    try:
        failure = BatchFailure.model_validate(data, strict=True)
    except ValidationError as exc:
        return f"malformed failure report: {_describe(exc)}"
    return f"worker {failure.worker!r} could not evaluate the batch: {failure.error}"


def _describe(exc: ValidationError, limit: int = 3) -> str:
    parts = []
    for error in exc.errors()[:limit]:
        where = ".".join(str(p) for p in error["loc"]) or "(top level)"
        got = repr(error.get("input"))
        if len(got) > 40:
            got = got[:37] + "..."
        parts.append(f"{where}: {error['msg']} (got {got})")
    more = exc.error_count() - limit
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")


def _check_ids(job: EvaluationJob, result: BatchResult) -> None:
    for field in ("experiment_id", "generation", "batch", "first_index"):
        got, want = getattr(result, field), getattr(job, field)
        if got != want:
            raise InvalidResult(
                f"{field}={got!r} does not match the job's {field}={want!r}; "
                "the result answers another job"
            )


_RUNNING = TERMINATION_NAMES[RUNNING]
_KNOWN_TERMINATIONS = frozenset(TERMINATION_NAMES.values())


def _check_individual(
    expected: Expectation, index: int, position: int, r: IndividualResult
) -> None:
    # Run for every individual of every result: the messages are built only on failure.
    if r.index != index:
        raise InvalidResult(
            f"results[{position}].index={r.index}; expected first_index + {position} = "
            f"{index} (one result per chromosome, in order)"
        )
    copies = expected.copies
    if not len(r.copy_fitness) == len(r.termination) == len(r.termination_step) == copies:
        for name, values in (
            ("copy_fitness", r.copy_fitness),
            ("termination", r.termination),
            ("termination_step", r.termination_step),
        ):
            if len(values) != copies:
                raise InvalidResult(
                    f"results[{position}].{name} has {len(values)} entries; the spec "
                    f"evaluates {copies} copies"
                )
    if r.fitness < 0 or min(r.copy_fitness) < 0:
        raise InvalidResult(
            f"results[{position}] has negative fitness ({r.fitness!r}, copies "
            f"{r.copy_fitness!r}); fitness is distance travelled, never below 0"
        )
    if expected.fitness_measure == "min":
        combined = min(r.copy_fitness)
        consistent = r.fitness == combined
    else:
        combined = math.fsum(r.copy_fitness)
        consistent = math.isclose(r.fitness, combined, rel_tol=SUM_REL_TOL, abs_tol=1e-12)
    if not consistent:
        raise InvalidResult(
            f"results[{position}].fitness={r.fitness!r} is not the "
            f"{expected.fitness_measure} {combined!r} of its copy_fitness"
        )
    steps = expected.steps
    for copy, (name, step) in enumerate(zip(r.termination, r.termination_step, strict=True)):
        if name not in _KNOWN_TERMINATIONS:
            raise InvalidResult(
                f"results[{position}].termination[{copy}]={name!r} is not one of "
                f"{sorted(_KNOWN_TERMINATIONS)}"
            )
        if not (step == -1 if name == _RUNNING else 1 <= step <= steps):
            raise InvalidResult(
                f"results[{position}].termination_step[{copy}]={step} does not fit "
                f"termination {name!r} (-1 when running, else 1..{steps})"
            )
    share = r.behaviour_share
    if len(share) != len(expected.behaviours):
        raise InvalidResult(
            f"results[{position}].behaviour_share has {len(share)} entries; the organiser "
            f"has {len(expected.behaviours)} behaviours {list(expected.behaviours)}"
        )
    if (
        min(share) < -SHARE_TOL
        or max(share) > 1 + SHARE_TOL
        or not math.isclose(math.fsum(share), 1.0, abs_tol=SHARE_TOL)
    ):
        raise InvalidResult(
            f"results[{position}].behaviour_share={share!r} is not a distribution "
            "(each in [0, 1], sum 1)"
        )
