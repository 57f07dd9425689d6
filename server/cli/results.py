"""`umevo results ID`: what an experiment on a server found, in a screenful.

The summary is the status and generations, the best fitness and where it was found, how each
copy of the best organiser ended and its dominant terms, the same words as `umevo run`'s
(`server.cli.summary`): the best is replayed here, from its stored chromosome and its
generation's seed, which reproduces the stored fitness exactly. ``--png DIR`` writes the
replay's PNGs, ``--generations`` adds the per-generation table, ``--json`` prints the
server's JSON instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from core.spec import ExperimentSpec
from server.cli.compile_cache import COLD_COMPILE_CPU_S, kernels_compiled
from server.client import Client


def fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def results_command(args: argparse.Namespace, client: Client, console: Console) -> int:
    experiment = client.experiment(args.id)
    generations = client.all_generations(args.id)
    best = client.best(args.id)
    if args.json:
        print(json.dumps({"experiment": experiment, "generations": generations, "best": best}))
        return 0
    if args.generations:
        console.print(generation_table(experiment, generations))
    for line in headline(experiment, generations):
        console.print(line, markup=False, highlight=False)
    if best is None:
        console.print("no generation has completed yet, so there is no best organiser to show")
        return 0
    kernel = ExperimentSpec.model_validate(experiment["spec"]).evaluation.kernel
    if kernels_compiled(kernel) is False:
        print(
            "replaying the best here: numba compiles the simulator first (about "
            f"{COLD_COMPILE_CPU_S:.0f} s, once; later commands load it)",
            file=sys.stderr,
        )
    for line in best_lines(experiment, generations, best, Path(args.png) if args.png else None):
        console.print(line, markup=False, highlight=False)
    if not args.generations:
        console.print(
            f"every generation's statistics: umevo results {experiment['id']} --generations; "
            "all of it as JSON: --json",
            markup=False,
            highlight=False,
        )
    return 0


def headline(experiment: dict[str, Any], generations: list[dict[str, Any]]) -> list[str]:
    """'demo (exp-...): completed, 100/100 generations, 36.2 s of generation time'."""
    done = [g for g in generations if g["status"] == "complete"]
    busy = sum(g["wall_s"] or 0.0 for g in done)
    lines = [
        f"{experiment['name']} ({experiment['id']}): {experiment['status']}, "
        f"{experiment['current_generation']}/{experiment['generations']} generations, "
        f"{busy:.1f} s of generation time"
    ]
    if done:
        last = done[-1]
        lines.append(
            f"last generation ({last['generation']}): best {fmt(last['best'])} m, "
            f"mean {fmt(last['mean'])} m, min {fmt(last['min'])} m"
        )
    if experiment.get("error"):
        lines.append(f"error: {experiment['error']}")
    return lines


def best_lines(
    experiment: dict[str, Any],
    generations: list[dict[str, Any]],
    best: dict[str, Any],
    png_dir: Path | None,
) -> list[str]:
    """Where the best was found, how its copies ended, its dominant terms, the PNGs written."""
    from server.cli.summary import (
        dominant_term_lines,
        outcome_lines,
        replay_organiser,
        write_pictures,
    )

    spec = ExperimentSpec.model_validate(experiment["spec"])
    chromosome = np.array(best["chromosome"], dtype=np.float64)
    seed = next(g["seed"] for g in generations if g["generation"] == best["generation"])
    replayed = replay_organiser(spec, chromosome, best["generation"], seed)
    lines = [
        f"best fitness {best['fitness']:.3f} m in generation {best['generation']}, "
        f"individual {best['index']}"
    ]
    again = float(replayed.trace.result.fitness[0])
    if best["fitness"] is not None and again != best["fitness"]:
        lines.append(
            f"  warning: replayed here it scores {again!r}, not the stored {best['fitness']!r}: "
            "this umevo computes differently from the one that ran it (another release?)"
        )
    lines += outcome_lines(replayed)
    lines += dominant_term_lines(spec, chromosome)
    if png_dir is not None:
        lines += [f"wrote {path}" for path in write_pictures(spec, replayed, png_dir)]
    return lines


def generation_table(experiment: dict[str, Any], generations: list[dict[str, Any]]) -> Table:
    table = Table(
        "generation",
        "best",
        "mean",
        "min",
        "std",
        "evaluations",
        "wall s",
        title=f"{experiment['name']} ({experiment['id']}, {experiment['status']})",
    )
    for g in generations:
        table.add_row(
            str(g["generation"]),
            fmt(g["best"]),
            fmt(g["mean"]),
            fmt(g["min"]),
            fmt(g["std"]),
            str(g["evaluations"]),
            fmt(g["wall_s"], ".2f"),
        )
    return table


def add_results_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("id", help="the experiment's id (umevo status lists them)")
    parser.add_argument(
        "--png", metavar="DIR", default=None, help="write the best organiser's replay PNGs here"
    )
    parser.add_argument(
        "--generations", action="store_true", help="also print every generation's statistics"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
