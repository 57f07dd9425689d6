"""Verification of workers' results by re-evaluation: `Verifier` decides which claims of a
delivered batch to check, re-evaluates those chromosomes in this process, and quarantines a
worker whose claim does not reproduce.

A result that passed `validate_result` is well-formed, not necessarily true: anyone who can
push onto the results list can make up a self-consistent batch. An evaluation is a pure
function of (spec, generation seed, chromosome), so a claim is checked by evaluating the
same chromosome again and comparing every value bit for bit. Checked, before a batch counts:

- the batch's best individual, whenever its fitness reaches the highest fitness stored so far
  in the experiment (the best of earlier generations, and of this one so far): every value
  that could become the experiment's best so far is re-evaluated, so the reported best is
  always a verified one;
- from a worker identity (`trust`): every individual of its first batches, then one
  individual of a share of its batches that falls with its record of verified batches;
- without identities, from a claimed worker name: one individual, drawn at random, of the
  first batch each name delivers for an experiment, and of a share ``rate`` of its later
  batches (spot checks).

From identities, a generation's best and the elites it carries into the next are checked at
the boundary, before the GA is told the generation (`rollback.Rollbacks`). The draws decide
only what is checked, never what is stored, so a run of honest workers is bit-identical with
or without verification. A disproved batch is not
stored at all; an identity is quarantined everywhere (a claimed name for the experiment) and
its later results refused; the generations that stored its results unverified are computed
again (`rollback`).

Not verified: individuals of a batch that are neither its best above the record, nor drawn,
nor (from an identity) their generation's best or an elite. What an identity stored so
stays only until it is caught; under claimed names it stays.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import secrets
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from core.evaluation.evaluate import EvaluationResult, evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from server.coordinator.trust import Identities, Sender, TrustSchedule
from server.execution.batch import job_spec
from server.execution.messages import BatchResult, EvaluationJob, IndividualResult
from server.storage import Storage
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED

log = logging.getLogger(__name__)

DEFAULT_RATE = 0.05
QUARANTINE_REFRESH_S = 5.0  # how soon another coordinator's quarantine is seen here


@dataclass(frozen=True)
class SpotChecks:
    """Which individual of a delivered batch to re-evaluate at random, if any.

    ``rate``: the share of a worker's batches checked after its first (which always is);
    ``key``: the secret the draws are keyed with (random per process unless given).
    """

    rate: float = DEFAULT_RATE
    key: bytes = field(default_factory=lambda: secrets.token_bytes(32), repr=False)

    def __post_init__(self) -> None:
        if not 0.0 <= self.rate <= 1.0:
            raise ValueError(f"verify rate {self.rate!r} must be within 0..1 (0 turns it off)")

    def pick(self, job_id: str, worker: str, rows: int, first: bool) -> int | None:
        """The position (0..rows-1) of the individual to re-evaluate in ``worker``'s result
        for ``job_id``, or None. ``first``: the worker's first batch of the experiment."""
        if self.rate <= 0.0 or rows <= 0:
            return None
        digest = hmac.new(self.key, f"{job_id}\0{worker}".encode(), hashlib.sha256).digest()
        draw = int.from_bytes(digest[:8], "big") / 2.0**64
        if not first and draw >= self.rate:
            return None
        return int.from_bytes(digest[8:16], "big") % rows


def rows_to_verify(
    fitness: Sequence[float], record: float | None, spot: int | None
) -> tuple[int, ...]:
    """Positions of a batch to re-evaluate: its best individual when its fitness reaches
    ``record`` (None: nothing stored yet, so any best is a new one), and ``spot``."""
    rows: list[int] = []
    if len(fitness):
        best = int(np.argmax(fitness))
        if record is None or fitness[best] >= record:
            rows.append(best)
    if spot is not None and spot not in rows:
        rows.append(spot)
    return tuple(sorted(rows))


def disagreement(
    spec: ExperimentSpec, job: EvaluationJob, result: BatchResult, positions: Sequence[int]
) -> str | None:
    """None if re-evaluating the job's chromosomes at ``positions`` gives exactly what the
    result claims for them; otherwise what differs, for the first one that does."""
    if not positions:
        return None
    chromosomes = job.chromosome_array()[list(positions)]
    truth = evaluate(spec, chromosomes, job.generation_seed)
    names = truth.termination_names()
    for k, position in enumerate(positions):
        problem = _differs(result.individual(position), truth, names[k], k)
        if problem is not None:
            return problem
    return None


def _differs(
    claimed: IndividualResult, truth: EvaluationResult, names: list[str], k: int
) -> str | None:
    recomputed = {
        "fitness": float(truth.fitness[k]),
        "copy_fitness": truth.copy_fitness[k].tolist(),
        "termination": names,
        "termination_step": truth.termination_step[k].tolist(),
        "behaviour_share": truth.behaviour_share[k].tolist(),
    }
    for name, value in recomputed.items():
        got = getattr(claimed, name)
        if got != value:
            return (
                f"individual {claimed.index}: the result claims {name}={_short(got)}, "
                f"re-evaluating its chromosome gives {_short(value)}"
            )
    return None


def _short(value: object, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def warm_up() -> None:
    """Load (or compile) the simulator's kernels now, not at the first verification."""
    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 2}})
    evaluate(spec, np.zeros((1, genome_layout(spec.organiser).n_genes)), 0)


@dataclass
class _Quarantine:
    """The quarantined workers of one experiment as read from storage (until the monotonic
    time ``fresh_until``), plus what this coordinator quarantined since."""

    fresh_until: float
    reasons: dict[str, str]


@dataclass(frozen=True)
class Verdict:
    """What checking a result found: why it must be refused (None: it may be stored), and
    the positions of the batch that were re-evaluated and agreed."""

    refusal: str | None
    verified: tuple[int, ...] = ()


class Verifier:
    """The coordinator's re-evaluation of worker results (see the module docstring)."""

    def __init__(
        self,
        storage: Storage,
        spot_checks: SpotChecks | None = None,
        *,
        identities: Identities | None = None,
        schedule: TrustSchedule | None = None,
    ) -> None:
        self.storage = storage
        self.spot_checks = spot_checks or SpotChecks()
        self.identities = identities or Identities(storage)
        self.schedule = schedule or TrustSchedule(floor=self.spot_checks.rate)
        self._quarantine: dict[str, _Quarantine] = {}
        self._seen: dict[str, set[str]] = {}  # workers whose batches of an experiment came in
        self.verified = 0  # individuals re-evaluated so far (for benchmarks and logs)
        self.cpu_s = 0.0  # this thread's CPU time spent re-evaluating them

    def refusal(
        self, job: EvaluationJob, result: BatchResult, record: Callable[[], float | None]
    ) -> str | None:
        """Why ``result`` must not be stored, or None if it may (`check` under the worker
        name the result claims)."""
        return self.check(job, result, record, Sender(result.worker)).refusal

    def check(
        self,
        job: EvaluationJob,
        result: BatchResult,
        record: Callable[[], float | None],
        sender: Sender,
    ) -> Verdict:
        """Check ``result`` from ``sender`` before it counts.

        ``record()`` gives the value a claim must reach to be re-evaluated whatever the
        draw: the highest fitness stored so far in the experiment, up to and including the
        job's generation (None if none). A claim that does not reproduce quarantines its
        sender: an identity everywhere, a claimed name for the experiment.
        """
        if sender.identity_id is None:
            return self._check_claimed(job, result, record, sender.name)
        rows = result.rows
        drawn = self.schedule.positions(job.job_id(), sender, rows)
        fitness = result.fitness().tolist()
        positions = tuple(sorted(set(drawn) | set(rows_to_verify(fitness, record(), None))))
        problem = self._disagreement(job, result, positions)
        if problem is None:
            if positions:
                self.identities.verified(sender)
            return Verdict(None, positions)
        reason = f"{VERIFICATION_FAILED}: {problem}"
        where = f"generation {job.generation} batch {job.batch} of {job.experiment_id}"
        self.catch(sender, job.experiment_id, job.generation, job.batch, f"{where}: {reason}")
        return Verdict(reason)

    def catch(
        self, sender: Sender, experiment_id: str, generation: int, batch: int, reason: str
    ) -> None:
        """Quarantine the sender's identity everywhere (and show it for the experiment in
        ``/workers``); every identity's record falls back to the probation's end."""
        self.identities.quarantine(sender, reason, self.schedule.probation)
        self.storage.quarantine_worker(experiment_id, sender.name, generation, batch, reason)
        log.warning("quarantined worker identity %r: %s", sender.name, reason)

    def _disagreement(
        self, job: EvaluationJob, result: BatchResult, positions: Sequence[int]
    ) -> str | None:
        self.verified += len(positions)
        started = time.thread_time()
        problem = disagreement(job_spec(job), job, result, positions)
        self.cpu_s += time.thread_time() - started
        return problem

    def _check_claimed(
        self,
        job: EvaluationJob,
        result: BatchResult,
        record: Callable[[], float | None],
        worker: str,
    ) -> Verdict:
        """Without identities: quarantine per experiment under the claimed name, the first
        batch of each name and a share ``rate`` of the later ones spot-checked."""
        experiment_id = job.experiment_id
        quarantined = self._quarantined(experiment_id)
        if worker in quarantined:
            return Verdict(
                f"{QUARANTINED_WORKER} {worker!r}: its results for this experiment are "
                f"refused since {quarantined[worker]}"
            )
        seen = self._seen.setdefault(experiment_id, set())
        spot = self.spot_checks.pick(job.job_id(), worker, result.rows, worker not in seen)
        seen.add(worker)
        fitness = result.fitness().tolist()
        positions = rows_to_verify(fitness, record(), spot)
        problem = self._disagreement(job, result, positions)
        if problem is None:
            return Verdict(None, positions)
        reason = f"{VERIFICATION_FAILED}: {problem}"
        where = f"generation {job.generation} batch {job.batch}"
        self.storage.quarantine_worker(experiment_id, worker, job.generation, job.batch, reason)
        quarantined[worker] = f"{where}: {reason}"
        log.warning("quarantined worker %r for %s: %s", worker, experiment_id, reason)
        return Verdict(reason)

    def forget(self, experiment_id: str) -> None:
        """Drop what is cached about an experiment this coordinator gave up."""
        self._quarantine.pop(experiment_id, None)
        self._seen.pop(experiment_id, None)

    def _quarantined(self, experiment_id: str) -> dict[str, str]:
        """Workers quarantined for the experiment with their reasons, read from storage again
        every `QUARANTINE_REFRESH_S` (so that other coordinators' quarantines are seen too)."""
        now = time.monotonic()
        cached = self._quarantine.get(experiment_id)
        if cached is None or now >= cached.fresh_until:
            reasons = {
                q.worker: f"generation {q.generation} batch {q.batch}: {q.reason}"
                for q in self.storage.quarantined_workers(experiment_id)
            }
            cached = _Quarantine(now + QUARANTINE_REFRESH_S, reasons)
            self._quarantine[experiment_id] = cached
        return cached.reasons
