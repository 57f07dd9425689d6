"""A worker's liveness in Redis: `HeartbeatWorker`, the RQ worker `UmevoWorker` builds on,
whose heartbeat is a thread of its own and whose key outlives its last beat by a few beats.

A thread of the worker beats every ``heartbeat_s`` (the simulator's kernel releases the GIL),
busy or idle, and the worker's Redis key lives only `STALE_BEATS` beats past the last one
(RQ's own TTL is minutes): a dead worker drops out of RQ's worker list within seconds, and the
coordinator re-dispatches the batch it held at once (`server.execution.rq_workers`). A beat
that finds the key gone (the worker was stalled or cut off past its TTL) registers the worker
again whole.
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Any

from redis.exceptions import RedisError
from rq import Worker, worker_registration
from rq.utils import now, utcformat

HEARTBEAT_S = 0.5  # how often a worker beats (UMEVO_WORKER_HEARTBEAT_S)
STALE_BEATS = 3  # a worker's key expires this many beats after its last heartbeat

log = logging.getLogger("worker.worker")  # the worker's log, with its other messages


class HeartbeatWorker(Worker):
    """An RQ worker that beats from a thread every ``heartbeat_s`` seconds (a positive number,
    which `UmevoWorker` checks), between its birth and its death."""

    def __init__(self, *args: Any, heartbeat_s: float = HEARTBEAT_S, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.heartbeat_s = heartbeat_s
        self._stop_beats = threading.Event()
        self._beats: threading.Thread | None = None

    @property
    def key_ttl_ms(self) -> int:
        """How long the worker's key outlives its last heartbeat."""
        return max(1, math.ceil(STALE_BEATS * self.heartbeat_s * 1000))

    def register_birth(self) -> None:
        """RQ's own, then the key's TTL cut to a few beats, and the heartbeat thread started."""
        super().register_birth()
        self.connection.pexpire(self.key, self.key_ttl_ms)
        self._stop_beats.clear()
        self._beats = threading.Thread(
            target=self._beat_until_stopped, name=f"umevo-heartbeat-{self.name}", daemon=True
        )
        self._beats.start()

    def register_death(self) -> None:
        """The heartbeat thread stopped first (a late beat would bring the key back)."""
        self.stop_beating()
        super().register_death()

    def stop_beating(self) -> None:
        self._stop_beats.set()
        if self._beats is not None and self._beats is not threading.current_thread():
            self._beats.join(timeout=5.0)

    def _beat_until_stopped(self) -> None:
        while not self._stop_beats.wait(self.heartbeat_s):
            try:
                self.beat_now()
            except (RedisError, OSError) as exc:  # Redis gone: the work loop reconnects
                log.debug("worker %s: heartbeat failed (%s)", self.name, exc)

    def heartbeat(self, timeout: int | None = None, pipeline: Any = None) -> None:
        """RQ's heartbeat, but the key and the worker's executions live `STALE_BEATS` beats
        from now whatever TTL RQ asks for (it asks for minutes). RQ's work loop beats before
        and after each dequeue and after each job, a round trip each: those beats are left
        to the heartbeat thread, which beats every ``heartbeat_s`` busy or idle (a beat
        inside one of RQ's own pipelines costs nothing and is kept)."""
        if pipeline is not None:
            self._beat(pipeline)
        elif self._beats is None or not self._beats.is_alive():
            self.beat_now()

    def beat_now(self) -> None:
        """A heartbeat in one round trip. One that finds the key gone or without its birth
        (the worker was stalled or cut off past its TTL, e.g. SIGSTOPped) registers the
        worker again whole."""
        with self.connection.pipeline() as pipe:
            pipe.hexists(self.key, "birth")
            self._beat(pipe)
            registered = pipe.execute()[0]
        # Not "did this beat add fields": after the key expired, a beat RQ makes inside one of
        # its own pipelines recreates it with a few fields only, and no birth.
        if not registered and not self._stop_beats.is_set():
            self._register_again()

    def _beat(self, pipe: Any) -> None:
        self.last_heartbeat = now()
        pipe.hset(self.key, "last_heartbeat", utcformat(self.last_heartbeat))
        pipe.pexpire(self.key, self.key_ttl_ms)
        pipe.pexpire(self.executions_key, self.key_ttl_ms)

    def _register_again(self) -> None:
        self.log.warning("Worker %s: its key had expired; registering again", self.name)
        with self.connection.pipeline() as pipe:
            pipe.hset(self.key, mapping=self.serialize())
            pipe.hset(self.key, "state", self.get_state())
            worker_registration.register(self, pipe)
            pipe.pexpire(self.key, self.key_ttl_ms)
            pipe.execute()
