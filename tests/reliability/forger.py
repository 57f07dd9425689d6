"""A forging worker for the attack test: a real `umevo worker` whose evaluations lie.

It computes each batch's true result, then, from its second batch on, raises every value 3 %
where that stays below the experiment's best fitness (read from the open API) and lowers the
others by 20 %, every number still consistent (validation passes). From generation
`CLAIM_BEST_FROM` on it also claims a new best for the top individual of each batch. The
subtle lies are caught only by the draws (and the elite checks), which a forger that has
earned a record escapes with a real chance (trust.TrustSchedule: a share 1 / (record + 1) of
batches checked), so a run of a few generations could end with none of them caught; a claimed
best is always re-evaluated, so the forger is caught before the run ends, and whatever of its
subtle lies was stored meanwhile is rolled back. It signs with the identity
it was given; once `GET /workers` shows it quarantined it tries to carry on under another name:
unsigned results under a fresh worker name, then results signed by an identity it made up (it
cannot get a real one: only the operator issues them). Run as
``python -m tests.reliability.forger SERVER_URL EXPERIMENT_ID`` with the worker's usual
environment (UMEVO_REDIS_URL, UMEVO_QUEUE, UMEVO_WORKER_TOKEN); it logs what it did to stdout.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import httpx

import worker.jobs
from server.execution.batch import evaluate_job
from server.execution.messages import EvaluationJob
from server.execution.signing import new_token, parse_token
from server.settings import get_settings
from tests.worker.support import list_form
from worker.worker import run_worker

CLAIM_BEST_FROM = 2  # the generation from which the forger claims new bests


class Forger:
    def __init__(self, server: str, experiment_id: str, name: str) -> None:
        self.server, self.experiment_id, self.name = server, experiment_id, name
        self.batches = 0
        self.disguises = 0
        self.caught = False

    def __call__(self, request: EvaluationJob, worker_name: str) -> dict[str, Any]:
        honest = evaluate_job(request, worker_name)
        self.batches += 1
        if self.batches == 1:
            print(f"honest batch {request.job_id()}", flush=True)
            return honest
        if not self.caught and self._quarantined():
            self.caught = True
        if self.caught:
            self._disguise()
        best = httpx.get(f"{self.server}/experiments/{self.experiment_id}").json()["best_fitness"]
        measure = request.spec.get("evaluation", {}).get("fitness_measure", "sum")
        honest = list_form(honest)  # the forgery, one individual at a time
        results = []
        top = max(range(len(honest["results"])), key=lambda k: honest["results"][k]["fitness"])
        for k, r in enumerate(honest["results"]):
            factor = 1.03 if best is not None and r["fitness"] * 1.03 < best else 0.8
            copies = [c * factor for c in r["copy_fitness"]]
            if k == top and request.generation >= CLAIM_BEST_FROM:
                claim = 2.0 * (best or 0.0) + 1.0  # above anything stored so far
                copies = [claim / len(copies)] * len(copies)
            fitness = min(copies) if measure == "min" else math.fsum(copies)
            results.append(r | {"copy_fitness": copies, "fitness": fitness})
        print(f"forged batch {request.job_id()} (best {best})", flush=True)
        return honest | {"results": results, "worker": f"{worker_name}-{self.disguises}"}

    def _quarantined(self) -> bool:
        quarantined = httpx.get(f"{self.server}/workers").json()["quarantined"]
        return any(q["worker"] == self.name for q in quarantined)

    def _disguise(self) -> None:
        """A new name after each batch once caught: unsigned, or signed by a made-up identity."""
        self.disguises += 1
        worker.jobs.use_token(None if self.disguises % 2 else new_token())
        print(f"disguise {self.disguises}", flush=True)


def main(server: str, experiment_id: str, name: str) -> None:
    settings = get_settings()
    assert settings.redis_url is not None and settings.worker_token is not None
    worker.jobs.use_token(parse_token(settings.worker_token.get_secret_value()))
    worker.jobs.evaluate_job = Forger(server, experiment_id, name)  # type: ignore[assignment]
    run_worker(
        settings.redis_url,
        queues=(settings.queue,),
        name=f"{settings.queue}-forger",
        heartbeat_s=settings.worker_heartbeat_s,
    )


if __name__ == "__main__":
    main(*sys.argv[1:4])
