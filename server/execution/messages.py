"""The JSON messages that cross Redis between the coordinator and the workers.

Every message is a frozen pydantic model that refuses unknown fields, non-finite numbers and
unbounded sizes. Results' floats travel as JSON numbers written with Python's ``repr``, which
round-trips every float64 exactly. Chromosomes travel as one base64 string of little-endian
float64 bytes with its shape (`Chromosomes`): exact too, and a third of the size of decimal
text.

- ``EvaluationJob``: coordinator -> worker, one batch of one generation.
- ``BatchResult``: worker -> coordinator, its individuals as one `ResultArrays` (one base64
  string of the batch's columns, what workers send), or, from earlier workers, one
  ``IndividualResult`` per chromosome.
- ``BatchFailure``: worker -> coordinator, the batch could not be evaluated (the coordinator
  treats it like an invalid result and dispatches the batch again).
"""

from __future__ import annotations

import base64
import binascii
from collections.abc import Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ModelWrapValidatorHandler,
    PrivateAttr,
    StringConstraints,
    model_validator,
)

from server.execution.result_arrays import (
    MAX_BATCH_ROWS,
    MAX_BEHAVIOURS,
    MAX_COPIES,
    Columns,
    ResultArrays,
)

MAX_SEED = 2**63 - 1
MAX_ID_LENGTH = 64  # server.storage.models.ID_LENGTH
MAX_WORKER_LENGTH = 200  # server.storage.models.NAME_LENGTH
MAX_GENERATION = 1_000_000
MAX_ATTEMPT = 1_000
MAX_INDIVIDUALS = 10_000  # GAConfig.population_size bound: indices and batches stay below it
MAX_GENES = 10_000  # core.spec.MAX_GENES
MAX_JOB_VALUES = 2_000_000  # genes per job: about 40 MB of JSON
MAX_ERROR_LENGTH = 2_000
RESULTS_KEY = "umevo:results"  # the Redis list workers push results onto

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.:-]*$"  # safe inside Redis keys and RQ job ids

ExperimentId = Annotated[
    str, StringConstraints(min_length=1, max_length=MAX_ID_LENGTH, pattern=ID_PATTERN)
]
WorkerName = Annotated[str, StringConstraints(min_length=1, max_length=MAX_WORKER_LENGTH)]
TerminationName = Annotated[str, StringConstraints(min_length=1, max_length=32)]


class _Message(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class BatchIds(_Message):
    """Which batch of which generation a message is about."""

    experiment_id: ExperimentId
    generation: int = Field(ge=0, le=MAX_GENERATION)
    batch: int = Field(ge=0, lt=MAX_INDIVIDUALS)
    first_index: int = Field(ge=0, lt=MAX_INDIVIDUALS)
    attempt: int = Field(ge=1, le=MAX_ATTEMPT, description="dispatch count of the batch")
    epoch: int = Field(
        default=0,
        ge=0,
        le=MAX_ATTEMPT,
        description="rollbacks of the experiment before the job: a result of an earlier epoch "
        "answers chromosomes that are no longer the generation's",
    )

    def job_id(self) -> str:
        """The RQ job id: deterministic, so a duplicate submission can be recognised."""
        base = f"umevo-{self.experiment_id}-g{self.generation}-b{self.batch}-a{self.attempt}"
        return base if self.epoch == 0 else f"{base}-r{self.epoch}"


_MAX_DATA_LENGTH = 4 * (MAX_JOB_VALUES * 8 + 2) // 3 + 4


def _check_matrix(shape: tuple[int, int], values: np.ndarray) -> None:
    """Raise ValueError unless ``values`` (flat float64) fill a finite matrix of ``shape``
    within the message bounds."""
    rows, n_genes = shape
    if not 1 <= rows <= MAX_BATCH_ROWS:
        raise ValueError(f"chromosomes has {rows} rows; expected 1 to {MAX_BATCH_ROWS}")
    if not 1 <= n_genes <= MAX_GENES:
        raise ValueError(f"chromosomes have {n_genes} genes; expected 1 to {MAX_GENES}")
    if rows * n_genes > MAX_JOB_VALUES:
        raise ValueError(
            f"the batch holds {rows} x {n_genes} genes, above the limit {MAX_JOB_VALUES}; "
            "split the generation into smaller batches"
        )
    if values.size != rows * n_genes:
        raise ValueError(
            f"chromosomes data holds {values.size} values, its shape says {rows} x {n_genes}"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError("chromosomes must be finite (no NaN or infinity)")


class _Decoded:
    """A cache of `Chromosomes.data` decoded; never part of a message's equality."""

    __slots__ = ("values",)

    def __init__(self) -> None:
        self.values: np.ndarray | None = None

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Decoded)

    __hash__ = object.__hash__


class Chromosomes(_Message):
    """A (rows, genes) float64 matrix as base64 of its little-endian bytes: a JSON value."""

    shape: tuple[int, int]
    data: str = Field(max_length=_MAX_DATA_LENGTH)
    _decoded: _Decoded = PrivateAttr(default_factory=lambda: _Decoded())

    @model_validator(mode="wrap")
    @classmethod
    def _consistent(cls, data: Any, handler: ModelWrapValidatorHandler[Chromosomes]) -> Chromosomes:
        if isinstance(data, Chromosomes):
            return data  # checked when it was made (`of` or validation): not decoded again
        chromosomes = handler(data)
        values = chromosomes._decode()
        _check_matrix(chromosomes.shape, values)
        chromosomes._decoded.values = values  # decoded once: `array` need not decode again
        return chromosomes

    def _decode(self) -> np.ndarray:
        try:
            raw = base64.b64decode(self.data, validate=True)
        except (binascii.Error, ValueError):
            raise ValueError("chromosomes data is not valid base64") from None
        if len(raw) % 8:
            raise ValueError("chromosomes data is not a whole number of float64 values")
        return np.frombuffer(raw, dtype="<f8")

    @classmethod
    def of(cls, array: np.ndarray | Sequence[Sequence[float]]) -> Chromosomes:
        """The message for a float64 matrix; the matrix is checked as the validator checks
        a received message, without encoding and decoding it twice."""
        rows = np.ascontiguousarray(array, dtype="<f8")
        if rows.ndim != 2:
            raise ValueError(f"chromosomes must be a 2-d array, not {rows.ndim}-d")
        shape = (int(rows.shape[0]), int(rows.shape[1]))
        _check_matrix(shape, rows.ravel())
        data = base64.b64encode(rows.tobytes()).decode("ascii")
        if len(data) > _MAX_DATA_LENGTH:  # unreachable below MAX_JOB_VALUES; keep the bound
            raise ValueError(f"chromosomes data has {len(data)} characters")
        return cls.model_construct(shape=shape, data=data)

    def array(self) -> np.ndarray:
        """The (rows, genes) float64 array, bit-identical to what was encoded."""
        values = self._decoded.values
        if values is None:
            values = self._decode()
        return values.reshape(self.shape).astype(np.float64)

    @property
    def rows(self) -> int:
        return self.shape[0]


class EvaluationJob(BatchIds):
    """Evaluate ``chromosomes`` (rows ``first_index``, ``first_index + 1``, ... of a generation)
    under ``spec`` (an ``ExperimentSpec.model_dump(mode="json")``) and ``generation_seed``."""

    spec: dict[str, Any]
    generation_seed: int = Field(ge=0, le=MAX_SEED)
    chromosomes: Chromosomes

    @model_validator(mode="after")
    def _fits_a_generation(self) -> EvaluationJob:
        rows = self.chromosomes.rows
        if self.first_index + rows > MAX_INDIVIDUALS:
            raise ValueError(
                f"first_index={self.first_index} + {rows} chromosomes exceeds the "
                f"{MAX_INDIVIDUALS} individuals a generation can have"
            )
        return self

    @classmethod
    def build(
        cls,
        *,
        experiment_id: str,
        generation: int,
        batch: int,
        first_index: int,
        attempt: int,
        spec: BaseModel | dict[str, Any],
        generation_seed: int,
        chromosomes: np.ndarray | Sequence[Sequence[float]],
        epoch: int = 0,
    ) -> EvaluationJob:
        """A job from a validated ``ExperimentSpec`` (or its JSON dict) and a float64 array.

        A dict given is kept, not copied: the jobs built from one share it (validation
        knows their spec's expectation by it); it is not to be changed afterwards."""
        spec_json = spec.model_dump(mode="json") if isinstance(spec, BaseModel) else spec
        job = cls(
            experiment_id=experiment_id,
            generation=generation,
            batch=batch,
            first_index=first_index,
            attempt=attempt,
            epoch=epoch,
            spec=spec_json,
            generation_seed=generation_seed,
            chromosomes=Chromosomes.of(chromosomes),
        )
        object.__setattr__(job, "spec", spec_json)  # validation copied it: the same keys
        return job

    def to_json_dict(self) -> dict[str, Any]:
        """The job as plain JSON values, as `model_dump(mode="json")` gives, more cheaply."""
        out = {name: getattr(self, name) for name in type(self).model_fields}
        out["chromosomes"] = {"shape": list(self.chromosomes.shape), "data": self.chromosomes.data}
        return out

    @property
    def n_chromosomes(self) -> int:
        return self.chromosomes.rows

    def jobs_per_generation(self) -> float:
        """About how many jobs this job's generation is split into: its population, as its
        spec says, over this job's chromosomes (a spec without one: as if the generation
        were as large as one can be). Above 1, other jobs share the generation's
        moving-obstacle trajectory, which is then worth computing once and carrying to
        each job instead of computed by each."""
        size = self.spec.get("ga", {}).get("population_size")
        population = size if isinstance(size, int) else MAX_INDIVIDUALS + 1
        return population / self.n_chromosomes

    def chromosome_array(self) -> np.ndarray:
        """The chromosomes as a (B, n_genes) float64 array."""
        return self.chromosomes.array()


class IndividualResult(_Message):
    """One chromosome's evaluation; ``index`` is its absolute index within the generation."""

    index: int = Field(ge=0, lt=MAX_INDIVIDUALS)
    fitness: float
    copy_fitness: list[float] = Field(min_length=1, max_length=MAX_COPIES)
    termination: list[TerminationName] = Field(min_length=1, max_length=MAX_COPIES)
    termination_step: list[int] = Field(min_length=1, max_length=MAX_COPIES)
    behaviour_share: list[float] = Field(min_length=1, max_length=MAX_BEHAVIOURS)


class BatchResult(BatchIds):
    """A worker's answer to one ``EvaluationJob``: one result per chromosome, in order, as
    ``arrays`` (`ResultArrays`, what workers send) or as ``results``, a list of
    `IndividualResult` (the form of earlier workers, still accepted); exactly one of them."""

    worker: WorkerName
    elapsed_s: float = Field(ge=0.0, le=1e7, description="evaluation wall time, s")
    evaluation_cpu_s: float = Field(
        default=0.0,
        ge=0.0,
        le=1e7,
        description="CPU time of the evaluation's own thread, s, the moving obstacles' "
        "trajectory left out (what the service costs beyond it is measured against it)",
    )
    results: list[IndividualResult] | None = Field(
        default=None, min_length=1, max_length=MAX_BATCH_ROWS
    )
    arrays: ResultArrays | None = None
    _columns: list[Columns] = PrivateAttr(default_factory=list)

    @model_validator(mode="after")
    def _one_form(self) -> BatchResult:
        if (self.results is None) == (self.arrays is None):
            raise ValueError(
                "a result carries its individuals either as 'arrays' or as 'results', "
                "exactly one of them"
            )
        return self

    @property
    def rows(self) -> int:
        """How many individuals the result holds."""
        return self.arrays.rows if self.arrays is not None else len(self.results or ())

    def columns(self) -> Columns:
        """The individuals' values as arrays (for the list form, once its shapes were
        checked: `server.execution.validate`)."""
        if self.arrays is not None:
            return self.arrays.columns()
        if not self._columns:
            self._columns.append(Columns.of_lists(list(self.results or ())))
        return self._columns[0]

    def individual(self, position: int) -> IndividualResult:
        """The result at ``position`` as an `IndividualResult`."""
        if self.results is not None:
            return self.results[position]
        c = self.columns()
        return IndividualResult.model_construct(
            index=self.first_index + position,
            fitness=float(c.fitness[position]),
            copy_fitness=c.copy_fitness[position].tolist(),
            termination=c.termination_names()[position],
            termination_step=c.termination_step[position].tolist(),
            behaviour_share=c.behaviour_share[position].tolist(),
        )

    def fitness(self) -> np.ndarray:
        """Fitness of each result, in order: (B,) float64."""
        if self.arrays is not None:
            return self.arrays.columns().fitness
        return np.array([r.fitness for r in self.results or ()], dtype=np.float64)


class BatchFailure(BatchIds):
    """A worker could not evaluate the batch; ``error`` says why (truncated)."""

    worker: WorkerName
    error: str = Field(max_length=MAX_ERROR_LENGTH)

    @classmethod
    def for_job(cls, job: EvaluationJob, worker: str, error: BaseException | str) -> BatchFailure:
        text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
        if len(text) > MAX_ERROR_LENGTH:
            text = text[: MAX_ERROR_LENGTH - 3] + "..."
        return cls(
            experiment_id=job.experiment_id,
            generation=job.generation,
            batch=job.batch,
            first_index=job.first_index,
            attempt=job.attempt,
            epoch=job.epoch,
            worker=worker[:MAX_WORKER_LENGTH],
            error=text,
        )


def check_results_key(results_key: str) -> str:
    """``results_key`` if it is ``RESULTS_KEY`` or below it (``umevo:results:...``)."""
    if results_key != RESULTS_KEY and not results_key.startswith(RESULTS_KEY + ":"):
        raise ValueError(
            f"results_key={results_key!r} must be {RESULTS_KEY!r} or start with "
            f"'{RESULTS_KEY}:'; results go nowhere else in Redis"
        )
    return results_key
