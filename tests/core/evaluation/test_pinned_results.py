"""The simulator's results, bit for bit: SHA-256 digests pinned from main at e5339ff.

Every change that makes the kernels faster must leave these unchanged (the full study caches
runs by spec digest, so a changed bit would silently mix two models in one study). The cases
cover both polynomial kernels (degree <= 2 and above), the scaled and unscaled variables, every
behaviour, both charging and task-credit models, both fitness measures, an arena with circles,
the replay trace, the moving obstacles and the bare vector env. PINNED is kernel 1's
(`evaluation.kernel: 1`, which must never change); PINNED_KERNEL_2 pins kernel 2 from its
introduction. Regenerate (only for an intended model change of kernel 2) with
`python -m tests.core.evaluation.test_pinned_results`.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from core.behaviours.params import BehaviourParams
from core.editions import first_edition_overrides, merge_overrides, second_edition_overrides
from core.evaluation.evaluate import evaluate, replay
from core.evaluation.organiser import genome_layout
from core.sim.controllers import wander_and_avoid
from core.sim.env import KheperaVectorEnv
from core.sim.world import World
from core.spec import ExperimentSpec
from server.cli.bench import wander_avoid_chromosome

ALL_BEHAVIOURS = ("B1.1", "B1.2", "B2.1", "B2.2", "B2.3", "B3.1", "B3.2", "B4.1", "B4.2")
PILLARS = {
    "name": "pillars",
    "width_m": 0.8,
    "height_m": 0.6,
    "obstacles": [
        {"circle": {"center": (0.3, 0.3), "radius": 0.06}},
        {"circle": {"center": (0.55, 0.2), "radius": 0.03}},
        {"polygon": [(0.5, 0.4), (0.7, 0.45), (0.6, 0.55)]},
    ],
    "robot_starts": [(0.1, 0.1, 30.0), (0.7, 0.1, 120.0), (0.15, 0.5, -45.0)],
    "moving_obstacle_starts": [(0.4, 0.5, 0.0), (0.7, 0.3, 90.0)],
}
CASES: dict[str, dict[str, Any]] = {
    "default": {"evaluation": {"copies": 3, "steps": 1500}},
    "degree3_normalised_all": {
        "organiser": {
            "behaviours": ALL_BEHAVIOURS,
            "degree": 3,
            "variable_scaling": "normalised",
            "rate_encoding": "log",
        },
        "evaluation": {"copies": 2, "steps": 800, "battery_life_s": 6.0},
    },
    "first_edition_degree1": merge_overrides(
        {
            "organiser": {"behaviours": ("B1.2", "B2.2", "B2.3", "B3.2", "B4.2"), "degree": 1},
            "evaluation": {"copies": 2, "steps": 1000, "battery_life_s": 8.0},
        },
        first_edition_overrides(),
    ),
    "pillars_min": {
        "organiser": {"behaviours": ("B1.1", "B1.2", "B2.1", "B2.3", "B3.1", "B3.2")},
        "evaluation": {
            "copies": 3,
            "steps": 1000,
            "fitness_measure": "min",
            "moving_obstacles": 1,
            "battery_life_s": 10.0,
        },
        "arena": PILLARS,
    },
}
# The cases are the second edition's model (the defaults before the third edition), which
# kernel 1 runs: its fields under each case's own.
CASES = {name: merge_overrides(second_edition_overrides(), case) for name, case in CASES.items()}
# The third edition's model (the defaults since), which only kernel 2 runs.
THIRD_EDITION_CASES: dict[str, dict[str, Any]] = {
    "third_default": {"evaluation": {"copies": 3, "steps": 1500}},
    "third_all_behaviours": {
        "organiser": {"behaviours": ALL_BEHAVIOURS, "degree": 1},
        "evaluation": {"copies": 3, "steps": 1000, "battery_life_s": 6.0},
    },
}
PINNED = {
    "default": "d96dbf30a13622d09f892b5aadb2d26894522f24e44742bf53c78c2fe4610750",
    "degree3_normalised_all": "d762c54f080249362f643162e993926a5738f6b08d414224de8b786c80f86fe8",
    "first_edition_degree1": "b87de326c7438a6a35e5637b59f69e0f3fcd8253555e0a47bd8b2f7adaef1387",
    "pillars_min": "450733776b9635fd25dda671f2c8c8c702c7004559213908c18d40ffc64ecbce",
    "replay": "e378e8d1d06d7d9a533cdffe175388a5ce2b07700da4e74d00a1f8b0757cc6d5",
    "vector_env": "a4297cd7711c0ab6ba09c45dfab0451f887f3e0e71d50bc0c12d5e32f39682d7",
}
# Kernel 2 (on 2026-12-25): the same evaluations bit for bit on these cases; the replay
# differs in its trace of the abstract variables (a running product, not exp per step).
PINNED_KERNEL_2 = {
    "default": "d96dbf30a13622d09f892b5aadb2d26894522f24e44742bf53c78c2fe4610750",
    "degree3_normalised_all": "d762c54f080249362f643162e993926a5738f6b08d414224de8b786c80f86fe8",
    "first_edition_degree1": "b87de326c7438a6a35e5637b59f69e0f3fcd8253555e0a47bd8b2f7adaef1387",
    "pillars_min": "450733776b9635fd25dda671f2c8c8c702c7004559213908c18d40ffc64ecbce",
    "replay": "e5e548fa8d08a8d255dfc32c2d5fc81d24ec9be5626f8c040de6b301a54a2b90",
    # the third-edition model, pinned at its introduction (branch model23)
    "third_default": "1fec60c296aa86ec0d753d4bd5c49bc6b900296121bfc7ae462e4ad7c090eea3",
    "third_all_behaviours": "7f08765c5dc440370b7b1ec0defa7afb6691c9b801f1e37f84941ecd341030e6",
}


def _population(spec: ExperimentSpec) -> np.ndarray:
    """Random organisers (most die early) and perturbed wander-and-avoid ones (most survive)."""
    rng = np.random.default_rng(5)
    n_genes = genome_layout(spec.organiser).n_genes
    careful = wander_avoid_chromosome(spec) + rng.normal(0.0, 0.05, size=(6, n_genes))
    return np.concatenate([rng.uniform(-1.0, 1.0, size=(6, n_genes)), careful])


def _digest(*arrays: np.ndarray) -> str:
    digest = hashlib.sha256()
    for array in arrays:
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _spec(case: str, kernel: int) -> ExperimentSpec:
    fields = CASES[case] if case in CASES else THIRD_EDITION_CASES[case]
    return ExperimentSpec.model_validate(
        merge_overrides(fields, {"evaluation": {"kernel": kernel}})
    )


def evaluation_digest(case: str, kernel: int = 1) -> str:
    spec = _spec(case, kernel)
    r = evaluate(spec, _population(spec), generation_seed=77)
    return _digest(r.fitness, r.copy_fitness, r.termination, r.termination_step, r.behaviour_share)


def replay_digest(kernel: int = 1) -> str:
    spec = _spec("default", kernel)
    t = replay(spec, _population(spec)[7], generation_seed=78)
    return _digest(
        t.result.copy_fitness,
        t.poses,
        t.active,
        t.utilities,
        t.abstract,
        t.battery,
        t.sensors,
        t.moving_obstacles,
    )


def vector_env_digest() -> str:
    """The bare simulator as `umevo bench sim` drives it, with charging robots among them."""
    second = BehaviourParams(
        grazing_bias_max=second_edition_overrides()["behaviour"]["grazing_bias_max"]
    )
    env = KheperaVectorEnv(World.build(behaviour=second), 4, 3, 600, battery_life_s=9.0)
    obs = env.reset([3, 4, 3, 5])
    cruise = np.repeat(np.linspace(0.1, 0.3, 4), 3)
    refs = np.zeros((12, 2))
    charging = np.arange(12) % 4 == 0
    frames = []
    for t in range(600):
        refs = wander_and_avoid(obs.sensors, cruise, refs)
        obs = env.step(refs, charging=charging & (t % 50 < 20), battery_gain=np.full(12, 0.01))
        frames.append((obs.sensors, obs.battery, obs.poses, obs.distance_m, obs.at_rest))
    frames.append((obs.reason, obs.termination_step))
    return _digest(*[a for frame in frames for a in frame])


def digests(kernel: int = 1) -> dict[str, str]:
    out = {case: evaluation_digest(case, kernel) for case in CASES}
    out["replay"] = replay_digest(kernel)
    if kernel == 1:
        out["vector_env"] = vector_env_digest()
    else:
        out.update({case: evaluation_digest(case, kernel) for case in THIRD_EDITION_CASES})
    return out


def test_kernel_1_results_are_bit_identical_to_the_pinned_digests():
    assert digests(1) == PINNED


def test_kernel_2_results_are_bit_identical_to_its_pinned_digests():
    assert digests(2) == PINNED_KERNEL_2


if __name__ == "__main__":
    for kernel in (1, 2):
        print(f"kernel {kernel}")
        for name, value in digests(kernel).items():
            print(f'    "{name}": "{value}",')
