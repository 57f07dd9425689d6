"""A first look at the search options (docs/MODEL.md, "Search options"): short GA runs under
several option sets, each run's last-generation best evaluated on fresh environments.

    python benchmarks/search_first_look.py [--generations 100] [--population 30]
        [--seeds 1 2 3] [--fresh 16] [--model first|second|third] [--json]

`--model first` evaluates with the first edition's model (core.editions), as the table in
docs/MODEL.md was measured; `second` (the default) with the second edition's, as its table
was; `third` with the current defaults.

Indicative only (a few seeds, no test); the study's tuning table decides. Fresh environments
are generation seeds 7000.. that no run here trains on.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from core.editions import with_edition
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.evolution import evolve
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome

LOG_NORMALISED = {"variable_scaling": "normalised", "rate_encoding": "log"}
GAUSSIAN = {"mutation": "gaussian", "mutation_sigma": 0.1, "mutation_rate": 0.02}
OPTION_SETS: dict[str, tuple[dict[str, Any], dict[str, Any], bool]] = {
    "first edition": ({}, {}, False),
    "normalised only": ({"variable_scaling": "normalised"}, {}, False),
    "log only": ({"rate_encoding": "log"}, {}, False),
    "gaussian only": ({}, GAUSSIAN, False),
    "normalised + log, creep": (LOG_NORMALISED, {}, False),
    "second": (LOG_NORMALISED, GAUSSIAN, False),
    "first edition, seeded": ({}, {}, True),
    "second, seeded": (LOG_NORMALISED, GAUSSIAN, True),
}
FRESH_SEED = 7000


def fresh_mean(spec: ExperimentSpec, chromosome: np.ndarray, n_fresh: int) -> float:
    """Mean fitness over n_fresh environments no run trains on."""
    seeds = range(FRESH_SEED, FRESH_SEED + n_fresh)
    return float(np.mean([evaluate(spec, chromosome[None], s).fitness[0] for s in seeds]))


def run(
    model: str,
    organiser: dict[str, Any],
    ga: dict[str, Any],
    seeded: bool,
    seed: int,
    population: int,
    generations: int,
    n_fresh: int,
) -> dict[str, float]:
    base = ExperimentSpec.model_validate({"seed": seed, "organiser": organiser})
    base = with_edition(base, {"first": 1, "second": 2, "third": 3}[model])
    hand = hand_coded_chromosome(genome_layout(base.organiser))
    extra = {"initial_chromosomes": [hand.tolist()]} if seeded else {}
    spec = ExperimentSpec.model_validate(
        {
            **base.model_dump(mode="json"),
            "ga": {"population_size": population, "generations": generations, **ga, **extra},
        }
    )
    result = evolve(spec)
    parents, fitness = result.state.parents, result.state.parent_fitness
    assert parents is not None and fitness is not None
    return {
        "train_best_first": result.history[0].best,
        "train_best_last": result.history[-1].best,
        "fresh_last_best": fresh_mean(spec, parents[int(np.argmax(fitness))], n_fresh),
        "fresh_hand_coded": fresh_mean(spec, hand, n_fresh),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--generations", type=int, default=100)
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--fresh", type=int, default=16)
    parser.add_argument("--model", choices=["first", "second", "third"], default="second")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out: dict[str, list[dict[str, float]]] = {}
    for name, (organiser, ga, seeded) in OPTION_SETS.items():
        out[name] = [
            run(args.model, organiser, ga, seeded, s, args.population, args.generations, args.fresh)
            for s in args.seeds
        ]
        if not args.json:
            values = [r["fresh_last_best"] for r in out[name]]
            print(
                f"{name}: {', '.join(f'{v:.2f}' for v in values)} (mean {np.mean(values):.2f};"
                f" hand-coded {out[name][0]['fresh_hand_coded']:.2f})",
                flush=True,
            )
    if args.json:
        print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
