"""A generation's moving-obstacle trajectory, computed once by the coordinator and carried to
the workers through Redis, instead of computed again by every worker for every generation
(~2.5 ms each, as much as the rest of a worker's bookkeeping per job).

`TrajectoryPublisher` (the `RQExecutor`'s): for each (spec, generation seed) it submits jobs
for, the trajectory (`core.evaluation.evaluate.trajectory`, the same computation every
evaluation does) is written once under a key named by the digest of its bytes,
``umevo:trajectory:<blake2b-128 hex>``, and each job names that key. The keys of an
experiment's older generations are deleted as its newer ones are published (and every key
expires after ``ttl_s``), so Redis holds about three per experiment: the generation before
(late answers), the one evaluated and the next, which `publish_ahead` writes as soon as a
generation's jobs are out, while they are evaluated: the next generation's seed is known in
advance, so its trajectory is not computed between a generation's last result and the next
one's dispatch.

Why the coordinator and not the first worker that needs it: a worker's Redis account may
only read these keys (`deploy/redis-acl.conf`); a trajectory one worker wrote and the
others used would let one worker spoil every other's results, whose verification would then
quarantine the honest ones.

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
from core.rng import generation_seed
from core.spec import ExperimentSpec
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

    def __init__(self, connection: Any, ttl_s: int = TRAJECTORY_TTL_S, kept: int = 3) -> None:
        self.connection = connection
        self.ttl_s = ttl_s
        self.kept = kept  # generations' keys kept per experiment
        # experiment -> generation -> key, the experiments in the order they were last used
        self._keys: OrderedDict[str, dict[int, str]] = OrderedDict()

    def key_for(self, job: EvaluationJob) -> str:
        """The key of the job's trajectory, written to Redis on its generation's first job
        (unless `publish_ahead` wrote it already)."""
        return self._publish(job.experiment_id, job.generation, job_spec(job), job.generation_seed)

    def publish_ahead(self, job: EvaluationJob) -> str:
        """Write the trajectory of the generation after the job's now, while its own
        generation is evaluated: the next generation's seed is known in advance (its
        trajectory depends on nothing the GA decides), so its jobs go out without one
        computed between the last result and their dispatch. The key."""
        spec = job_spec(job)
        following = job.generation + 1
        return self._publish(
            job.experiment_id, following, spec, generation_seed(spec.seed, following)
        )

    def _publish(self, experiment_id: str, generation: int, spec: ExperimentSpec, seed: int) -> str:
        published = self._keys.setdefault(experiment_id, {})
        self._keys.move_to_end(experiment_id)
        key = published.get(generation)
        if key is not None:
            return key
        poses = trajectory(spec, seed)
        raw = np.ascontiguousarray(poses, dtype="<f8").tobytes()
        key = trajectory_key(raw)
        with self.connection.pipeline(transaction=False) as pipe:
            pipe.set(key, raw, ex=self.ttl_s)
            published[generation] = key
            while len(published) > self.kept:  # the oldest generations' are not needed now
                old = published.pop(min(published))
                if old not in published.values():
                    pipe.delete(old)
            pipe.execute()
        while len(self._keys) > MAX_EXPERIMENTS:  # the longest unused (finished, most likely)
            self._keys.popitem(last=False)
        return key
