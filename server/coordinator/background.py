"""Run a coordinator loop in a thread (embedded in `umevo serve`) or in the foreground
(`umevo coordinator`)."""

from __future__ import annotations

import logging
import threading

from server.coordinator.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.identity import Identity, claim_identity
from server.execution import make_executor
from server.settings import Settings
from server.storage import SchemaNotReady, Storage

log = logging.getLogger(__name__)
IDLE_WAIT_S = 0.25


def config_from(settings: Settings) -> CoordinatorConfig:
    return CoordinatorConfig(
        batch_size=settings.batch_size,
        max_experiments=settings.coordinator_max_experiments,
        task_timeout_s=settings.task_timeout_s,
        lease_ttl_s=settings.lease_ttl_s,
        poll_interval_s=settings.poll_interval_s,
        # Results from RQ workers are re-evaluated where they could mislead; the local
        # process pool is the server's own.
        verify_results=settings.redis_url is not None,
        verify_rate=settings.verify_rate,
        verify_probation=settings.verify_probation_batches,
        worker_auth=settings.worker_auth,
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


def run_loop(coordinator: Coordinator, stop: threading.Event) -> None:
    """Step until stop is set; a failing step is logged and retried, never fatal. A schema
    gone missing (the operator's fix, not a bug) is logged once, as one line naming it."""
    told: str | None = None
    while not stop.is_set():
        try:
            busy = coordinator.step()
            told = None
        except SchemaNotReady as exc:
            if str(exc) != told:
                log.error("coordinator waiting: %s", exc)
                told = str(exc)
            busy = False
        except Exception:  # the loop must survive a database blip; the step is idempotent
            log.exception("coordinator step failed; retrying")
            busy = False
        if not busy:
            stop.wait(IDLE_WAIT_S)
    coordinator.release_all()


class BackgroundCoordinator:
    """A coordinator thread with its own executor; `stop()` ends both."""

    def __init__(self, storage: Storage, settings: Settings) -> None:
        self.coordinator, self._identity = deployment_coordinator(storage, settings)
        self.executor = self.coordinator.executor
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=run_loop,
            args=(self.coordinator, self._stop),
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
