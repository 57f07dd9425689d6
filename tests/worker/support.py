"""Shared helpers for the worker and execution tests: tiny specs and jobs, a Redis sandbox
(unique queue, results key and ids per test, deleted afterwards) and a worker subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from redis import Redis

from core.evaluation.evaluate import EvaluationResult
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from server.execution.messages import RESULTS_KEY, BatchResult, EvaluationJob
from tests.services import REDIS_URL, redis_connection

REPO_ROOT = Path(__file__).resolve().parents[2]
GENERATION_SEED = 7


def tiny_spec(**evaluation: Any) -> ExperimentSpec:
    """Two copies, 100 steps: a few milliseconds per chromosome, some with nonzero fitness."""
    return ExperimentSpec.model_validate({"evaluation": {"copies": 2, "steps": 100, **evaluation}})


def chromosomes(spec: ExperimentSpec, n: int, seed: int = 1) -> np.ndarray:
    n_genes = genome_layout(spec.organiser).n_genes
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, n_genes))


def make_job(
    spec: ExperimentSpec,
    rows: np.ndarray,
    *,
    experiment_id: str = "exp-test",
    generation: int = 0,
    batch: int = 0,
    first_index: int = 0,
    attempt: int = 1,
) -> EvaluationJob:
    return EvaluationJob.build(
        experiment_id=experiment_id,
        generation=generation,
        batch=batch,
        first_index=first_index,
        attempt=attempt,
        spec=spec,
        generation_seed=GENERATION_SEED,
        chromosomes=rows,
    )


def list_form(message: dict[str, Any]) -> dict[str, Any]:
    """A result message (as `run_job` makes it, its individuals as arrays) in the list form
    of earlier workers, one JSON object per individual, which the coordinator still takes."""
    parsed = BatchResult.model_validate(message, strict=True)
    out = {k: v for k, v in message.items() if k != "arrays"}
    out["results"] = [parsed.individual(k).model_dump(mode="json") for k in range(parsed.rows)]
    return out


def assert_bit_identical(batches: list[BatchResult], direct: EvaluationResult) -> None:
    """The batches, in order of first_index, hold exactly what one direct evaluate returned."""
    ordered = sorted(batches, key=lambda b: b.first_index)
    individuals = [b.individual(k) for b in ordered for k in range(b.rows)]
    assert [r.index for r in individuals] == list(range(len(direct.fitness)))

    def same_bits(got: list[Any], want: np.ndarray) -> None:
        np.testing.assert_array_equal(
            np.asarray(got, dtype=np.float64).view(np.uint64), want.view(np.uint64)
        )

    same_bits([r.fitness for r in individuals], direct.fitness)
    same_bits([r.copy_fitness for r in individuals], direct.copy_fitness)
    same_bits([r.behaviour_share for r in individuals], direct.behaviour_share)
    assert [r.termination for r in individuals] == direct.termination_names()
    assert [r.termination_step for r in individuals] == direct.termination_step.tolist()


@dataclass(frozen=True)
class RedisSandbox:
    """Names no other test uses; every key containing ``token`` is deleted afterwards."""

    url: str
    connection: Redis
    token: str

    @property
    def queue(self) -> str:
        return f"umevo-test-{self.token}"

    @property
    def results_key(self) -> str:
        return f"{RESULTS_KEY}:test-{self.token}"

    @property
    def experiment_id(self) -> str:
        return f"exp-{self.token}"

    def worker_name(self, role: str = "worker") -> str:
        return f"{role}-{self.token}"

    def cleanup(self) -> None:
        for key in self.connection.scan_iter(match=f"*{self.token}*", count=1000):
            self.connection.delete(key)
        self.connection.srem("rq:queues", f"rq:queue:{self.queue}")
        for member in self.connection.smembers("rq:workers"):
            if self.token.encode() in member:
                self.connection.srem("rq:workers", member)


def open_sandbox() -> Iterator[RedisSandbox]:
    """Yield a sandbox on ``UMEVO_TEST_REDIS_URL``; skip without Redis (fail under CI=true)."""
    connection = redis_connection()
    sandbox = RedisSandbox(REDIS_URL, connection, uuid.uuid4().hex[:12])
    try:
        yield sandbox
    finally:
        sandbox.cleanup()
        connection.close()


@pytest.fixture
def redis_sandbox() -> Iterator[RedisSandbox]:
    yield from open_sandbox()


@pytest.fixture(scope="module")
def module_redis_sandbox() -> Iterator[RedisSandbox]:
    yield from open_sandbox()


WORKER_CODE = (
    "import sys\n"
    "from worker.worker import run_worker\n"
    "run_worker(sys.argv[1], queues=(sys.argv[2],), burst=True, name=sys.argv[3])\n"
)


def run_worker_process(
    sandbox: RedisSandbox,
    code: str = WORKER_CODE,
    role: str = "worker",
    env: dict[str, str] | None = None,
    timeout_s: float = 120.0,
) -> subprocess.CompletedProcess[str]:
    """Run a worker in burst mode in a fresh interpreter until the sandbox queue is empty.

    The worker runs in its own session so that on a timeout its work horses die with it.
    """
    args = [sys.executable, "-c", code, sandbox.url, sandbox.queue, sandbox.worker_name(role)]
    with subprocess.Popen(
        args,
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT), **(env or {})},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    ) as process:
        try:
            stdout, stderr = process.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            stdout, stderr = process.communicate()
            pytest.fail(
                f"the worker did not finish within {timeout_s} s; its log:\n{stderr[-4000:]}"
            )
    return subprocess.CompletedProcess(args, process.returncode, stdout, stderr)
