"""The executors `study_throughput.py` runs its workload on, besides `EvaluationClock` (RQ):
the embedded process pool warmed before the clock starts and adding up the evaluation CPU its
results report."""

from __future__ import annotations

from typing import Any

from core.spec import ExperimentSpec
from server.execution.local import LocalExecutor


class WarmLocal(LocalExecutor):
    """The embedded executor, its processes started and their kernels loaded before the
    clock starts (a serving process keeps its pool across experiments); it adds up the
    evaluation CPU its results report."""

    def __init__(self, processes: int) -> None:
        super().__init__(processes)
        self.evaluation_cpu_s: dict[tuple[str, int], float] = {}
        from server.execution.batch import run_job

        pool = self._get_pool()
        warm = warm_job()
        for future in [pool.submit(run_job, warm, "warm") for _ in range(4 * processes)]:
            future.result()

    def process_ids(self) -> list[int]:
        return list(self._get_pool()._processes)  # type: ignore[attr-defined]

    def poll(self, timeout_s: float) -> list[object]:
        raw = super().poll(timeout_s)
        for item in raw:
            if isinstance(item, dict) and "evaluation_cpu_s" in item:
                key = (str(item["experiment_id"]), int(item["generation"]))
                self.evaluation_cpu_s[key] = self.evaluation_cpu_s.get(key, 0.0) + float(
                    item["evaluation_cpu_s"]
                )
        return raw


def warm_job() -> dict[str, Any]:
    import numpy as np

    from core.evaluation.organiser import genome_layout
    from server.execution.messages import EvaluationJob

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 50}})
    genes = genome_layout(spec.organiser).n_genes
    return EvaluationJob.build(
        experiment_id="warm",
        generation=0,
        batch=0,
        first_index=0,
        attempt=1,
        spec=spec,
        generation_seed=0,
        chromosomes=np.zeros((1, genes)),
    ).to_json_dict()
