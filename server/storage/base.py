"""The storage contract: everything the coordinator, the REST API and the CLI persist.

One implementation exists today, :class:`server.storage.sql.SqlStorage` (SQLite and Postgres);
the contract test suite in ``tests/server/storage/`` runs against every backend.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from datetime import datetime

import numpy.typing as npt

from server.storage.group_records import (
    ExperimentLabels,
    GroupPage,
    GroupRecord,
    MemberInput,
)
from server.storage.records import (
    BestSoFar,
    Dispatch,
    EvaluationRecord,
    ExperimentPage,
    ExperimentRecord,
    ExperimentStatus,
    FloatArray,
    GenerationRecord,
    GenerationStats,
    GenerationTime,
    IndividualRecord,
    JSONValue,
    NextGeneration,
    QuarantinedWorker,
    RejectedResult,
    RejectionTally,
    TaskKey,
    TaskRecord,
)
from server.storage.trust_records import Rollback, Taint, WorkerIdentity


class Storage(abc.ABC):
    """Persistent state of experiments, generations, individuals and evaluation tasks.

    Guarantees every implementation must keep:

    - **Thread-safe**: one instance may be shared by all threads (and, through the database,
      by several processes); each call runs in its own transaction.
    - **Every write is idempotent**: repeating a call with the same arguments (a retry after a
      lost connection, a coordinator resuming after a crash, a duplicated worker result) leaves
      the same state as calling it once. First writer wins: a stored fitness is never
      overwritten.
    - **Atomic**: each write is one transaction; a generation is stored with all of its
      individuals and tasks or not at all, and completing it writes its statistics and the
      experiment's GA state together. Transient connection errors retry the whole transaction.
    - **Values, not rows**: results are frozen dataclasses from ``server.storage.records``.
    - **Two methods delete**: ``delete_experiment`` removes every row of one final
      experiment, in every table, in one transaction; ``roll_back`` deletes the generations
      of an experiment that used results of a worker identity caught later, to be computed
      again. Nothing else deletes anything.
    - Datetimes are timezone-aware UTC. Missing objects raise
      :class:`~server.storage.errors.NotFound`; forbidden status changes raise
      :class:`~server.storage.errors.InvalidTransition`.
    """

    # -- experiments ---------------------------------------------------------------------------

    @abc.abstractmethod
    def create_experiment(
        self,
        spec: Mapping[str, JSONValue],
        seed: int,
        name: str,
        owner: str | None = None,
        *,
        experiment_id: str | None = None,
    ) -> ExperimentRecord:
        """Store a new queued experiment and return it.

        Pass ``experiment_id`` (e.g. from an idempotency key) to make a retried request return
        the existing experiment; the same id with a different spec, seed, name or owner raises
        ``Conflict``. Without it a fresh ``exp-<12 hex>`` id is generated.
        """

    @abc.abstractmethod
    def get_experiment(self, experiment_id: str) -> ExperimentRecord:
        """The experiment, or ``NotFound``."""

    @abc.abstractmethod
    def list_experiments(
        self,
        *,
        status: ExperimentStatus | None = None,
        owner: str | None = None,
        limit: int = 50,
        offset: int = 0,
        archived: bool | None = None,
        tag: str | None = None,
        group_id: str | None = None,
    ) -> ExperimentPage:
        """Experiments, newest first, optionally filtered by status, owner, archived or not
        (None: both), a tag and/or the group they belong to."""

    @abc.abstractmethod
    def set_status(
        self, experiment_id: str, status: ExperimentStatus, *, error: str | None = None
    ) -> ExperimentRecord:
        """Move the experiment to ``status`` if the lifecycle allows it, else ``InvalidTransition``.

        Setting the current status again is a no-op (``error`` is still stored if given).
        The first move to running sets ``started_at``; a final status sets ``finished_at``.
        """

    @abc.abstractmethod
    def extend_experiment(
        self,
        experiment_id: str,
        *,
        expected_spec: Mapping[str, JSONValue],
        spec: Mapping[str, JSONValue],
        ga_state: Mapping[str, JSONValue] | None,
        status: ExperimentStatus,
    ) -> ExperimentRecord:
        """Give the experiment a new spec and GA state (more generations) and ``status``, in
        one transaction: the only way out of ``completed`` or ``cancelled``.

        Allowed from completed, cancelled or paused to running, and from paused to paused.
        ``Conflict`` unless the stored spec is still ``expected_spec`` (someone extended it
        since it was read); ``InvalidTransition`` from any other status. Clears
        ``finished_at``; the generations, individuals and best so far stay as stored. Calling
        it again once done (the spec already ``spec``, the status ``status``) changes nothing.
        """

    # -- leases (one coordinator works on an experiment at a time) -----------------------------

    @abc.abstractmethod
    def acquire_lease(self, experiment_id: str, owner: str, ttl_s: float) -> bool:
        """Atomically take or extend the lease for ``ttl_s`` seconds.

        Succeeds when the lease is free, expired, or already held by ``owner``; False when
        another owner holds an unexpired lease. ``NotFound`` if the experiment does not exist.
        """

    @abc.abstractmethod
    def release_lease(self, experiment_id: str, owner: str) -> bool:
        """Give the lease up if ``owner`` holds it; False (and no change) otherwise."""

    @abc.abstractmethod
    def take_over_leases(
        self, previous_owners: Sequence[str], owner: str, ttl_s: float
    ) -> tuple[str, ...]:
        """Atomically give ``owner`` for ``ttl_s`` seconds every lease held by one of
        ``previous_owners``, expired or not; the ids of those experiments.

        Only for holders known to be gone (a coordinator's dead predecessors in the same
        deployment, `server.coordinator.identity`): a lease held by anyone else, e.g. another
        live process of the same deployment under a name of its own, is untouched.
        """

    @abc.abstractmethod
    def experiments_needing_work(
        self, owner: str, *, limit: int = 100
    ) -> tuple[ExperimentRecord, ...]:
        """Queued or running experiments whose lease is free, expired or held by ``owner``.

        Oldest first. The caller must still ``acquire_lease`` before working on one.
        """

    @abc.abstractmethod
    def checkpoint(self, *, truncate: bool = False) -> None:
        """Do now, when nothing waits on it, the upkeep that would otherwise fall inside some
        later commit: for SQLite, a passive checkpoint of the write-ahead log into the
        database file (it copies what other writers committed too, and waits for no reader).
        Nothing for other backends. Safe to call at any time from any process.

        ``truncate=True`` is for the end of a run (an experiment reached a final state, the
        process shuts down): SQLite then copies the whole log and truncates it to zero bytes,
        waiting (up to the busy timeout) for readers of older snapshots; if one outlasts
        that, the log stays as it is until the next call."""

    @abc.abstractmethod
    def check_schema(self) -> None:
        """Raise :class:`~server.storage.errors.SchemaNotReady` (naming the revision, the head
        and ``umevo db upgrade``) unless the database is migrated to the head revision.

        Any call may also raise it when it finds a table missing (the schema was dropped or
        never created), instead of the driver's error."""

    @abc.abstractmethod
    def write_epoch(self) -> int:
        """A number that moves after each write transaction of this instance ends (committed
        or not), never back: an answer built from reads begun under one value may be stale
        once it has moved. Writes by other instances or processes do not move it."""

    # -- generations ---------------------------------------------------------------------------

    @abc.abstractmethod
    def start_generation(
        self,
        experiment_id: str,
        generation: int,
        seed: int,
        chromosomes: npt.ArrayLike,
        batch_size: int,
    ) -> GenerationRecord:
        """Store generation ``generation`` with its individuals and evaluation tasks at once.

        ``chromosomes`` has shape ``(n_individuals, n_genes)``; tasks cover consecutive
        batches of ``batch_size`` individuals. If the generation already exists nothing is
        written and the stored generation is returned (its stored chromosomes win).
        """

    @abc.abstractmethod
    def get_generation(self, experiment_id: str, generation: int) -> GenerationRecord:
        """The generation, or ``NotFound``."""

    @abc.abstractmethod
    def generation_history(self, experiment_id: str) -> tuple[GenerationRecord, ...]:
        """All generations of the experiment in order (``NotFound`` for an unknown one)."""

    @abc.abstractmethod
    def generation_time(self, experiment_id: str) -> GenerationTime:
        """The summed wall time of its complete generations and the start of its open one
        (``NotFound`` for an unknown experiment); one aggregate, however many generations."""

    @abc.abstractmethod
    def complete_generation(
        self,
        experiment_id: str,
        generation: int,
        stats: GenerationStats,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
    ) -> GenerationRecord:
        """Mark the generation complete and advance the experiment, in one transaction.

        Writes the statistics, the experiment's ``ga_state``, ``current_generation =
        generation + 1`` (never lowered) and, if given, the best individual so far. Raises
        ``IncompleteGeneration`` while an individual has no fitness. Completing an already
        complete generation changes nothing and returns it.
        """

    @abc.abstractmethod
    def complete_and_start_generation(
        self,
        experiment_id: str,
        generation: int,
        stats: GenerationStats,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
        next_generation: NextGeneration,
        *,
        last_results: Sequence[EvaluationRecord] = (),
        worker: str | None = None,
        earlier_results: Sequence[tuple[Sequence[EvaluationRecord], str | None]] = (),
    ) -> GenerationRecord | None:
        """``complete_generation(generation)``, then ``start_generation(generation + 1)`` with
        every new task marked dispatched to its job (as ``mark_jobs_dispatched`` would), all
        in one transaction: the boundary between two generations in one write.

        ``last_results`` (from ``worker``), if given, are the results that complete the
        generation, stored first in the same transaction as ``record_results`` stores them;
        then the experiment must be running and none of them stored already, else
        ``Conflict``. ``earlier_results``: more results of the generation, each batch with
        its worker, stored before ``last_results`` on the same terms (a coordinator that
        held them back to write them with the boundary).

        Returns the new generation (``evaluating``). If generation + 1 already exists, only
        the completion (and the results) is written and None is returned: its stored tasks
        are the truth, and the caller dispatches them as usual. Raises what the two calls
        raise, writing nothing.
        """

    # -- individuals ---------------------------------------------------------------------------

    @abc.abstractmethod
    def get_individuals(
        self,
        experiment_id: str,
        generation: int,
        *,
        only_unevaluated: bool = False,
        limit: int | None = None,
        offset: int = 0,
    ) -> tuple[IndividualRecord, ...]:
        """Individuals of the generation ordered by index (an empty tuple if it has none)."""

    @abc.abstractmethod
    def get_chromosomes(self, experiment_id: str, generation: int) -> FloatArray:
        """The generation's chromosomes as one read-only ``(n_individuals, n_genes)`` float64
        array in index order: the values ``get_individuals`` returns, bit for bit, without a
        record per individual. ``NotFound`` if the generation does not exist."""

    @abc.abstractmethod
    def get_fitness(self, experiment_id: str, generation: int) -> FloatArray:
        """The generation's fitness as a read-only ``(n_individuals,)`` float64 array in index
        order, NaN where an individual has none yet. ``NotFound`` if the generation does not
        exist."""

    @abc.abstractmethod
    def record_results(
        self,
        experiment_id: str,
        generation: int,
        results: Sequence[EvaluationRecord],
        worker: str | None,
    ) -> int:
        """Store fitness for individuals that have none yet; return how many were stored.

        Results for individuals already evaluated (late or duplicated) or for indices outside
        the generation are ignored. Tasks whose individuals are all evaluated become done.
        ``NotFound`` if the generation does not exist.
        """

    @abc.abstractmethod
    def best_individual(self, experiment_id: str) -> IndividualRecord | None:
        """The best individual recorded by ``complete_generation`` so far, or None."""

    # -- evaluation tasks ----------------------------------------------------------------------

    @abc.abstractmethod
    def tasks_for_generation(self, experiment_id: str, generation: int) -> tuple[TaskRecord, ...]:
        """All tasks of the generation ordered by batch."""

    @abc.abstractmethod
    def pending_or_expired_tasks(
        self, experiment_id: str, generation: int, now: datetime | None = None
    ) -> tuple[TaskRecord, ...]:
        """Tasks to (re)dispatch: pending ones and dispatched ones whose deadline is before now."""

    @abc.abstractmethod
    def mark_dispatched(self, keys: Sequence[TaskKey], job_id: str, deadline: datetime) -> int:
        """Record that job ``job_id`` evaluates these tasks until ``deadline``.

        Increments ``attempts`` of each task not yet done and not already carrying ``job_id``
        (so repeating the call is a no-op); returns the number of tasks changed. The
        generation becomes ``evaluating``.
        """

    @abc.abstractmethod
    def mark_jobs_dispatched(self, dispatches: Sequence[Dispatch]) -> int:
        """``mark_dispatched`` for many tasks, each with its own job and deadline, in one
        transaction; the same rules per task. Returns the number of tasks changed."""

    @abc.abstractmethod
    def extend_deadline(self, key: TaskKey, job_id: str, deadline: datetime) -> bool:
        """Move the deadline of the task if it still waits on job ``job_id`` (a job that is
        queued but not started yet); False, and no change, otherwise."""

    # -- rejected worker results ---------------------------------------------------------------

    @abc.abstractmethod
    def record_rejected(
        self,
        experiment_id: str,
        generation: int,
        batch: int,
        reason: str,
        *,
        worker: str | None = None,
    ) -> bool:
        """Count one refused worker result of the batch, with the batch's current dispatch
        attempt, its kind (``records.rejection_kind(reason)``) and the worker it claimed.

        Every call is counted (twenty forgeries for one batch are twenty), and returns True;
        it stores a row of its own while the experiment has fewer than
        ``rejected_rows_per_experiment`` and the worker name fewer than
        ``rejected_rows_per_worker``, and past them only moves a counter per experiment,
        kind and name (the name if it has rows, else one for every other name), so what a
        hostile worker can make the server store is bounded.
        """

    @abc.abstractmethod
    def count_rejected(self, experiment_id: str, *, generation: int | None = None) -> int:
        """How many results of the experiment were refused (of one generation: how many
        stored as rows; those past the caps keep no generation)."""

    @abc.abstractmethod
    def count_rejected_unstored(self, experiment_id: str) -> int:
        """How many of the experiment's refusals were counted past the caps, without a row
        (no reason, generation or time kept; `record_rejected`)."""

    @abc.abstractmethod
    def rejection_tallies(
        self, experiment_id: str, *, limit: int = 20
    ) -> tuple[int, tuple[RejectionTally, ...]]:
        """How many distinct worker names had a result of the experiment refused, and the
        ``limit`` with the most refusals (most first, then by name), each by kind."""

    @abc.abstractmethod
    def rejected_results(
        self, experiment_id: str, *, limit: int = 100
    ) -> tuple[RejectedResult, ...]:
        """The most recent rejections, newest first, with their reasons."""

    @abc.abstractmethod
    def count_rejected_total(self, *, reason_prefix: str | None = None) -> int:
        """How many results were rejected over all experiments (only those whose reason
        starts with ``reason_prefix``, if given: ``records.VERIFICATION_FAILED``,
        ``records.QUARANTINED_WORKER``)."""

    @abc.abstractmethod
    def count_rejected_by_kind(self, experiment_id: str | None = None) -> dict[str, int]:
        """Refused results by kind, over all experiments or of one: every kind of
        ``records.REJECTION_KINDS`` (0 where none), then any other kind stored."""

    # -- quarantined workers -------------------------------------------------------------------

    @abc.abstractmethod
    def quarantine_worker(
        self, experiment_id: str, worker: str, generation: int, batch: int, reason: str
    ) -> bool:
        """Record that ``worker``'s result for the batch did not survive re-evaluation; its
        results for the experiment are refused from then on. The first record per (experiment,
        worker) is kept; returns whether this call stored it. ``NotFound`` for an unknown
        experiment."""

    @abc.abstractmethod
    def quarantined_workers(
        self, experiment_id: str | None = None, *, limit: int = 1000
    ) -> tuple[QuarantinedWorker, ...]:
        """The quarantined workers of one experiment (or of all), newest first."""

    # -- groups (sweeps) -----------------------------------------------------------------------

    @abc.abstractmethod
    def create_group(
        self,
        name: str,
        definition: Mapping[str, JSONValue],
        members: Sequence[MemberInput],
        owner: str | None = None,
        *,
        group_id: str | None = None,
    ) -> GroupRecord:
        """Store a group and all of its experiments (queued, owned by ``owner``) in one
        transaction: all of them or none.

        Pass ``group_id`` (e.g. from an idempotency key) to make a retry return the existing
        group; its members' ids are then derived from it. The same id with another
        definition, name or owner raises ``Conflict``. Without it a fresh ``swp-<12 hex>``
        id is generated and each member gets a fresh experiment id.
        """

    @abc.abstractmethod
    def get_group(self, group_id: str) -> GroupRecord:
        """The group with its members in order, or ``NotFound``."""

    @abc.abstractmethod
    def list_groups(self, *, limit: int = 50, offset: int = 0) -> GroupPage:
        """Groups, newest first."""

    # -- tags, notes, archiving and deletion ---------------------------------------------------

    @abc.abstractmethod
    def labels(self, experiment_ids: Sequence[str]) -> dict[str, ExperimentLabels]:
        """The labels of each experiment (empty ones for an experiment without any, or for
        an id that does not exist), keyed by id."""

    @abc.abstractmethod
    def update_labels(
        self,
        experiment_id: str,
        *,
        add_tags: Sequence[str] = (),
        remove_tags: Sequence[str] = (),
        note: str | None = None,
        archived: bool | None = None,
    ) -> ExperimentLabels:
        """Remove ``remove_tags``, add ``add_tags``, set the note (None: keep it; "": clear
        it) and archive or unarchive (None: keep), in one transaction; the labels after it.

        Idempotent; ``InvalidArgument`` for a malformed tag, a note above
        ``MAX_NOTE_CHARS`` or more than ``MAX_TAGS`` tags (nothing written); ``NotFound``.
        Archiving again keeps the first ``archived_at``.
        """

    @abc.abstractmethod
    def delete_experiment(self, experiment_id: str) -> dict[str, int]:
        """Remove every row of the experiment from every table (generations, individuals,
        tasks, rejections, quarantines, labels, tags, its group membership; a group left
        without members goes too) in one transaction; the rows removed per table.

        Only a final (completed, cancelled, failed) experiment: else ``Conflict`` and nothing
        removed. ``NotFound`` if it does not exist (so a repeated call raises it).
        """

    # -- worker identities, provenance and rollbacks ---------------------------------------------

    @abc.abstractmethod
    def add_worker_identity(
        self, identity_id: str, name: str, secret: str, verify_key: str
    ) -> WorkerIdentity:
        """Record a worker credential an operator issues; ``Conflict`` if the name or id is
        taken (by a revoked identity too: a name is never given twice)."""

    @abc.abstractmethod
    def worker_identities(self) -> tuple[WorkerIdentity, ...]:
        """Every identity ever issued, oldest first (revoked and quarantined ones too)."""

    @abc.abstractmethod
    def revoke_worker_identity(self, name: str) -> WorkerIdentity:
        """Refuse the identity's results from now on; ``NotFound`` for an unknown name."""

    @abc.abstractmethod
    def quarantine_identity(self, identity_id: str, reason: str, *, trust_cap: int) -> bool:
        """Quarantine the identity everywhere (its results refused, in every experiment);
        every identity's record of verified batches is capped at ``trust_cap``. True if this
        call quarantined it."""

    @abc.abstractmethod
    def record_verified_batch(self, identity_id: str) -> None:
        """One more batch of the identity's whose re-evaluation agreed (its record)."""

    @abc.abstractmethod
    def record_provenance(
        self,
        experiment_id: str,
        generation: int,
        entries: Sequence[tuple[int, str, int]],
        *,
        verified: Mapping[str, int] | None = None,
    ) -> None:
        """Before the generation's values count: each (batch, identity id, unverified) says
        the identity delivered the batch with that many values stored without re-evaluation
        (the first row per experiment, generation, batch and identity is kept; batch -1: some
        batch of the generation). ``verified``: identity id -> batches to add to its record,
        in the same transaction."""

    @abc.abstractmethod
    def tainted_generation(self, experiment_id: str) -> Taint | None:
        """The first generation of the experiment that stored values of a quarantined identity
        unverified, or None."""

    @abc.abstractmethod
    def roll_back(
        self,
        experiment_id: str,
        from_generation: int,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
        identity: str,
        reason: str,
        *,
        reopen: bool = False,
    ) -> Rollback:
        """In one transaction: delete the experiment's generations from ``from_generation``
        on (individuals, tasks, provenance, ...; refusals and quarantines stay), set its
        current generation to ``from_generation`` with ``ga_state`` and ``best`` (both as
        they were after ``from_generation - 1``), and record the rollback.

        ``reopen``: the experiment must be completed (else ``Conflict``, nothing changed); it
        goes back to queued (its lease and finish time cleared), so that a coordinator
        computes it again, and the rollback is recorded as ``reopened``."""

    @abc.abstractmethod
    def tainted_completed(self, *, limit: int = 100) -> tuple[str, ...]:
        """Ids of completed experiments (at most ``limit``, in id order) that stored values
        of a quarantined identity unverified: the ones to reopen (`roll_back`)."""

    @abc.abstractmethod
    def rollbacks(self, experiment_id: str) -> tuple[Rollback, ...]:
        """The experiment's rollbacks, first first."""

    @abc.abstractmethod
    def rollback_epoch(self, experiment_id: str) -> int:
        """How many times the experiment was rolled back (0: never); jobs carry it."""
