"""The coordinator's own cost per generation: everything but the evaluations.

    python benchmarks/coordinator_cost.py [--generations 60] [--repeats 3] [--jobs 2]
        [--database-url URL] [--json] [--verify]

A paper-size run (population 100, 5 copies, 2000 steps, one job per worker for `--jobs`
workers, two by default)
through the real coordinator and storage, with an executor that answers every job at once
with a valid synthetic result (fitness drawn from the chromosome's bytes, so the GA runs its
usual course). What is measured is therefore only what the service adds between and around
the evaluations: validating and storing results, telling and asking the GA, the generation
boundary's storage, building jobs. No Redis, no worker processes: the figure is steady on a
busy machine, where `service_overhead.py`'s end-to-end efficiency is not.

The fake workers' part (decoding the job's chromosomes, making up and encoding the result,
in the wire form workers send: `ResultArrays`) is timed and left out
(`excluded_executor_cpu_ms_per_generation`); decoding the result's JSON, as
`RQExecutor.poll` does, is the coordinator's and counts.

Figures: CPU and wall milliseconds per generation (best of `--repeats` runs), the steady
state's (`steady_cpu_ms_per_generation`: from generation 5 on, once SQLAlchemy's statement
cache and the rest are warm, as in a coordinator that has run a while), and per
generation the storage calls by name with their time, and each call's median, 90th
percentile and longest, and the SQL statements sent (`statements_per_generation`, counted
by SQLAlchemy's `before_cursor_execute`: an executemany is one; unlike the CPU figures it
does not depend on the machine's load). Uses a temporary SQLite database unless
`--database-url` is given (each repeat creates its own experiment there).

`--verify` measures what verifying results costs (`server.coordinator.verify`: re-evaluating
every would-be best so far and spot checks at the default rate): the executor then answers
with true evaluations (`server.execution.batch.run_job`, in this process, its CPU time taken
out of the coordinator's), and the same run goes through a coordinator without and with
verification. Reported: the coordinator's CPU per generation both ways, the individuals it
re-evaluated, the CPU re-evaluating them took, and both as a share of the evaluation CPU the
workers spend per generation. Each repeat evaluates every generation (0.1 to 1 s of CPU
each): try `--generations 20`.

`--identity-record N` (with `--verify`): the results come signed by a worker identity
(`umevo worker-token create`) whose record is N verified batches, as an honest established
worker's (1000: the share spot-checked is at its floor, `UMEVO_VERIFY_RATE`) or a new one's
(0: its first `UMEVO_VERIFY_PROBATION_BATCHES` batches re-evaluated whole); the verified
runs then also pay the identity's bookkeeping (signatures, provenance, its record).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import secrets
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import event, update

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.spec import ExperimentSpec  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.execution.batch import run_job  # noqa: E402
from server.execution.messages import EvaluationJob  # noqa: E402
from server.execution.result_arrays import TERMINATION_CODES, ResultArrays  # noqa: E402
from server.execution.rq_executor import decode_result  # noqa: E402
from server.execution.signing import WorkerToken, encode, new_token, sign  # noqa: E402
from server.execution.validate import DecodedJSON  # noqa: E402
from server.heap import freeze_startup_heap  # noqa: E402
from server.storage import SqlStorage, migrate, sqlite_url_for  # noqa: E402
from server.storage.models import WorkerIdentityRow  # noqa: E402

WORKERS = 2  # jobs per generation unless --jobs says otherwise
WARM_UP = 5  # generations before the steady state (at most half the run)
TERMINATIONS = ["collision", "collision_moving", "battery", "collision", "running"]
TERMINATION_CODES_OF_BENCH = [TERMINATION_CODES.index(name) for name in TERMINATIONS]


class InstantResults:
    """An executor whose every job is answered at once, as a worker would answer it: with
    made-up fitness, or (``honest``) with the true evaluation, whose CPU time it adds up in
    ``evaluation_cpu_s``."""

    def __init__(
        self, honest: bool = False, workers: int = WORKERS, token: WorkerToken | None = None
    ) -> None:
        self.outbox: list[object] = []
        self.honest = honest
        self.workers = workers
        self.evaluation_cpu_s = 0.0
        self.signing_cpu_s = 0.0
        self.executor_cpu_s = 0.0  # building the made-up results: the workers' part
        self.token = token

    def submit(self, job: EvaluationJob) -> None:
        if self.honest:
            started = time.process_time()
            result = run_job(job.to_json_dict(), "bench:1")
            evaluated = time.process_time()
            self.evaluation_cpu_s += evaluated - started
            if self.token is not None:
                result = sign(result, self.token)
            text = encode(result)  # signing and encoding: the worker's cost too
            self.signing_cpu_s += time.process_time() - evaluated
            # Decoded as the RQ executor decodes what Redis delivers (the signature is checked
            # on the bytes as they came).
            self.outbox.append(DecodedJSON(json.loads(text), json_bytes=len(text), text=text))
            return
        started = time.process_time()
        rows = job.chromosome_array()
        steps = job.spec["evaluation"]["steps"]
        draws = [
            int.from_bytes(hashlib.blake2b(row.tobytes(), digest_size=8).digest(), "big")
            for row in rows
        ]
        copy_fitness = np.array(
            [[((draw >> (8 * k)) % 251) / 100.0 for k in range(5)] for draw in draws]
        )
        n = len(rows)
        arrays = ResultArrays.encode(
            copy_fitness.sum(axis=1),
            copy_fitness,
            np.tile([0.4, 0.3, 0.2, 0.1], (n, 1)),
            np.tile([steps // (k + 2) for k in range(4)] + [-1], (n, 1)),
            np.tile(TERMINATION_CODES_OF_BENCH, (n, 1)),
        )
        message = {
            "experiment_id": job.experiment_id,
            "generation": job.generation,
            "batch": job.batch,
            "first_index": job.first_index,
            "attempt": job.attempt,
            "worker": "bench:1",
            "elapsed_s": 0.1,
            "arrays": arrays,
        }
        self.outbox.append(encode(message))  # the bytes a worker pushes onto Redis
        self.executor_cpu_s += time.process_time() - started

    def poll(self, timeout_s: float) -> list[object]:
        delivered, self.outbox = self.outbox[:1], self.outbox[1:]  # one result per poll
        # Decoded as `RQExecutor.poll` decodes what Redis delivers: the coordinator's cost.
        return [raw if isinstance(raw, DecodedJSON) else decode_result(raw) for raw in delivered]

    def queue_depth(self) -> int:
        return len(self.outbox)

    def is_waiting(self, job_id: str) -> bool:
        return False

    def parallelism(self) -> int:
        return self.workers

    def jobs_held_by(self, worker: str) -> list[str]:
        return []

    def lost(self, job_ids: Sequence[str]) -> list[str]:
        return []

    def close(self) -> None:
        pass


class TimedStorage(SqlStorage):
    """SqlStorage that times each public call while `timing` is on."""

    timing = False

    def __getattribute__(self, name: str) -> Any:
        attribute = super().__getattribute__(name)
        if name.startswith("_") or not callable(attribute) or not self.timing:
            return attribute

        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.perf_counter()
            try:
                return attribute(*args, **kwargs)
            finally:
                self.durations[name].append(time.perf_counter() - started)

        return timed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--jobs", type=int, default=WORKERS, help="jobs per generation (workers), 1 to 100"
    )
    parser.add_argument("--database-url")
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--identity-record",
        type=int,
        default=None,
        help="with --verify: results signed by a worker identity with this many verified "
        "batches (default: unsigned, under a claimed worker name)",
    )
    parser.add_argument(
        "--verify", action="store_true", help="compare true results without and with verification"
    )
    parser.add_argument(
        "--write-behind-s",
        type=float,
        default=CoordinatorConfig().write_behind_s,
        help="hold results that do not complete their generation this long, to write them with "
        "its boundary (default: the coordinator's, off)",
    )
    args = parser.parse_args()
    if args.generations < 2 or args.repeats < 1:
        parser.error("--generations must be at least 2 and --repeats at least 1")
    if not 1 <= args.jobs <= 100:
        parser.error(f"--jobs must be between 1 and 100 (the population), not {args.jobs}")
    if args.verify:
        return verification_cost(args)
    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or sqlite_url_for(Path(tmp))
        migrate.upgrade(url)
        runs = [
            measure(url, args.generations, jobs=args.jobs, write_behind_s=args.write_behind_s)
            for _ in range(args.repeats)
        ]
    best = min(runs, key=lambda run: run["cpu_ms_per_generation"])
    figures = {
        "benchmark": "coordinator_cost",
        "database": url.split(":", 1)[0],
        "generations": args.generations,
        "repeats": args.repeats,
        "jobs_per_generation": args.jobs,
        "cpu_ms_per_generation": best["cpu_ms_per_generation"],
        "wall_ms_per_generation": best["wall_ms_per_generation"],
        "cpu_ms_per_generation_all_runs": [r["cpu_ms_per_generation"] for r in runs],
        "steady_cpu_ms_per_generation": best["steady_cpu_ms_per_generation"],
        "steady_from_generation": best["steady_from_generation"],
        "steady_cpu_ms_per_generation_all_runs": [r["steady_cpu_ms_per_generation"] for r in runs],
        "excluded_executor_cpu_ms_per_generation": best["executor_cpu_ms_per_generation"],
        "statements_per_generation": best["statements_per_generation"],
        "storage_per_generation": best["storage_per_generation"],
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print_report(figures)
    return 0


def verification_cost(args: argparse.Namespace) -> int:
    """The same runs of true results through a coordinator without and with verification."""
    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or sqlite_url_for(Path(tmp))
        migrate.upgrade(url)
        plain, verified = [], []
        for _ in range(args.repeats):  # interleaved, so a busy spell hits both alike
            plain.append(
                measure(
                    url,
                    args.generations,
                    honest=True,
                    jobs=args.jobs,
                    write_behind_s=args.write_behind_s,
                )
            )
            verified.append(
                measure(
                    url,
                    args.generations,
                    honest=True,
                    verify=True,
                    jobs=args.jobs,
                    identity_record=args.identity_record,
                    write_behind_s=args.write_behind_s,
                )
            )
    without = min(plain, key=lambda run: run["cpu_ms_per_generation"])
    with_ = min(verified, key=lambda run: run["cpu_ms_per_generation"])
    evaluation = min(r["evaluation_cpu_ms_per_generation"] for r in plain + verified)
    extra = with_["cpu_ms_per_generation"] - without["cpu_ms_per_generation"]
    figures = {
        "benchmark": "coordinator_cost",
        "verify": True,
        "database": url.split(":", 1)[0],
        "generations": args.generations,
        "jobs_per_generation": args.jobs,
        "repeats": args.repeats,
        "identity_record": args.identity_record,
        "cpu_ms_per_generation": without["cpu_ms_per_generation"],
        "cpu_ms_per_generation_verified": with_["cpu_ms_per_generation"],
        "verification_cpu_ms_per_generation": extra,
        "evaluation_cpu_ms_per_generation": evaluation,
        "verification_share_of_evaluation": extra / evaluation,
        "re_evaluation_cpu_ms_per_generation": with_["re_evaluation_cpu_ms_per_generation"],
        "re_evaluation_share_of_evaluation": with_["re_evaluation_cpu_ms_per_generation"]
        / evaluation,
        "verified_individuals_per_generation": with_["verified_per_generation"],
        "cpu_ms_per_generation_all_runs": [r["cpu_ms_per_generation"] for r in plain],
        "cpu_ms_per_generation_verified_all_runs": [r["cpu_ms_per_generation"] for r in verified],
    }
    if args.json:
        print(json.dumps(figures))
        return 0
    print(
        f"verification cost: {args.generations} generations of 100 x 5 x 2000 on "
        f"{figures['database']}, {args.jobs} jobs per generation, true results (best of "
        f"{args.repeats})"
        + (
            ""
            if args.identity_record is None
            else f", signed by an identity with {args.identity_record} verified batches"
        )
    )
    print(
        f"  coordinator CPU per generation: {without['cpu_ms_per_generation']:.2f} ms without, "
        f"{with_['cpu_ms_per_generation']:.2f} ms with verification "
        f"({with_['verified_per_generation']:.2f} individuals re-evaluated per generation)"
    )
    re_evaluation = with_["re_evaluation_cpu_ms_per_generation"]
    print(
        f"  verification: {extra:.2f} ms CPU per generation more, "
        f"{100 * extra / evaluation:.2f} % of the {evaluation:.0f} ms of evaluation CPU; "
        f"of which re-evaluating {re_evaluation:.2f} ms ({100 * re_evaluation / evaluation:.2f} %)"
    )
    return 0


def measure(
    url: str,
    generations: int,
    honest: bool = False,
    verify: bool = False,
    jobs: int = WORKERS,
    identity_record: int | None = None,
    write_behind_s: float = 0.0,
) -> dict[str, Any]:
    spec = ExperimentSpec.model_validate(
        {
            "name": "coordinator-cost",
            "seed": 11,
            "ga": {"population_size": 100, "generations": generations},
            "evaluation": {"copies": 5, "steps": 2000},
        }
    )
    storage = TimedStorage.from_url(url)
    storage.durations = defaultdict(list)
    statements = [0]  # SQL statements sent while timing: load-independent, unlike the CPU

    @event.listens_for(storage.engine, "before_cursor_execute")
    def _count(*_args: Any) -> None:
        if storage.timing:
            statements[0] += 1

    experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    token = None
    if verify and identity_record is not None:
        token = new_token()
        storage.add_worker_identity(
            token.identity, f"bench-{token.identity}", token.secret, secrets.token_hex(32)
        )
        with storage.engine.begin() as connection:
            connection.execute(
                update(WorkerIdentityRow)
                .where(WorkerIdentityRow.id == token.identity)
                .values(verified_batches=identity_record)
            )
    executor = InstantResults(honest, jobs, token)
    config = CoordinatorConfig(
        poll_interval_s=0.0, verify_results=verify, write_behind_s=write_behind_s
    )
    # The steady state: from the first job of generation WARM_UP on (SQLAlchemy compiles its
    # statements, numpy and the caches warm up, during the first few generations).
    mark: list[tuple[float, float]] = []
    warm_up = min(WARM_UP, generations // 2)

    def on_event(name: str, job: EvaluationJob) -> None:
        if name == "submitted" and job.generation == warm_up and not mark:
            mark.append((time.process_time(), executor_costs(executor)))

    coordinator = Coordinator(storage, executor, config, on_event=on_event)
    freeze_startup_heap()  # as the service's processes do
    storage.timing = True
    wall, cpu = time.perf_counter(), time.process_time()
    final = coordinator.run_until_done(experiment.id, max_seconds=600)
    ended = time.process_time()
    wall, cpu = time.perf_counter() - wall, ended - cpu
    # The workers' part, done here only for convenience.
    cpu -= executor_costs(executor)
    steady_s = ended - mark[0][0] - (executor_costs(executor) - mark[0][1])
    storage.timing = False
    # Its storage upkeep (the finished run's checkpoint) ends before the database goes.
    coordinator.release_all()
    if final.status != "completed":
        raise RuntimeError(f"the run ended {final.status}: {final.error}")
    storage.close()
    verifier = coordinator._verifier
    return {
        "evaluation_cpu_ms_per_generation": 1000 * executor.evaluation_cpu_s / generations,
        "verified_per_generation": (verifier.verified if verifier else 0) / generations,
        "re_evaluation_cpu_ms_per_generation": 1000
        * (verifier.cpu_s if verifier else 0)
        / generations,
        "cpu_ms_per_generation": 1000 * cpu / generations,
        "steady_cpu_ms_per_generation": 1000 * steady_s / (generations - warm_up),
        "steady_from_generation": warm_up,
        "executor_cpu_ms_per_generation": 1000 * executor.executor_cpu_s / generations,
        "wall_ms_per_generation": 1000 * wall / generations,
        "statements_per_generation": statements[0] / generations,
        "storage_per_generation": {
            name: {
                "calls": len(durations) / generations,
                "ms": 1000 * sum(durations) / generations,
                "p50_ms": 1000 * float(np.percentile(durations, 50)),
                "p90_ms": 1000 * float(np.percentile(durations, 90)),
                "max_ms": 1000 * max(durations),
            }
            for name, durations in sorted(storage.durations.items(), key=lambda kv: -sum(kv[1]))
        },
    }


def executor_costs(executor: InstantResults) -> float:
    """CPU seconds the executor spent on the workers' part (made-up or true evaluations,
    signing, encoding): not the coordinator's."""
    return executor.evaluation_cpu_s + executor.signing_cpu_s + executor.executor_cpu_s


def print_report(figures: dict[str, Any]) -> None:
    runs = ", ".join(f"{v:.2f}" for v in figures["cpu_ms_per_generation_all_runs"])
    print(
        f"coordinator cost: {figures['generations']} generations of 100 x 5 x 2000 on "
        f"{figures['database']}, {figures['jobs_per_generation']} jobs per generation, "
        "evaluations answered at once"
    )
    print(
        f"  {figures['cpu_ms_per_generation']:.2f} ms CPU and "
        f"{figures['wall_ms_per_generation']:.2f} ms wall per generation "
        f"(best of {figures['repeats']}: {runs} ms CPU)"
    )
    print(
        f"  steady state (from generation {figures['steady_from_generation']}): "
        f"{figures['steady_cpu_ms_per_generation']:.2f} ms CPU per generation; the made-up "
        f"workers' {figures['excluded_executor_cpu_ms_per_generation']:.2f} ms left out"
    )
    print(f"  {figures['statements_per_generation']:.2f} SQL statements per generation")
    print("  storage per generation, and each call's p50 / p90 / max:")
    for name, row in figures["storage_per_generation"].items():
        print(
            f"    {name:30s} {row['calls']:5.2f} calls {row['ms']:6.2f} ms   "
            f"{row['p50_ms']:5.2f} / {row['p90_ms']:5.2f} / {row['max_ms']:5.2f} ms"
        )


if __name__ == "__main__":
    sys.exit(main())
