"""Per-generation fitness quantiles: computed from the stored fitness on every read, or stored
once when the generation completes?

    python benchmarks/generation_quantiles.py [--generations 500] [--population 100]
        [--repeats 5] [--database-url URL] [--json]

Builds one experiment of the default spec's size (500 generations of 100 individuals of 282
genes) through the storage API, then times

- ``read_stored``: ``generation_history`` (what ``GET .../generations`` reads), quantiles
  included, as they are stored at completion;
- ``read_computed``: what computing them on read costs instead: one query of every
  individual's (generation, fitness) in key order plus ``numpy.quantile`` per generation;
- ``boundary_quantiles``: the work storing them adds to the coordinator's generation
  boundary (``GenerationStats.from_fitness`` with and without the quantiles);
- ``complete_generation``: that storage call's median, for scale.

Best of ``--repeats`` (the first computed read, nearer a cold cache, is reported too). Uses a
temporary SQLite database unless ``--database-url`` is given.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sqlalchemy import select  # noqa: E402

from core.evaluation.organiser import genome_layout  # noqa: E402
from core.spec import ExperimentSpec  # noqa: E402
from server.storage import (  # noqa: E402
    QUANTILE_LEVELS,
    BestSoFar,
    EvaluationRecord,
    GenerationStats,
    SqlStorage,
    migrate,
    sqlite_url_for,
)
from server.storage.models import IndividualRow  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=500)
    parser.add_argument("--population", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--database-url")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.generations < 1 or args.population < 2 or args.repeats < 1:
        parser.error("--generations >= 1, --population >= 2 and --repeats >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or sqlite_url_for(Path(tmp))
        migrate.upgrade(url)
        figures = measure(url, args.generations, args.population, args.repeats)
    figures["database"] = url.split(":", 1)[0]
    if args.json:
        print(json.dumps(figures))
    else:
        print_report(figures)
    return 0


def measure(url: str, generations: int, population: int, repeats: int) -> dict[str, Any]:
    spec = ExperimentSpec.model_validate(
        {"name": "quantiles", "ga": {"population_size": population, "generations": generations}}
    )
    n_genes = genome_layout(spec.organiser).n_genes
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    rng = np.random.default_rng(5)
    completions: list[float] = []
    for g in range(generations):
        chromosomes = rng.uniform(-1, 1, (population, n_genes))
        fitness = rng.gamma(2.0, 1.0 + g / 50, population)
        storage.start_generation(experiment.id, g, g, chromosomes, batch_size=50)
        storage.record_results(
            experiment.id, g, [EvaluationRecord(i, float(f)) for i, f in enumerate(fitness)], "b"
        )
        stats = GenerationStats.from_fitness(fitness)
        best = BestSoFar(float(fitness.max()), g, int(fitness.argmax()))
        started = time.perf_counter()
        storage.complete_generation(experiment.id, g, stats, {}, best)
        completions.append(time.perf_counter() - started)

    def computed() -> list[list[float]]:
        query = (
            select(IndividualRow.generation, IndividualRow.fitness)
            .where(IndividualRow.experiment_id == experiment.id)
            .order_by(IndividualRow.generation, IndividualRow.index)
        )
        with storage.engine.connect() as connection:
            rows = np.array(connection.execute(query).all(), dtype=np.float64)
        cuts = np.flatnonzero(np.diff(rows[:, 0])) + 1
        return [np.quantile(part, QUANTILE_LEVELS).tolist() for part in np.split(rows[:, 1], cuts)]

    first_computed = _timed(computed)
    read_computed = min(_timed(computed) for _ in range(repeats))
    read_stored = min(
        _timed(lambda: storage.generation_history(experiment.id)) for _ in range(repeats)
    )
    sample = rng.gamma(2.0, 1.0, population)
    with_quantiles = _per_call(lambda: GenerationStats.from_fitness(sample))
    without = _per_call(lambda: _plain_stats(sample))
    storage.close()
    return {
        "benchmark": "generation_quantiles",
        "generations": generations,
        "population": population,
        "genes": n_genes,
        "read_stored_ms": 1000 * read_stored,
        "read_computed_ms": 1000 * read_computed,
        "read_computed_first_ms": 1000 * first_computed,
        "boundary_quantiles_us": 1e6 * (with_quantiles - without),
        "complete_generation_p50_ms": 1000 * float(np.median(completions)),
    }


def _plain_stats(values: np.ndarray) -> tuple[float, float, float, float]:
    return float(values.max()), float(values.mean()), float(values.min()), float(values.std())


def _timed(task: Callable[[], object]) -> float:
    started = time.perf_counter()
    task()
    return time.perf_counter() - started


def _per_call(task: Callable[[], object], calls: int = 2000) -> float:
    return min(_timed(lambda: [task() for _ in range(calls)]) for _ in range(3)) / calls


def print_report(f: dict[str, Any]) -> None:
    print(
        f"generation quantiles: {f['generations']} generations of {f['population']} x "
        f"{f['genes']} genes on {f['database']}"
    )
    print(f"  read, stored at completion:  {f['read_stored_ms']:8.2f} ms (generation_history)")
    print(
        f"  read, computed from fitness: {f['read_computed_ms']:8.2f} ms "
        f"(first {f['read_computed_first_ms']:.2f} ms)"
    )
    print(
        f"  added to each generation boundary: {f['boundary_quantiles_us']:.1f} us "
        f"(complete_generation itself: {f['complete_generation_p50_ms']:.2f} ms median)"
    )


if __name__ == "__main__":
    raise SystemExit(main())
