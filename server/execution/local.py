"""`LocalExecutor`: evaluation batches in a local process pool, or inline for one process.

The pool uses the forkserver start method (spawn where there is none): workers start from a
clean interpreter instead of forking a parent that may hold numba, threads or open sockets.
Its processes may run at a lower priority (``nice``) than the process that made the pool, so
that a server sharing the cores with them (``umevo serve``) answers at once when it has work;
the evaluations are the same, only scheduled behind it. A generation split into three jobs or
more has its moving-obstacle trajectory computed once, here, and carried to the process of each
of its jobs (as the RQ executor carries it through Redis), instead of computed again by each
of them: the same array bit for bit, so the same results.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import socket
import time
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

import numpy as np

from core.evaluation.evaluate import provide_trajectory, trajectory
from server.execution.batch import evaluate_job, job_spec, run_job, worker_name
from server.execution.messages import BatchFailure, EvaluationJob

log = logging.getLogger(__name__)
MAX_NICE = 19
# Carrying a generation's trajectory (~2.2 ms to compute) saves each job but one its own
# computation, and costs this process one, on the coordinator's path, and the copies: for a
# paper-size generation in 8 jobs, 117 -> 106 ms of CPU in all; in 4, 101 -> 95; in 2 it
# saved nothing (93 both ways) and made each generation 2.6 ms later.
CARRY_FROM_JOBS = 3
#: How long `LocalExecutor.terminate` waits for a pool process to end after each signal.
TERMINATE_WAIT_S = 5.0


class LocalExecutor:
    """Runs ``server.execution.batch.run_job`` in ``processes`` processes; 0 or 1 runs inline
    in ``poll``.

    A job that raises is reported as a ``BatchFailure`` dict, which ``validate_result``
    refuses with the error as its reason. ``nice`` (0-19): how much lower than the process
    that makes the pool its processes run (``os.nice``; at most 19, the lowest priority);
    the inline mode runs in the caller's thread and is not reniced.
    """

    def __init__(self, processes: int, nice: int = 0) -> None:
        if processes < 0:
            raise ValueError(f"processes={processes} is negative; use 0 or 1 to run inline")
        if not 0 <= nice <= MAX_NICE:
            raise ValueError(f"nice={nice} is outside 0..{MAX_NICE}; 0 keeps the parent's priority")
        self.processes = processes
        self.nice = nice
        self._inline: deque[EvaluationJob] = deque()
        self._futures: dict[str, tuple[EvaluationJob, Future[dict[str, Any]]]] = {}
        self._pool: ProcessPoolExecutor | None = None
        self._closed = False

    def submit(self, job: EvaluationJob) -> None:
        self._check_open()
        job_id = job.job_id()
        if self.processes <= 1:
            if all(queued.job_id() != job_id for queued in self._inline):
                self._inline.append(job)
            return
        if job_id in self._futures:
            return
        payload = job.to_json_dict()
        poses = _carried_trajectory(job)
        try:
            with _sigint_blocked():
                future = self._get_pool().submit(_run_here, payload, poses)
        except BrokenProcessPool:
            log.warning("the local process pool broke; starting a new one")
            self._discard_pool()
            with _sigint_blocked():
                future = self._get_pool().submit(_run_here, payload, poses)
        self._futures[job_id] = (job, future)

    def poll(self, timeout_s: float) -> list[object]:
        self._check_open()
        if self.processes <= 1:
            return self._run_one_inline()
        if not self._futures:
            return []
        futures = [future for _, future in self._futures.values()]
        wait(futures, timeout=max(timeout_s, 0.0), return_when=FIRST_COMPLETED)
        arrived: list[object] = []
        for job_id, (job, future) in list(self._futures.items()):
            if future.done():
                del self._futures[job_id]
                arrived.append(_outcome(job, future))
        return arrived

    def is_waiting(self, job_id: str) -> bool:
        if any(job.job_id() == job_id for job in self._inline):
            return True
        entry = self._futures.get(job_id)
        return entry is not None and not entry[1].running() and not entry[1].done()

    def parallelism(self) -> int:
        return max(1, self.processes)

    def jobs_held_by(self, worker: str) -> list[str]:
        return []  # the pool's processes are the server's own: never quarantined

    def lost(self, job_ids: Sequence[str]) -> list[str]:
        # What is not in this executor's hands now: a job of a pool that died with an earlier
        # process, or one whose result this executor already handed over.
        inline = {job.job_id() for job in self._inline}
        return [j for j in job_ids if j not in self._futures and j not in inline]

    def queue_depth(self) -> int:
        return len(self._inline) + sum(not f.done() for _, f in self._futures.values())

    def close(self) -> None:
        self._closed = True
        self._inline.clear()
        self._futures.clear()
        self._discard_pool()

    def terminate(self) -> None:
        """Close at once, ending the pool's processes mid-batch (SIGTERM, then SIGKILL for any
        still alive after ``TERMINATE_WAIT_S``) instead of waiting for their batches: what an
        interrupted run needs. Their batches are not lost: storage still holds them as
        dispatched, and whoever resumes the experiment sends them again."""
        pool = self._pool
        self._closed = True
        self._inline.clear()
        self._futures.clear()
        self._pool = None
        if pool is None:
            return
        # ProcessPoolExecutor keeps its processes in `_processes` (pid -> Process); it has no
        # public way to end them before Python 3.14's terminate_workers().
        handles = dict(getattr(pool, "_processes", None) or {})
        for process in handles.values():
            if process.is_alive():
                process.terminate()
        for process in handles.values():
            process.join(TERMINATE_WAIT_S)
            if process.is_alive():
                log.warning("pool process %s ignored SIGTERM; killing it", process.pid)
                process.kill()
                process.join(TERMINATE_WAIT_S)
        pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run_one_inline(self) -> list[object]:
        if not self._inline:
            return []
        job = self._inline.popleft()
        name = worker_name()
        started = time.perf_counter()
        try:
            return [run_job(job.to_json_dict(), name)]
        except Exception as exc:
            log.exception(
                "batch %s failed after %.1f s", job.job_id(), time.perf_counter() - started
            )
            return [BatchFailure.for_job(job, name, exc).model_dump(mode="json")]

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context(
                "forkserver" if "forkserver" in methods else "spawn"
            )
            self._pool = ProcessPoolExecutor(
                max_workers=self.processes,
                mp_context=context,
                initializer=lower_priority,
                initargs=(self.nice,),
            )
        return self._pool

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this LocalExecutor is closed; create a new one")


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread while it submits: a pool's processes (and the forkserver
    they are forked from) start here when it does, and inherit the blocked signal, so a
    terminal's Ctrl-C, which reaches every process of its foreground group, never interrupts
    them, not even while they are still importing, before `lower_priority` runs. Their parent
    stops them (`LocalExecutor.terminate`). A SIGINT that arrives meanwhile is delivered to
    this process when the block is lifted."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def lower_priority(nice: int) -> None:
    """The pool's initializer: lower this process's priority by ``nice``, and leave SIGINT to
    the process that made the pool. A terminal's Ctrl-C reaches every process of its
    foreground group; the pool's processes would each print a KeyboardInterrupt traceback and
    carry on with their batch, while their parent stops them itself
    (:meth:`LocalExecutor.terminate`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if nice > 0:
        os.nice(nice)  # the kernel stops at 19


def _carried_trajectory(job: EvaluationJob) -> np.ndarray | None:
    """The job's generation's trajectory, to carry to its process, where the generation is
    split into `CARRY_FROM_JOBS` jobs or more (computed once in this process: `trajectory`'s
    cache holds it for the next job); None otherwise, and its process computes it."""
    if job.jobs_per_generation() < CARRY_FROM_JOBS:
        return None
    try:
        return trajectory(job_spec(job), job.generation_seed)
    except ValueError:  # a spec it cannot be evaluated under: its process reports why
        return None


def _run_here(job: dict[str, Any], poses: np.ndarray | None) -> dict[str, Any]:
    """``run_job`` in a pool process, named after that process, with the generation's
    trajectory ``poses`` where they were carried."""
    request = EvaluationJob.model_validate(job)
    if poses is not None:
        provide_trajectory(job_spec(request), request.generation_seed, poses)
    return evaluate_job(request, worker_name())


def _outcome(job: EvaluationJob, future: Future[dict[str, Any]]) -> object:
    exc = future.exception()
    if exc is None:
        return future.result()
    log.error("batch %s failed: %s: %s", job.job_id(), type(exc).__name__, exc)
    return BatchFailure.for_job(
        job, f"local pool of {socket.gethostname()}:{os.getpid()}", exc
    ).model_dump(mode="json")
