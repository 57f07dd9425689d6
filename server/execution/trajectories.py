"""A generation's moving-obstacle trajectory, computed once by the coordinator and carried to
the workers through Redis, instead of computed again by every worker for every generation
(~2.5 ms each, as much as the rest of a worker's bookkeeping per job).

`TrajectoryPublisher` (the `RQExecutor`'s): for each (spec, generation seed) it submits jobs
for, the trajectory (`core.evaluation.evaluate.trajectory`, the same computation every
evaluation does) is written once under a key named by the digest of its bytes,
``umevo:trajectory:<blake2b-128 hex>``, and each job names that key. The keys of an
experiment's older generations are deleted as its newer ones are published (and every key
expires after ``ttl_s``), so Redis holds about two per experiment.

A worker (`worker.jobs.evaluate_batch`) uses the bytes under the key only if their digest is
the key's name and their shape fits the job's spec; otherwise it computes the trajectory
itself. A key names its content, so nothing can be swapped under a job without changing the
job itself, which is trusted no less than the chromosomes it carries; and the results a
worker computes from it are validated by the coordinator as any other.
"""

from __future__ import annotations

import hashlib
import logging
import re
from collections import OrderedDict
from typing import Any

import numpy as np

from core.evaluation.evaluate import trajectory
from server.execution.batch import job_spec
from server.execution.messages import EvaluationJob

__all__ = ["TRAJECTORY_PREFIX", "TrajectoryPublisher", "trajectory_digest", "trajectory_poses"]

TRAJECTORY_PREFIX = "umevo:trajectory:"
TRAJECTORY_TTL_S = 3600
MAX_EXPERIMENTS = 1000  # experiments whose keys a publisher remembers
_KEY = re.compile(r"umevo:trajectory:([0-9a-f]{32})")

log = logging.getLogger(__name__)


def trajectory_key(raw: bytes) -> str:
    return TRAJECTORY_PREFIX + hashlib.blake2b(raw, digest_size=16).hexdigest()


def trajectory_digest(key: str) -> str | None:
    """The digest a trajectory key names, None if ``key`` is not one."""
    match = _KEY.fullmatch(key) if isinstance(key, str) else None
    return None if match is None else match.group(1)


def trajectory_poses(key: str, raw: bytes, shape: tuple[int, int, int]) -> np.ndarray | None:
    """The poses in ``raw`` (little-endian float64) if they are what ``key`` names and fill
    ``shape``; None otherwise."""
    if trajectory_digest(key) is None or trajectory_key(raw) != key:
        return None
    if len(raw) != 8 * shape[0] * shape[1] * shape[2]:
        return None
    poses = np.frombuffer(raw, dtype="<f8").reshape(shape)
    return poses if np.isfinite(poses).all() else None


class TrajectoryPublisher:
    """Writes each (spec, generation seed)'s trajectory to Redis once; `key_for` names it."""

    def __init__(self, connection: Any, ttl_s: int = TRAJECTORY_TTL_S, kept: int = 2) -> None:
        self.connection = connection
        self.ttl_s = ttl_s
        self.kept = kept  # generations' keys kept per experiment
        # experiment -> generation -> key, the experiments in the order they were last used
        self._keys: OrderedDict[str, dict[int, str]] = OrderedDict()

    def key_for(self, job: EvaluationJob) -> str:
        """The key of the job's trajectory, written to Redis on its generation's first job."""
        published = self._keys.setdefault(job.experiment_id, {})
        self._keys.move_to_end(job.experiment_id)
        key = published.get(job.generation)
        if key is not None:
            return key
        poses = trajectory(job_spec(job), job.generation_seed)
        raw = np.ascontiguousarray(poses, dtype="<f8").tobytes()
        key = trajectory_key(raw)
        with self.connection.pipeline(transaction=False) as pipe:
            pipe.set(key, raw, ex=self.ttl_s)
            published[job.generation] = key
            while len(published) > self.kept:  # the oldest generations' are not needed now
                old = published.pop(min(published))
                if old not in published.values():
                    pipe.delete(old)
            pipe.execute()
        while len(self._keys) > MAX_EXPERIMENTS:  # the longest unused (finished, most likely)
            self._keys.popitem(last=False)
        return key
