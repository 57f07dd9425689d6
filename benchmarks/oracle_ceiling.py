"""The oracle organiser against the evolved and hand-coded ones, on the study's broader
validation episodes, and its cost and sensitivity to its settings (docs/MODEL.md, sect. 13).

    PYTHONPATH=$PWD python benchmarks/oracle_ceiling.py arms --episodes 10 [--arms ...] [--json]
    PYTHONPATH=$PWD python benchmarks/oracle_ceiling.py sensitivity --episodes 2 --steps 1000

Episodes: the third edition's broader validation, as the study validates
(`core.study.environments.broad_validation_seeds`, start poses drawn per episode:
`core.study.validation.broad_validation_spec`), not the first edition's validation seeds.

Arms: the quartet, combination 1112, the quartet without moving obstacles, and the quartet
with obstacles that avoid robots. Everything runs on kernel 2 (the oracle's; the study's
stored runs are kernel 1's, which agrees to rounding). The evolved organiser is the one each
run of docs/results/edition-2/full reports (its selected candidate), seeds 1-3; the arms that
have no evolved runs of their own take the quartet's, which then meets an environment it did
not evolve in (said so in the output). The hand-coded organiser is the re-tuned rule of
docs/results/edition-2/full.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study.baselines import HandCodedRule, hand_coded_chromosome
from core.study.environments import broad_validation_seeds
from core.study.oracle import CHARGE_BELOW, EVERY, HORIZON_S, oracle_episodes
from core.study.validation import broad_validation_spec, validate

RESULTS = Path("docs/results/edition-2/full")
QUARTET = ["B1.1", "B2.1", "B3.1", "B4.1"]
ARMS: dict[str, dict[str, Any]] = {
    "quartet": {"behaviours": QUARTET, "runs": "basic__I"},
    "1112": {"behaviours": ["B1.1", "B2.1", "B3.1", "B4.2"], "runs": "generality__1112"},
    "no_moving_obstacles": {"behaviours": QUARTET, "runs": "basic__I", "moving_obstacles": 0},
    "avoiding_obstacles": {"behaviours": QUARTET, "runs": "basic__I", "avoid": "robots"},
}
EVOLVED_SEEDS = (1, 2, 3)


def arm_spec(arm: dict[str, Any]) -> ExperimentSpec:
    """The arm's spec for the broader validation (start poses drawn per episode)."""
    evaluation: dict[str, Any] = {"copies": 5, "steps": 2000, "battery_life_s": 20.0}
    if "moving_obstacles" in arm:
        evaluation["moving_obstacles"] = arm["moving_obstacles"]
    if "avoid" in arm:
        evaluation["obstacles_avoid"] = arm["avoid"]
    spec = ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": arm["behaviours"], "variable_scaling": "normalised"},
            "evaluation": evaluation,
        }
    )
    return broad_validation_spec(spec)


def reported_chromosome(run_file: Path) -> np.ndarray:
    """The organiser a run of docs/results/edition-2/full reports: its selected candidate."""
    run = json.loads(run_file.read_text())
    data = json.loads((RESULTS / "data.json").read_text())
    key = run_file.stem.replace("__", "/")
    selection = data["runs"][key]["selection"]
    chosen = selection["candidates"][selection["chosen"]]
    generation, index = chosen["generation"], chosen["index"]
    if [generation, index] == [run["best_generation"], run["best_index"]]:
        return np.array(run["best_chromosome"])
    pairs = [(c[0], c[1]) for c in run["candidates"]]
    others = [p for p in pairs if list(p) != [run["best_generation"], run["best_index"]]]
    return np.array(run["candidate_chromosomes"][others.index((generation, index))])


def hand_coded(spec: ExperimentSpec) -> np.ndarray:
    rule = json.loads((RESULTS / "data.json").read_text())["hand_coded_rule"]
    return hand_coded_chromosome(genome_layout(spec.organiser), HandCodedRule(**rule))


def arms(episodes: int, names: list[str]) -> dict[str, Any]:
    seeds = broad_validation_seeds(episodes)
    out: dict[str, Any] = {}
    for name in names:
        arm = ARMS[name]
        spec = arm_spec(arm)
        evolved = np.stack(
            [
                reported_chromosome(RESULTS / "runs" / f"{arm['runs']}__seed-{s}.json")
                for s in EVOLVED_SEEDS
            ]
        )
        hand = validate(spec, hand_coded(spec)[None], seeds)
        evo = validate(spec, evolved, seeds)
        start = time.perf_counter()
        oracle = oracle_episodes(spec, seeds)
        wall = time.perf_counter() - start
        row = {
            "oracle": float(oracle.validation.measure_i[0]),
            "oracle_survival": float(oracle.validation.survival[0]),
            "evolved_per_seed": [float(v) for v in evo.measure_i],
            "evolved": float(evo.measure_i.mean()),
            "evolved_survival": float(evo.survival.mean()),
            "evolved_from": f"{arm['runs']} seeds {list(EVOLVED_SEEDS)}",
            "hand_coded": float(hand.measure_i[0]),
            "hand_coded_survival": float(hand.survival[0]),
            "oracle_share": dict(
                zip(
                    oracle.validation.behaviours,
                    oracle.validation.mean_share[0].round(3).tolist(),
                    strict=True,
                )
            ),
            "oracle_steps_per_decision": oracle.steps_per_decision,
            "oracle_wall_s_per_episode": wall / episodes,
        }
        out[name] = row
        print(name, json.dumps(row), flush=True)
    return {
        "episodes": episodes,
        "horizon_s": HORIZON_S,
        "every": EVERY,
        "charge_below": CHARGE_BELOW,
        "environments": "broad validation: SeedSequence(2004, (VBR, k)), start poses drawn",
        "arms": out,
    }


def sensitivity(episodes: int, steps: int) -> dict[str, Any]:
    seeds = broad_validation_seeds(episodes)
    spec = arm_spec(ARMS["quartet"])
    spec = spec.model_copy(
        update={"evaluation": spec.evaluation.model_copy(update={"steps": steps})}
    )
    rows = []
    for horizon_s, every in ((1.0, 1), (1.0, 5), (1.0, 10), (0.5, 5), (2.0, 5)):
        start = time.perf_counter()
        run = oracle_episodes(spec, seeds, horizon_s=horizon_s, every=every)
        row = {
            "horizon_s": horizon_s,
            "every": every,
            "measure_i": float(run.validation.measure_i[0]),
            "per_episode": run.validation.copy_fitness[0].sum(axis=1).round(2).tolist(),
            "survival": float(run.validation.survival[0]),
            "steps_per_decision": run.steps_per_decision,
            "wall_s_per_episode": (time.perf_counter() - start) / episodes,
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    return {
        "episodes": episodes,
        "steps": steps,
        "charge_below": CHARGE_BELOW,
        "environments": "broad validation: SeedSequence(2004, (VBR, k)), start poses drawn",
        "rows": rows,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("arms", "sensitivity"))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--arms", nargs="+", choices=list(ARMS), default=list(ARMS))
    parser.add_argument("--steps", type=int, default=2000, help="sensitivity: episode length")
    parser.add_argument("--json", action="store_true", help="print one JSON object at the end")
    args = parser.parse_args()
    if args.what == "arms":
        result = arms(args.episodes, args.arms)
    else:
        result = sensitivity(args.episodes, args.steps)
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
