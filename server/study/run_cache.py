"""Completed study runs kept as small JSON files, so a study outlives the server that ran it.

A fresh machine has a fresh server: the runs it stored (and their idempotency keys) are gone.
So, as each run of the study completes, `RunCache.save` writes what the report reads of it
(`server.study.runner.RunResult`, less the `StudyRun`, which the plan rebuilds) to
``<folder>/<run key, '/' as '__'>.json``; a later study loads every file whose idempotency key
(a digest of the run's spec) and fetch plan match its plan and submits only the rest. A file
that does not match (the spec or the fetch plan changed) is ignored and reported, never used.

Floats round-trip exactly: `json` writes a Python float as its repr, and arrays are written as
lists of Python floats. The key digests the spec, not the code: after changing the model or
the GA, delete the folder (or the files of the runs it changes).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from core.study.plan import StudyRun
from core.study.selection import Candidate
from server.study.runner import FetchPlan, RunResult, StudyError

FORMAT = 1
RUNS = "runs"  # the cache's folder inside the report folder


def file_name(key: str) -> str:
    return key.replace("/", "__") + ".json"


def _floats(array: np.ndarray | None) -> Any:
    return None if array is None else np.asarray(array, dtype=np.float64).tolist()


def _array(value: Any) -> np.ndarray:
    return np.array(value, dtype=np.float64)


def fetch_json(plan: FetchPlan) -> dict[str, Any]:
    """The fetch plan as a cache file records it; `best_so_far` only where set, so the files
    written before it existed still match their plans."""
    out = dataclasses.asdict(plan)
    if not out["best_so_far"]:
        del out["best_so_far"]
    return out


def encode(result: RunResult, plan: FetchPlan) -> dict[str, Any]:
    """What the report reads of a run, as JSON-ready values."""
    bests = result.generation_bests
    return {
        "format": FORMAT,
        "key": result.run.key,
        "idempotency_key": result.run.idempotency_key(),
        "fetch": fetch_json(plan),
        "experiment_id": result.experiment_id,
        "started_at": result.started_at,
        "finished_at": result.finished_at,
        "evaluations": result.evaluations,
        "best_fitness": result.best_fitness,
        "best_generation": result.best_generation,
        "best_index": result.best_index,
        "best_generation_seed": result.best_generation_seed,
        "best_copy_fitness": _floats(result.best_copy_fitness),
        "best_termination": list(result.best_termination),
        "history": {
            "best": _floats(result.best),
            "mean": _floats(result.mean),
            "min": _floats(result.minimum),
        },
        "best_chromosome": _floats(result.best_chromosome),
        "candidates": [[c.generation, c.index, c.training_fitness] for c in result.candidates],
        # the first candidate is the stored best: its chromosome is not written twice
        "candidate_chromosomes": None
        if result.candidate_chromosomes is None
        else _floats(result.candidate_chromosomes[1:]),
        "generation_bests": None
        if bests is None
        else [[g, _floats(chromosome)] for g, chromosome in bests.items()],
        "generation0": _floats(result.generation0),
    }


def decode(run: StudyRun, stored: dict[str, Any]) -> RunResult:
    best_chromosome = _array(stored["best_chromosome"])
    others = stored["candidate_chromosomes"]
    bests = stored["generation_bests"]
    generation0 = stored["generation0"]
    return RunResult(
        run=run,
        experiment_id=stored["experiment_id"],
        best=_array(stored["history"]["best"]),
        mean=_array(stored["history"]["mean"]),
        minimum=_array(stored["history"]["min"]),
        evaluations=int(stored["evaluations"]),
        best_fitness=float(stored["best_fitness"]),
        best_generation=int(stored["best_generation"]),
        best_index=int(stored["best_index"]),
        best_generation_seed=int(stored["best_generation_seed"]),
        best_chromosome=best_chromosome,
        best_copy_fitness=_array(stored["best_copy_fitness"]),
        best_termination=tuple(stored["best_termination"]),
        started_at=stored["started_at"],
        finished_at=stored["finished_at"],
        candidates=tuple(Candidate(int(g), int(i), float(f)) for g, i, f in stored["candidates"]),
        candidate_chromosomes=None
        if others is None
        else np.vstack([best_chromosome[None], _array(others).reshape(-1, best_chromosome.size)]),
        generation_bests=None if bests is None else {int(g): _array(c) for g, c in bests},
        generation0=None if generation0 is None else _array(generation0),
    )


class RunCache:
    """The folder of completed runs; `notice` is told, one line each, of files it ignores."""

    def __init__(self, folder: Path, notice: Callable[[str], None] = print) -> None:
        self.folder = folder
        self.notice = notice

    def path(self, run: StudyRun) -> Path:
        return self.folder / file_name(run.key)

    def load(
        self, runs: Sequence[StudyRun], plans: Callable[[StudyRun], FetchPlan]
    ) -> dict[str, RunResult]:
        """The runs whose file matches their idempotency key and fetch plan."""
        found = {}
        for run in runs:
            path = self.path(run)
            if not path.is_file():
                continue
            try:
                stored = json.loads(path.read_text())
                matches = (
                    stored["format"] == FORMAT
                    and stored["idempotency_key"] == run.idempotency_key()
                    and stored["fetch"] == fetch_json(plans(run))
                )
                result = decode(run, stored) if matches else None
            except (ValueError, KeyError, TypeError, IndexError) as exc:
                raise StudyError(
                    f"cached run {path} cannot be read ({type(exc).__name__}: {exc}); delete "
                    "it and run the study again: that run is then submitted afresh"
                ) from exc
            if result is None:
                self.notice(
                    f"ignoring cached run {path}: it was written for another spec or fetch plan "
                    f"(key {stored.get('idempotency_key')}, the plan's {run.idempotency_key()}); "
                    "the run is submitted afresh"
                )
                continue
            found[run.key] = result
        return found

    def save(self, result: RunResult, plan: FetchPlan) -> None:
        """Write one completed run (atomically: a study killed mid-write leaves no torn file)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.path(result.run)
        partial = path.with_name(path.name + ".partial")
        partial.write_text(json.dumps(encode(result, plan), separators=(",", ":")) + "\n")
        partial.replace(path)
