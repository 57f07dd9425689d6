"""Reading sweeps: the grid's order, the experiments' specs and names, what is refused."""

from __future__ import annotations

import pytest

from server.specs import SpecError
from server.specs.sweep import NAME_CHARS, experiment_name, load_sweep_file, load_sweep_text
from tests.serving import REPO

BASE = "name: s\nga: {population_size: 4, generations: 2}\nevaluation: {steps: 20, copies: 1}\n"


def test_the_example_is_2_fields_x_2_values_x_3_seeds() -> None:
    sweep = load_sweep_file(REPO / "examples" / "sweep.yaml", max_experiments=100)
    assert len(sweep.points) == 12 and sweep.configurations == 4
    assert sweep.seeds == (1, 2, 3)
    assert list(sweep.grid) == ["ga.mutation_sigma", "organiser.degree"]
    assert all(p.spec.ga.mutation == "gaussian" for p in sweep.points)


def test_the_first_field_varies_slowest_and_the_seed_fastest() -> None:
    text = BASE + "sweep:\n  grid:\n    ga.elitism: [0, 1]\n    organiser.degree: [1, 2]\n"
    text += "  seeds: [7, 8]\n"
    sweep = load_sweep_text(text, "s.yaml", 100)
    order = [(p.spec.ga.elitism, p.spec.organiser.degree, p.spec.seed) for p in sweep.points]
    assert order == [(e, d, s) for e in (0, 1) for d in (1, 2) for s in (7, 8)]
    assert sweep.points[0].spec.name == "s elitism=0 degree=1 seed 7"
    assert sweep.points[0].spec.ga.population_size == 4  # the rest is the base spec's
    assert sweep.definition["sweep"] == {"grid": sweep.grid, "seeds": [7, 8]}


def test_a_whole_section_or_a_list_value_can_be_swept() -> None:
    text = BASE + "sweep:\n  grid:\n    organiser.behaviours: [[B1.1, B2.1], [B1.1, B3.1]]\n"
    sweep = load_sweep_text(text, "s.yaml", 100)
    assert [p.spec.organiser.behaviours for p in sweep.points] == [
        ("B1.1", "B2.1"),
        ("B1.1", "B3.1"),
    ]
    assert sweep.points[0].spec.name == 's behaviours=["B1.1","B2.1"] seed 0'


def test_names_are_shortened_to_fit_a_spec_name() -> None:
    name = experiment_name("x" * 200, {"ga.elitism": 1}, 3)
    assert len(name) <= NAME_CHARS and name.endswith(" elitism=1 seed 3")
    same_leaf = experiment_name("s", {"ga.init_range": 1, "ga.abstract_init_range": 2}, 0)
    assert same_leaf == "s init_range=1 abstract_init_range=2 seed 0"


@pytest.mark.parametrize(
    ("sweep", "message"),
    [
        ("  grid:\n    ga: [{}]\n    ga.elitism: [1]\n", "sets ga.elitism inside ga"),
        ("  grid:\n    ga.elitism: 1\n", "is not a non-empty list of values"),
        ("  grid:\n    ga.elitism: [1, 1]\n", "the value 1 is listed twice"),
        ("  grid:\n    name: [a, b]\n", "name cannot be swept"),
        ("  seeds: [-1]\n", "sweep.seeds=[-1] is not usable"),
        ("  seeds: [true]\n", "sweep.seeds=[true] is not usable"),
        ("  grid: [ga.elitism]\n", "give sweep.grid as a mapping"),
    ],
)
def test_a_bad_sweep_section_is_explained(sweep: str, message: str) -> None:
    with pytest.raises(SpecError) as error:
        load_sweep_text(BASE + "sweep:\n" + sweep, "s.yaml", 100)
    assert message in error.value.render()
    assert error.value.render().startswith("s.yaml is not a valid sweep (1 problem):")
