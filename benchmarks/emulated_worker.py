"""An `umevo worker` whose simulator call is emulated, for `emulated_scale.py`.

    python benchmarks/emulated_worker.py REFERENCE.npz --robot-steps-per-s R --log FILE \
        -- [umevo worker arguments]

Everything the real worker does runs unchanged (RQ's job, `worker.lifecycle`'s two
transactions, decoding, the trajectory, encoding and pushing the result, signing), except the
one call of the simulator, `server.execution.batch.evaluate`: here it looks each chromosome up
in a reference run of the same specs (computed beforehand by `reference_run`, with the real
`evaluate`: by determinism the same chromosome under the same generation seed has the same
result), sleeps as long as the real evaluation of those individuals would take (their
executed robot-steps / ``R``, the measured throughput of one core) and returns the reference
results, which the coordinator's verification (re-evaluation with the real simulator)
accepts. Each sleep is logged to ``FILE`` as one JSON line ``[experiment seed, generation
seed, start, end, robot-steps]`` (wall clock), the useful evaluation time the benchmark sets
against the wall.

Only this launcher patches the worker, in its own process: nothing in `core/`, `server/` or
`worker/` knows of it, so no production process can run it by accident.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.evaluation.evaluate import EvaluationResult  # noqa: E402
from core.spec import ExperimentSpec  # noqa: E402

FIELDS = ("fitness", "copy_fitness", "termination", "termination_step", "behaviour_share")


def chromosome_key(generation_seed: int, chromosome: np.ndarray) -> str:
    """What identifies one evaluation: the generation's seed and the chromosome's bytes."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(int(generation_seed).to_bytes(8, "little", signed=False))
    digest.update(np.ascontiguousarray(chromosome, dtype=np.float64).tobytes())
    return digest.hexdigest()


def robot_steps(spec: ExperimentSpec, termination_step: np.ndarray) -> np.ndarray:
    """Robot-steps each row's copies executed: a copy stopped at step s ran s, a survivor
    (-1) all of them (`benchmarks.service_cpu.executed_robot_steps`, vectorised)."""
    steps = spec.evaluation.steps
    return np.where(termination_step < 0, steps, termination_step).sum(axis=1)


class Recorder:
    """Wraps the real `evaluate`: every row it computes, kept under `chromosome_key`."""

    def __init__(self, evaluate: Callable[..., EvaluationResult]) -> None:
        self.evaluate = evaluate
        self.rows: dict[str, tuple[Any, ...]] = {}
        self.behaviours: tuple[str, ...] = ()

    def __call__(
        self, spec: ExperimentSpec, chromosomes: np.ndarray, generation_seed: int
    ) -> EvaluationResult:
        result = self.evaluate(spec, chromosomes, generation_seed)
        self.behaviours = result.behaviours
        for b, chromosome in enumerate(chromosomes):
            key = chromosome_key(generation_seed, chromosome)
            self.rows[key] = tuple(getattr(result, f)[b] for f in FIELDS)
        return result

    def save(self, path: Path, **extra: np.ndarray) -> None:
        keys = list(self.rows)
        arrays = {f: np.array([self.rows[k][i] for k in keys]) for i, f in enumerate(FIELDS)}
        everything: dict[str, Any] = {
            "keys": np.array(keys),
            "behaviours": np.array(self.behaviours),
        }
        np.savez(path, **(everything | arrays | extra))  # type: ignore[arg-type]


class Reference:
    """The reference results, looked up by `chromosome_key`."""

    def __init__(self, path: Path) -> None:
        with np.load(path) as data:
            self.index = {str(k): i for i, k in enumerate(data["keys"])}
            self.arrays = {f: data[f] for f in FIELDS}
            self.behaviours = tuple(str(b) for b in data["behaviours"])

    def rows(self, generation_seed: int, chromosomes: np.ndarray) -> np.ndarray:
        try:
            return np.array([self.index[chromosome_key(generation_seed, c)] for c in chromosomes])
        except KeyError:
            raise LookupError(
                "a chromosome the reference run did not evaluate: the run diverged from it "
                "(another spec, or the reference is stale); delete the reference file"
            ) from None


class Emulated:
    """The replacement of `evaluate`: the reference's results after the real one's time."""

    def __init__(self, reference: Reference, robot_steps_per_s: float, log: Path) -> None:
        self.reference = reference
        self.rate = robot_steps_per_s
        self.log = log.open("a", buffering=1)

    def __call__(
        self, spec: ExperimentSpec, chromosomes: np.ndarray, generation_seed: int
    ) -> EvaluationResult:
        rows = self.reference.rows(generation_seed, chromosomes)
        got = {f: a[rows] for f, a in self.reference.arrays.items()}
        work = int(robot_steps(spec, got["termination_step"]).sum())
        start = time.time()
        time.sleep(work / self.rate)
        end = time.time()
        self.log.write(json.dumps([spec.seed, int(generation_seed), start, end, work]) + "\n")
        return EvaluationResult(behaviours=self.reference.behaviours, **got)


def intervals(log_dir: Path) -> Iterator[list[Any]]:
    """Every logged sleep of the workers whose logs are in ``log_dir``."""
    for path in sorted(log_dir.glob("*.jsonl")):
        for line in path.read_text().splitlines():
            if line.strip():
                yield json.loads(line)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reference", type=Path)
    parser.add_argument("--robot-steps-per-s", type=float, required=True)
    parser.add_argument("--log", type=Path, required=True)
    parser.add_argument("worker_args", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    import server.execution.batch
    import worker.jobs
    from server.cli.main import main as umevo

    server.execution.batch.evaluate = Emulated(
        Reference(args.reference), args.robot_steps_per_s, args.log
    )
    worker.jobs.warm_up = lambda: None  # no simulator kernels to load (the trajectory's load)
    rest = [a for a in args.worker_args if a != "--"]
    return umevo(["worker", *rest])


if __name__ == "__main__":
    sys.exit(main())
