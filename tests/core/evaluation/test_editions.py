"""first_edition_overrides() restores the first edition's model bit for bit."""

from __future__ import annotations

import numpy as np

from core.editions import first_edition, first_edition_overrides, merge_overrides
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome

# Copy fitness of the hand-coded organiser, generation seed 7, 3 copies of 1000 steps with a
# 6 s battery, as evaluated on main at af241ef (before the second-edition model) by
#   evaluate(spec, hand_coded_chromosome(genome_layout(spec.organiser))[None], 7).copy_fitness
# for the quartet and for the second versions of every behaviour (B1.2 B2.2 B3.2 B4.2).
FIRST_EDITION = {
    ("B1.1", "B2.1", "B3.1", "B4.1"): (
        "0x1.5053bdcdfc0d2p+1",
        "0x1.5bbe62e5f686ap+1",
        "0x1.b7d3a7bb64aa8p-2",
    ),
    ("B1.2", "B2.2", "B3.2", "B4.2"): (
        "0x1.bba879ce799bfp+0",
        "0x1.e85180cb8d92dp+0",
        "0x1.80a211e2d8560p-2",
    ),
}
# Fitness (measure I) of six chromosomes U(-1, 1) (numpy default_rng(12)) of the degree-1
# organiser of all eight behaviours, generation seed 3, 3 copies of 600 steps, 4 s battery,
# evaluated the same way on main at af241ef.
EIGHT_RANDOM = (
    "0x1.8351a0cbb9524p-8",
    "0x0.0p+0",
    "0x0.0p+0",
    "0x0.0p+0",
    "0x1.3d0cc67d67e3ap-4",
    "0x1.dc75afb8c8c99p+0",
)
EIGHT = ["B1.1", "B1.2", "B2.1", "B2.2", "B3.1", "B3.2", "B4.1", "B4.2"]


def _spec(**fields: object) -> ExperimentSpec:
    return ExperimentSpec.model_validate(
        {"evaluation": {"copies": 3, "steps": 1000, "battery_life_s": 6.0}, **fields}
    )


def test_first_edition_reproduces_the_hand_coded_fitness_bit_for_bit():
    for behaviours, expected in FIRST_EDITION.items():
        spec = first_edition(_spec(organiser={"behaviours": list(behaviours)}))
        genes = hand_coded_chromosome(genome_layout(spec.organiser))
        result = evaluate(spec, genes[None], 7)
        assert [float(x).hex() for x in result.copy_fitness[0]] == list(expected), behaviours


def test_first_edition_reproduces_random_organisers_of_all_eight_behaviours():
    spec = first_edition(
        ExperimentSpec.model_validate(
            {
                "organiser": {"behaviours": EIGHT, "degree": 1},
                "evaluation": {"copies": 3, "steps": 600, "battery_life_s": 4.0},
            }
        )
    )
    n_genes = genome_layout(spec.organiser).n_genes
    population = np.random.default_rng(12).uniform(-1, 1, size=(6, n_genes))
    result = evaluate(spec, population, 3)
    assert [float(x).hex() for x in result.fitness] == list(EIGHT_RANDOM)


def test_overrides_are_spec_fields_that_differ_from_the_defaults():
    defaults = ExperimentSpec().model_dump()
    for section, fields in first_edition_overrides().items():
        for name, value in fields.items():
            assert name in defaults[section], f"{section}.{name} is not a spec field"
            assert defaults[section][name] != value, f"{section}.{name} is already {value!r}"


def test_merge_keeps_the_other_fields_of_a_section():
    merged = merge_overrides({"evaluation": {"copies": 3}, "seed": 1}, first_edition_overrides())
    assert merged["evaluation"]["copies"] == 3 and merged["seed"] == 1
    assert merged["evaluation"]["charging"] == "while_moving"
