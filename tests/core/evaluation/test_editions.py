"""first_edition_overrides() and second_edition_overrides() restore those editions' models
bit for bit, on either kernel, also from a stored spec's full dump."""

from __future__ import annotations

import numpy as np
import pytest

from core.editions import (
    edition_overrides,
    first_edition,
    first_edition_overrides,
    merge_overrides,
    second_edition,
    second_edition_overrides,
)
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
# The same evaluations under the second edition's model (the default spec, on either kernel),
# on main at 52d3306, before the third-edition model.
SECOND_EDITION = {
    ("B1.1", "B2.1", "B3.1", "B4.1"): (
        "0x1.24ec9ec47e2dep+1",
        "0x1.02ea7fc094bd4p+1",
        "0x1.86c279d01fec8p-2",
    ),
    ("B1.2", "B2.2", "B3.2", "B4.2"): (
        "0x1.3aa9b653125e5p+0",
        "0x1.68da97686a708p+0",
        "0x1.80a0a46eb1c6fp-2",
    ),
}
EIGHT_RANDOM_SECOND = (
    "0x1.0b107b5841ba6p-8",
    "0x0.0p+0",
    "0x0.0p+0",
    "0x0.0p+0",
    "0x0.0p+0",
    "0x1.c570d7b1463b0p+0",
)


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


@pytest.mark.parametrize("kernel", [1, 2])
def test_second_edition_reproduces_the_hand_coded_fitness_bit_for_bit(kernel):
    for behaviours, expected in SECOND_EDITION.items():
        data = {"organiser": {"behaviours": list(behaviours)}, "evaluation": _evaluation(kernel)}
        spec = ExperimentSpec.model_validate(merge_overrides(data, second_edition_overrides()))
        if kernel == 2:  # the same as the spec's own helper
            assert spec == second_edition(_spec(organiser=data["organiser"]))
        genes = hand_coded_chromosome(genome_layout(spec.organiser))
        result = evaluate(spec, genes[None], 7)
        assert [float(x).hex() for x in result.copy_fitness[0]] == list(expected), behaviours


def test_a_stored_second_edition_dump_reproduces_random_organisers_of_all_eight():
    """A stored spec is its full dump, which names every field: the dump of a default spec
    before the third edition (charging at_rest, own_motion, bias 0.05) keeps its model."""
    stored = ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": EIGHT, "degree": 1},
            "evaluation": {"copies": 3, "steps": 600, "battery_life_s": 4.0},
        }
    ).model_dump(mode="json")
    stored = merge_overrides(stored, second_edition_overrides())
    spec = ExperimentSpec.model_validate(stored)
    n_genes = genome_layout(spec.organiser).n_genes
    population = np.random.default_rng(12).uniform(-1, 1, size=(6, n_genes))
    result = evaluate(spec, population, 3)
    assert [float(x).hex() for x in result.fitness] == list(EIGHT_RANDOM_SECOND)


def _evaluation(kernel: int) -> dict[str, object]:
    return {"copies": 3, "steps": 1000, "battery_life_s": 6.0, "kernel": kernel}


@pytest.mark.parametrize("edition", [1, 2])
def test_overrides_are_spec_fields_that_differ_from_the_defaults(edition):
    defaults = ExperimentSpec().model_dump()
    for section, fields in edition_overrides(edition).items():
        for name, value in fields.items():
            assert name in defaults[section], f"{section}.{name} is not a spec field"
            assert defaults[section][name] != value, f"{section}.{name} is already {value!r}"


def test_the_first_edition_keeps_every_second_edition_value_it_does_not_change():
    first = first_edition_overrides()
    for section, fields in second_edition_overrides().items():
        for name, value in fields.items():
            if name not in ("charging", "task_credit"):
                assert first[section][name] == value, f"{section}.{name}"


def test_the_third_edition_is_the_default_and_other_editions_are_refused():
    assert edition_overrides(3) == {}
    with pytest.raises(ValueError, match="edition=4"):
        edition_overrides(4)


@pytest.mark.parametrize(
    ("field", "value"),
    [("charging", "at_rest_no_drain"), ("task_credit", "own_motion_carried")],
)
def test_kernel_1_refuses_the_third_edition_model_naming_the_field_and_the_fix(field, value):
    with pytest.raises(ValueError, match=f"evaluation.{field}=.*kernel 2"):
        ExperimentSpec.model_validate(
            {"evaluation": {"kernel": 1, **second_edition_overrides()["evaluation"], field: value}}
        )
    with pytest.raises(ValueError, match=r"evaluation\.charging"):
        ExperimentSpec.model_validate({"evaluation": {"kernel": 1}})  # the defaults: third


def test_merge_keeps_the_other_fields_of_a_section():
    merged = merge_overrides({"evaluation": {"copies": 3}, "seed": 1}, first_edition_overrides())
    assert merged["evaluation"]["copies"] == 3 and merged["seed"] == 1
    assert merged["evaluation"]["charging"] == "while_moving"
