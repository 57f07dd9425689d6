"""`UmevoWorker`: an RQ worker that only ever runs ``worker.jobs.evaluate_batch``.

Anyone who can write to Redis can plant a job, so the worker trusts nothing in a job hash:

- it reads jobs with RQ's JSON serializer only, so a pickled payload is never unpickled;
- before running a job it checks it: its function must be in
  ``ALLOWED_FUNCTIONS``, called with one JSON object (and at most ``results_key``), with no
  callbacks (RQ would import and call them) and no webhooks. A refused job is logged and moved
  to the failed registry without running anything;
- a job hash RQ cannot even restore is logged and marked failed, and the worker carries on.

RQ's ``shutdown`` command (``rq.command.send_shutdown_command``: a message on the worker's
Redis channel, which anyone who may PUBLISH there can send) stops the worker after its
current job, like a SIGTERM, but it says so in the log and the process exits with
``SHUTDOWN_COMMAND_EXIT_STATUS`` rather than 0, so that an ``on-failure`` restart policy
brings it back.

Jobs run inside the worker process (as RQ's SimpleWorker does), not in a forked work horse:
a fork per job would reload numba's compiled kernels every time, about 300 ms a job, while
the warm worker process keeps them loaded. With no horse to watch, a thread of the worker
beats its heartbeat, busy or idle (`worker.heartbeat.HeartbeatWorker`, the class
`UmevoWorker` builds on): a dead worker drops out of RQ's worker list within seconds.

Each job takes four round trips to Redis, not RQ's twenty: the blocking pop, the job's hash,
and two transactions (`worker.lifecycle`: start, with the generation's trajectory read in it,
and finish with the result pushed). The work loop's own heartbeats, state writes and
suspension checks, a round trip each per job, are left to the heartbeat thread, made only
when they change something, or made at most once a beat.

Workers need only a Redis URL, never database credentials.
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time
from collections.abc import Sequence
from typing import Any

from redis import Redis
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import TimeoutError as RedisTimeoutError
from rq import Queue, SimpleWorker
from rq.command import PUBSUB_CHANNEL_TEMPLATE, parse_payload
from rq.exceptions import DequeueTimeout, StopRequested
from rq.job import Job, JobStatus
from rq.logutils import green
from rq.registry import FailedJobRegistry
from rq.serializers import JSONSerializer
from rq.utils import current_timestamp, now
from rq.worker import WorkerStatus

import worker.jobs
import worker.lifecycle
from server.heap import freeze_startup_heap
from worker.heartbeat import HEARTBEAT_S, HeartbeatWorker
from worker.heartbeat import STALE_BEATS as STALE_BEATS  # where the tests read it
from worker.refusal import refusal

FAILURE_TTL_S = 7 * 86_400
PUBSUB_WAKE_S = 1.0
RECONNECT_S = 1.0  # how often a worker that lost Redis tries again
#: Exit status of a worker stopped by RQ's shutdown command over Redis (a SIGTERM stop is 0):
#: EX_TEMPFAIL, "try again later", so that `restart: on-failure` policies restart it.
SHUTDOWN_COMMAND_EXIT_STATUS = 75
#: Exit status of a worker that gave up on an unreachable Redis: EX_UNAVAILABLE.
REDIS_GAVE_UP_EXIT_STATUS = 69
#: How long a worker keeps trying to reach Redis before it gives up (UMEVO_WORKER_REDIS_GIVE_UP_S).
REDIS_GIVE_UP_S = 300.0

log = logging.getLogger(__name__)


class RedisUnreachableError(Exception):
    """The worker gave up: Redis did not answer for its whole give-up time."""

    exit_status = REDIS_GAVE_UP_EXIT_STATUS


class ShutdownCommandError(Exception):
    """The worker stopped because RQ's shutdown command came over Redis, not by a signal."""

    exit_status = SHUTDOWN_COMMAND_EXIT_STATUS


class UmevoWorker(HeartbeatWorker):
    """An in-process RQ worker with the JSON serializer that refuses all but the allowlist."""

    def __init__(
        self,
        queues: str | Queue | Sequence[str] | Sequence[Queue],
        serializer: object = None,
        heartbeat_s: float = HEARTBEAT_S,
        **kwargs: Any,
    ) -> None:
        if not heartbeat_s > 0:
            raise ValueError(f"heartbeat_s={heartbeat_s!r} must be a positive number of seconds")
        if serializer not in (None, "json", "rq.serializers.JSONSerializer", JSONSerializer):
            raise ValueError(
                f"UmevoWorker reads jobs with the JSON serializer only, not {serializer!r}; "
                "drop --serializer or pass 'json'"
            )
        listed: list[str | Queue] = [queues] if isinstance(queues, str | Queue) else [*queues]
        if listed and isinstance(listed[0], Queue):
            kwargs.setdefault("connection", listed[0].connection)
        # Rebuild the queues by name so none keeps another serializer.
        names = [q.name if isinstance(q, Queue) else q for q in listed]
        super().__init__(names, serializer=JSONSerializer, heartbeat_s=heartbeat_s, **kwargs)
        self._suspension_checked = -math.inf

    def execute_job(self, job: Job, queue: Queue) -> None:
        reason = refusal(job)
        if reason is None:
            # In two round trips (`worker.lifecycle`); the job is named with this worker in the
            # first, so the coordinator can tell from then on whose death loses it.
            worker.lifecycle.run(self, job, queue)
        else:
            self._refuse(job, queue, reason)

    def subscribe(self) -> None:
        """RQ's own, but its listener thread wakes every second rather than every minute:
        on shutdown RQ closes the pubsub connection, which waits for that wake-up (a worker
        otherwise took up to 60 s to stop on SIGTERM)."""
        self.log.info("Worker %s: subscribing to channel %s", self.name, self.pubsub_channel_name)
        self.pubsub = self.connection.pubsub()
        self.pubsub.subscribe(**{self.pubsub_channel_name: self.handle_payload})
        self.pubsub_thread = self.pubsub.run_in_thread(  # type: ignore[assignment]
            sleep_time=PUBSUB_WAKE_S, daemon=True, exception_handler=self._pubsub_exception_handler
        )

    #: Set by `run_worker`: the stop request of the whole process, shared by the successive
    #: workers of its reconnect loop (RQ's signal handlers stay bound to the first of them).
    stop_event: threading.Event | None = None

    #: Set by `run_worker`: set when a shutdown command came over Redis, for the process.
    shutdown_commanded: threading.Event | None = None

    def handle_payload(self, message: dict[str, Any]) -> None:
        """RQ's own (it runs the command), but a shutdown command is first logged as what it
        is, and recorded so that the process exits with SHUTDOWN_COMMAND_EXIT_STATUS."""
        try:
            command = parse_payload(message).get("command")
        except (ValueError, KeyError, AttributeError, TypeError):
            command = None  # RQ's own handler reports what it cannot parse
        if command == "shutdown":
            if self.shutdown_commanded is not None:
                self.shutdown_commanded.set()
            self.log.warning(
                "Worker %s: received RQ's 'shutdown' command over Redis (a message published "
                "on %s, not a signal); stopping after the current job and exiting with status "
                "%d so that a restart policy (docker compose restart: on-failure or "
                "unless-stopped, systemd Restart=on-failure) starts it again. Anyone who may "
                "PUBLISH on this Redis can send it: the Redis accounts of deploy/redis-acl.conf "
                "(README, Going distributed) limit who may",
                self.name,
                PUBSUB_CHANNEL_TEMPLATE % self.name,
                SHUTDOWN_COMMAND_EXIT_STATUS,
            )
        super().handle_payload(message)

    def request_stop(self, signum: Any, frame: Any) -> None:
        """RQ's own, but it also records the stop request for the process, even for an idle
        worker (RQ records it only for a busy one, and raises StopRequested out of an idle
        one's wait), so that `run_worker` can tell a SIGTERM from a work loop that ended by
        itself, whichever worker's handler caught the signal."""
        self._stop_requested = True
        if self.stop_event is not None:
            self.stop_event.set()
        super().request_stop(signum, frame)

    def check_for_suspension(self, burst: bool) -> None:
        """RQ's (``rq suspend``), asked at most every ``heartbeat_s`` rather than before each
        job: a round trip per job for a pause the service never uses."""
        if time.monotonic() >= self._suspension_checked + self.heartbeat_s:
            super().check_for_suspension(burst)
            self._suspension_checked = time.monotonic()

    def get_heartbeat_ttl(self, job: Job, working_time: float = 0.0) -> int:
        return SimpleWorker.get_heartbeat_ttl(self, job, working_time)  # type: ignore[arg-type]

    def dequeue_job_and_maintain_ttl(
        self, timeout: int | None, max_idle_time: int | None = None
    ) -> tuple[Job, Queue] | None:
        while True:
            try:
                if timeout is None:  # burst: take a waiting job, do not wait
                    return self._dequeue_waiting()
                if worker.jobs.has_upcoming():
                    # Something to prepare for the next generation, worth doing only while
                    # no job waits: look first (a round trip), then prepare, then wait.
                    found = self._dequeue_waiting()
                    if found is not None:
                        return found
                    worker.jobs.prepare_next_generation()
                # Otherwise straight to the blocking pop, which takes a waiting job at once.
                return self._dequeue_blocking(timeout, max_idle_time)
            except Exception as exc:
                # RQ attaches the job id and queue to a fetch error; anything else is not ours.
                job_id, queue = getattr(exc, "job_id", None), getattr(exc, "queue", None)
                if not isinstance(job_id, str) or not isinstance(queue, Queue):
                    raise
                self._discard_unreadable(job_id, queue, exc)

    def _dequeue_blocking(
        self, timeout: int, max_idle_time: int | None
    ) -> tuple[Job, Queue] | None:
        """RQ's blocking dequeue (``BaseWorker.dequeue_job_and_maintain_ttl``: waits up to
        ``timeout`` at a time, retries a lost connection with backoff, gives up after
        ``max_idle_time``), without its round trips that carry nothing here: the state
        write when the worker is idle already (`worker.lifecycle.finish` left it so, in its
        transaction) and the heartbeats, which the heartbeat thread beats."""
        if self.get_state() != WorkerStatus.IDLE:
            self.set_state(WorkerStatus.IDLE)
        queue_names = ",".join(self.queue_names())
        self.procline("Listening on " + queue_names)
        connection_wait_s = 1.0
        idle_since = time.monotonic()
        while True:
            try:
                self.heartbeat()  # only if the heartbeat thread is not beating
                if self.should_run_maintenance_tasks:
                    self.run_maintenance_tasks()
                if max_idle_time is not None:
                    left = math.ceil(max_idle_time - (time.monotonic() - idle_since))
                    if left <= 0:
                        return None
                    timeout = min(timeout, left)
                found = self.queue_class.dequeue_any(
                    self._ordered_queues,
                    timeout,
                    connection=self.connection,
                    job_class=self.job_class,
                    serializer=self.serializer,
                    death_penalty_class=self.death_penalty_class,
                )
                if found is not None:
                    job, queue = found
                    self.reorder_queues(reference_queue=queue)
                    job.redis_server_version = self.get_redis_server_version()
                    # RQ's own line for a dequeued job.
                    self.log.info("Worker %s: %s: %s", self.name, green(queue.name), job.id)
                return found
            except DequeueTimeout:
                continue
            except (RedisConnectionError, RedisTimeoutError) as exc:
                self.log.error(
                    "Worker %s: could not connect to Redis instance: %s retrying in %d seconds...",
                    self.name,
                    exc,
                    connection_wait_s,
                )
                time.sleep(connection_wait_s)
                connection_wait_s = min(
                    connection_wait_s * self.exponential_backoff_factor,
                    self.max_connection_wait_time,
                )

    def _dequeue_waiting(self) -> tuple[Job, Queue] | None:
        """RQ's non-blocking dequeue (its job moved to the intermediate list and fetched),
        without the state write and the heartbeats RQ's loop adds around it; None if no job
        waits or Redis did not answer (RQ's blocking path then retries)."""
        try:
            found = self.queue_class.dequeue_any(
                self._ordered_queues,
                None,
                connection=self.connection,
                job_class=self.job_class,
                serializer=self.serializer,
                death_penalty_class=self.death_penalty_class,
            )
        except (RedisConnectionError, RedisTimeoutError):
            return None
        if found is not None:
            job, queue = found
            self.reorder_queues(reference_queue=queue)
            job.redis_server_version = self.get_redis_server_version()
        return found

    def _refuse(self, job: Job, queue: Queue, reason: str) -> None:
        self.log.error(
            "Worker %s: refused job %s from %s: %s", self.name, job.id, queue.name, reason
        )
        # Planted fields must not survive into the failure path: no retries, no webhooks.
        job.retries_left = None
        job.webhooks = []
        job.origin = queue.name
        job.failure_ttl = FAILURE_TTL_S
        job.ended_at = now()
        self.connection.lrem(queue.intermediate_queue_key, 1, job.id)
        self.handle_job_failure(
            job,
            queue,
            started_job_registry=queue.started_job_registry,
            exc_string=f"UmevoWorker refused job {job.id}: {reason}",
        )

    def _discard_unreadable(self, job_id: str, queue: Queue, exc: BaseException) -> None:
        self.log.error(
            "Worker %s: job %s from %s cannot be read (%s: %s); marking it failed",
            self.name,
            job_id,
            queue.name,
            type(exc).__name__,
            exc,
        )
        registry = FailedJobRegistry(queue.name, connection=self.connection)
        with self.connection.pipeline() as pipe:
            pipe.lrem(queue.intermediate_queue_key, 1, job_id)
            pipe.hset(Job.key_for(job_id), "status", JobStatus.FAILED.value)
            pipe.zadd(registry.key, {job_id: current_timestamp() + FAILURE_TTL_S})
            pipe.execute()


def run_worker(
    redis_url: str,
    queues: Sequence[str] = ("umevo",),
    burst: bool = False,
    name: str | None = None,
    reconnect_s: float = RECONNECT_S,
    heartbeat_s: float = HEARTBEAT_S,
    give_up_s: float = REDIS_GIVE_UP_S,
) -> bool:
    """Work on ``queues`` until stopped (or until they are empty, with ``burst``); returns
    whether any job was processed.

    Losing Redis (a restart, a cut link) does not end the worker: it reconnects every
    ``reconnect_s`` seconds and registers again (under a fresh name if its old registration
    is still alive); the coordinator re-dispatches whatever was lost with Redis. Once Redis
    has not answered for ``give_up_s`` seconds in a row (0: never), it raises
    `RedisUnreachableError` naming the URL and the fix.

    Raises `ShutdownCommandError` once stopped if the stop came as RQ's shutdown command over
    Redis rather than as a signal.
    """
    worker.jobs.warm_up()
    freeze_startup_heap()
    stop = threading.Event()
    commanded = threading.Event()
    processed = _work_until_stopped(
        redis_url, queues, burst, name, reconnect_s, stop, commanded, heartbeat_s, give_up_s
    )
    if commanded.is_set():
        message = (
            f"stopped by RQ's shutdown command over Redis; exiting with status "
            f"{SHUTDOWN_COMMAND_EXIT_STATUS} (a stop by SIGTERM exits with 0)"
        )
        log.warning(message)
        raise ShutdownCommandError(message)
    return processed


def _work_until_stopped(
    redis_url: str,
    queues: Sequence[str],
    burst: bool,
    name: str | None,
    reconnect_s: float,
    stop: threading.Event,
    commanded: threading.Event,
    heartbeat_s: float = HEARTBEAT_S,
    give_up_s: float = REDIS_GIVE_UP_S,
) -> bool:
    attempt = 0
    processed = False
    failing_since: float | None = None
    while not stop.is_set():
        connection = Redis.from_url(redis_url)
        this_name = name if attempt == 0 or name is None else f"{name}-{attempt}"
        umevo_worker: UmevoWorker | None = None
        try:
            umevo_worker = UmevoWorker(
                list(queues), name=this_name, connection=connection, heartbeat_s=heartbeat_s
            )
            umevo_worker.stop_event = stop
            umevo_worker.shutdown_commanded = commanded
            processed |= umevo_worker.work(burst=burst, logging_level="INFO")
            # RQ's work() registers the worker in Redis before its loop, and raises if it
            # cannot: having returned, it reached Redis. The give-up time counts from the
            # first try that did not.
            failing_since = None
            # RQ's loop also *returns* (rather than raising) on a Redis timeout or an
            # unexpected error, e.g. after a long network partition: only a stop request or
            # an emptied burst queue may end the worker.
            if burst:
                return processed
            if not stop.is_set():
                log.warning("the work loop ended without a stop request; reconnecting")
        except (RedisConnectionError, RedisTimeoutError) as exc:
            now = time.monotonic()
            failing_since = now if failing_since is None else failing_since
            if give_up_s > 0 and now - failing_since >= give_up_s:
                message = (
                    f"giving up: Redis at {_shown(redis_url)} has not answered for "
                    f"{now - failing_since:.0f} s (UMEVO_WORKER_REDIS_GIVE_UP_S={give_up_s:g}): "
                    f"{str(exc).rstrip('.')}. Start redis-server there or correct "
                    "UMEVO_REDIS_URL (or --redis-url), then start the worker again"
                )
                raise RedisUnreachableError(message) from None
            log.warning(
                "Redis at %s does not answer (%s); trying again in %.1f s (giving up after %g s "
                "without it, UMEVO_WORKER_REDIS_GIVE_UP_S)",
                _shown(redis_url),
                exc,
                reconnect_s,
                give_up_s,
            )
        except StopRequested:  # a SIGTERM caught outside RQ's own loop
            stop.set()
        finally:
            if umevo_worker is not None:
                umevo_worker.stop_beating()  # this worker's name is not used again
            connection.close()
        attempt += 1
        try:
            stop.wait(reconnect_s)
        except StopRequested:
            stop.set()
    return processed


def _shown(url: str) -> str:
    """``url`` with its password replaced by ``***``, for logs."""
    return re.sub(r"(//[^/@:]*:)[^/@]*@", r"\1***@", url)
