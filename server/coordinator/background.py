"""Run a coordinator loop in a thread (embedded in `umevo serve`) or in the foreground
(`umevo coordinator`)."""

from __future__ import annotations

import logging
import threading
from datetime import UTC, datetime

from server.coordinator.backoff import Backoff
from server.coordinator.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.identity import Identity, claim_identity
from server.coordinator.redis_host import local
from server.execution import make_executor
from server.settings import Settings
from server.storage import ExperimentStatus, SchemaNotReady, Storage

log = logging.getLogger("umevo.coordinator")
IDLE_WAIT_S = 0.25


def worker_auth(setting: str, redis_url: str | None) -> str:
    """The coordinator's `trust.Identities` mode for ``UMEVO_WORKER_AUTH`` (docs/RELIABILITY.md,
    threat model): "required" (every RQ result signed by an issued identity) for "required",
    and for "auto" whenever Redis may be reached from other machines; "auto" (claimed names
    until an identity is issued) for "names", and for "auto" with a Redis on this host."""
    if setting == "names" or (setting == "auto" and redis_url is not None and local(redis_url)):
        return "auto"
    return "required"


def config_from(settings: Settings) -> CoordinatorConfig:
    return CoordinatorConfig(
        batch_size=settings.batch_size,
        max_experiments=settings.coordinator_max_experiments,
        task_timeout_s=settings.task_timeout_s,
        lease_ttl_s=settings.lease_ttl_s,
        poll_interval_s=settings.poll_interval_s,
        write_behind_s=settings.write_behind_s,
        # Results from RQ workers are re-evaluated where they could mislead; the local
        # process pool is the server's own.
        verify_results=settings.redis_url is not None,
        verify_rate=settings.verify_rate,
        verify_probation=settings.verify_probation_batches,
        worker_auth=worker_auth(settings.worker_auth, settings.redis_url),
    )


def deployment_coordinator(storage: Storage, settings: Settings) -> tuple[Coordinator, Identity]:
    """The executor's coordinator of this deployment (its data directory on this host): it
    takes over at once the leases of the deployment's earlier processes that have ended
    (`identity`). Release the identity when the coordinator has stopped."""
    identity = claim_identity(settings.data_dir)
    executor = make_executor(
        settings.redis_url,
        settings.workers,
        queue=settings.queue,
        nice=settings.evaluation_nice,
    )
    coordinator = Coordinator(
        storage,
        executor,
        config_from(settings),
        owner=identity.owner,
        predecessors=identity.predecessors,
    )
    return coordinator, identity


def run_loop(coordinator: Coordinator, stop: threading.Event, redis_url: str | None = None) -> None:
    """Step until stop is set; a failing step is logged and retried, never fatal, after an
    exponential back-off with one line per wait (`backoff.Backoff`: an unreachable Redis at
    ``redis_url`` is named with its fix, never a traceback). A schema gone missing (the
    operator's fix, not a bug) is logged once, as one line naming it."""
    told: str | None = None
    backoff = Backoff(redis_url)
    while not stop.is_set():
        wait_s = IDLE_WAIT_S
        try:
            busy = coordinator.step()
            told = None
            backoff.succeeded()
        except SchemaNotReady as exc:
            if str(exc) != told:
                log.error("coordinator waiting: %s", exc)
                told = str(exc)
            busy = False
        except Exception as exc:  # the loop must survive a blip; the step is idempotent
            wait_s = backoff.failed(exc)
            busy = False
        if not busy:
            stop.wait(wait_s)
    coordinator.release_all()


def announce_left_running(storage: Storage, predecessors: tuple[str, ...]) -> None:
    """One log line for each experiment left running by a process of this deployment that
    has ended (a `umevo run` killed outright, an earlier `umevo serve`), or whose lease has
    expired: this coordinator resumes it."""
    ended = set(predecessors)
    now = datetime.now(UTC)
    for record in storage.list_experiments(status=ExperimentStatus.RUNNING, limit=200).items:
        holder, expires = record.lease_owner, record.lease_expires_at
        if holder is not None and holder not in ended and expires is not None and expires > now:
            continue  # a live coordinator works on it
        why = (
            "no process holds it"
            if holder is None
            else f"its last coordinator {holder} has ended"
            if holder in ended
            else f"the lease of its last coordinator {holder} has expired"
        )
        log.warning(
            "experiment %s (%r) was left running at generation %d (%s): this coordinator "
            "resumes it; pause it (dashboard, POST /experiments/%s/pause) to stop it",
            record.id,
            record.name,
            record.current_generation,
            why,
            record.id,
        )


class BackgroundCoordinator:
    """A coordinator thread with its own executor; `stop()` ends both."""

    def __init__(self, storage: Storage, settings: Settings) -> None:
        self.coordinator, self._identity = deployment_coordinator(storage, settings)
        self.executor = self.coordinator.executor
        self._stop = threading.Event()
        announce_left_running(storage, self._identity.predecessors)
        self._thread = threading.Thread(
            target=run_loop,
            args=(self.coordinator, self._stop, settings.redis_url),
            name="umevo-coordinator",
            daemon=True,
        )
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)
        self.executor.close()
        if not self._thread.is_alive():  # its leases are released: a successor may start
            self._identity.release()
