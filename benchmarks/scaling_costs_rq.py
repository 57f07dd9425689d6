"""`scaling_costs.py rq`: the RQ, Redis and worker micro-figures the scaling model runs on,
measured on a throwaway queue."""

from __future__ import annotations

import statistics
import time
import uuid
from typing import Any


def rq_costs(redis_url: str, jobs: int = 200) -> dict[str, Any]:
    """PING round trip; coordinator wall and Redis CPU per `RQExecutor.submit`; a worker's
    cost per job beyond evaluating; decoding a job; a generation's trajectory."""
    import numpy as np

    from benchmarks.service_cpu import redis_cpu_s
    from core.evaluation.evaluate import prepare
    from core.evaluation.organiser import genome_layout
    from core.spec import ExperimentSpec
    from server.execution.messages import EvaluationJob
    from server.execution.rq_executor import RQExecutor
    from worker.jobs import warm_up
    from worker.worker import UmevoWorker

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 5, "steps": 2000}})
    n_genes = genome_layout(spec.organiser).n_genes
    rng = np.random.default_rng(1)
    queue = f"umevo-scaling-{uuid.uuid4().hex[:8]}"
    figures: dict[str, Any] = {"benchmark": "scaling_redis"}
    with RQExecutor(redis_url, queue=queue, results_key=f"umevo:results:{queue}") as executor:
        redis = executor.connection
        pings = []
        for _ in range(2000):
            t0 = time.perf_counter()
            redis.ping()
            pings.append(time.perf_counter() - t0)
        figures["ping_rtt_ms"] = 1000 * statistics.median(pings)
        for size in (50, 1):
            built = [
                EvaluationJob.build(
                    experiment_id=f"scaling-{queue}",
                    generation=1,
                    batch=b,
                    first_index=b * size,
                    attempt=1,
                    spec=spec,
                    generation_seed=7,
                    chromosomes=rng.uniform(-1, 1, (size, n_genes)),
                )
                for b in range(jobs)
            ]
            cpu0 = redis_cpu_s(redis)
            wall: list[float] = []
            for job in built:
                t0 = time.perf_counter()
                executor.submit(job)
                wall.append(time.perf_counter() - t0)
            redis_cpu = redis_cpu_s(redis) - cpu0
            figures[f"submit_{size}"] = {
                "chromosomes": size,
                "coordinator_wall_ms_p50": 1000 * statistics.median(wall),
                "redis_cpu_ms_per_job": 1000 * redis_cpu / jobs,
            }
            if size == 50:
                t0 = time.process_time()
                for job in built[:50]:
                    EvaluationJob.model_validate(job.to_json_dict())
                figures["decode_cpu_ms/50"] = 1000 * (time.process_time() - t0) / 50
            executor.queue.empty()
        # A real worker's cost per job beyond its evaluation: tiny jobs, timed in burst.
        tiny = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 2}})
        for b in range(jobs):
            executor.submit(
                EvaluationJob.build(
                    experiment_id=f"scaling-{queue}",
                    generation=2,
                    batch=b,
                    first_index=b,
                    attempt=1,
                    spec=tiny,
                    generation_seed=7,
                    chromosomes=rng.uniform(-1, 1, (1, n_genes)),
                )
            )
        warm_up()
        worker = UmevoWorker([queue], connection=redis, name=f"{queue}-worker")
        cpu0, wall0, redis0 = time.process_time(), time.perf_counter(), redis_cpu_s(redis)
        worker.work(burst=True, logging_level="WARNING")
        figures["worker_per_job"] = {
            "cpu_ms": 1000 * (time.process_time() - cpu0) / jobs,
            "wall_ms": 1000 * (time.perf_counter() - wall0) / jobs,
            "redis_cpu_ms": 1000 * (redis_cpu_s(redis) - redis0) / jobs,
        }
        paper = ExperimentSpec.model_validate({"evaluation": {"copies": 5, "steps": 2000}})
        t0 = time.process_time()
        for seed in range(100, 120):
            prepare(paper, seed)
        figures["trajectory_cpu_ms"] = 1000 * (time.process_time() - t0) / 20
        for key in redis.scan_iter("rq:*"):  # only this queue's: their names carry it
            if queue in key.decode():
                redis.delete(key)
        redis.delete(f"umevo:results:{queue}")
        redis.srem("rq:queues", executor.queue.key)
        redis.srem("rq:workers", f"rq:worker:{queue}-worker")
    return figures
