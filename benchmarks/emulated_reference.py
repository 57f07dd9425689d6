"""The reference run `emulated_scale.py` answers from: the study's experiments run once in this
process with the real simulator (the real coordinator and an inline `LocalExecutor`), every
evaluated row kept by chromosome and generation seed (`emulated_worker.Recorder`), and each
generation's individuals' evaluation times (robot-steps / the measured throughput), the
workload the emulated workers sleep and the model replays.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.emulated_worker import Recorder, robot_steps
from core.spec import ExperimentSpec


def study_specs(experiments: int, generations: int) -> list[ExperimentSpec]:
    """E paper-size experiments (population 100, 5 copies of 2000 steps) of G generations,
    seeds 1000 + k."""
    return [
        ExperimentSpec.model_validate(
            {
                "name": f"emulated-{k}",
                "seed": 1000 + k,
                "ga": {"population_size": 100, "generations": generations},
                "evaluation": {"copies": 5, "steps": 2000},
            }
        )
        for k in range(experiments)
    ]


def reference_path(specs: list[ExperimentSpec], folder: Path) -> Path:
    text = json.dumps([s.model_dump(mode="json") for s in specs], sort_keys=True)
    return folder / f"umevo-emulated-{hashlib.sha256(text.encode()).hexdigest()[:16]}.npz"


def reference_run(specs: list[ExperimentSpec], path: Path, robot_steps_per_s: float) -> None:
    """Run every spec to its end in this process with the real simulator, recording rows,
    and each generation's robot-steps per individual in population order."""
    import server.execution.batch
    from server.coordinator import Coordinator, CoordinatorConfig
    from server.execution.local import LocalExecutor
    from server.storage import SqlStorage, migrate, sqlite_url_for

    real = server.execution.batch.evaluate
    recorder = Recorder(real)
    server.execution.batch.evaluate = recorder
    work = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            url = sqlite_url_for(Path(tmp))
            migrate.upgrade(url)
            storage = SqlStorage.from_url(url)
            coordinator = Coordinator(storage, LocalExecutor(0), CoordinatorConfig())
            for spec in specs:
                record = storage.create_experiment(
                    spec.model_dump(mode="json"), spec.seed, spec.name
                )
                final = coordinator.run_until_done(record.id)
                if final.status != "completed":
                    raise RuntimeError(f"the reference run of {spec.name} ended {final.status}")
                work.append(
                    [
                        _steps(spec, recorder, storage, record.id, g)
                        for g in range(spec.ga.generations)
                    ]
                )
            coordinator.release_all()
            storage.close()
    finally:
        server.execution.batch.evaluate = real
    recorder.save(path, work=np.array(work, dtype=np.int64))


def _steps(
    spec: ExperimentSpec, recorder: Recorder, storage: object, experiment_id: str, g: int
) -> list[int]:
    from benchmarks.emulated_worker import FIELDS, chromosome_key
    from core.rng import generation_seed

    seed = generation_seed(spec.seed, g)
    chromosomes = storage.get_chromosomes(experiment_id, g)  # type: ignore[attr-defined]
    at = FIELDS.index("termination_step")
    rows = np.array([recorder.rows[chromosome_key(seed, c)][at] for c in chromosomes])
    return robot_steps(spec, rows).tolist()


def workload(path: Path, robot_steps_per_s: float) -> dict[tuple[int, int], np.ndarray]:
    """(experiment k, generation g) -> its individuals' evaluation times (s), in population
    order: what the emulated workers sleep, and what the model replays."""
    with np.load(path) as data:
        work = data["work"]
    return {
        (k, g): work[k, g] / robot_steps_per_s
        for k in range(work.shape[0])
        for g in range(work.shape[1])
    }
