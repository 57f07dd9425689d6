"""Search options seen through a spec: defaults reproduce the first edition bit for bit, gene
ranges follow the gene kinds, seeded chromosomes are checked against the layout."""

import hashlib

import numpy as np
import pytest
from pydantic import ValidationError

from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.evolution import ask_spec, gene_ranges
from core.ga import initial_state, tell
from core.rng import generation_seed
from core.spec import ExperimentSpec

SMALL = {
    "seed": 11,
    "ga": {"population_size": 6, "generations": 3},
    "evaluation": {"copies": 2, "steps": 150, "battery_life_s": 2.0},
}

# Computed on main at af241ef (before the search options existed) by this same loop, with
# core.ga.ask(spec.ga, state) in place of ask_spec: sha256 over every generation's population
# bytes then fitness bytes, and the fitness values themselves.
FIRST_EDITION_SHA256 = "ff06fcdb06afdad48e6712e6324e84c717a4602bbaf7f79940696df95779d1cb"
FIRST_EDITION_FITNESS = [
    [0.0, 0.2064457421857126, 0.0, 0.0, 0.5437488024717231, 0.0],
    [0.5437488024717231, 0.0, 0.0, 0.2064457421857126, 0.11258740463357249, 0.0],
    [0.5437488024717231, 0.0, 0.11258740463357249, 0.0, 0.5861451406716134, 0.11258740463357249],
]


def small_run(spec_json):
    spec = ExperimentSpec.model_validate(spec_json)
    state = initial_state(spec.ga, genome_layout(spec.organiser).n_genes, spec.seed)
    digest, fitness, populations = hashlib.sha256(), [], []
    while not state.stopped:
        population = ask_spec(spec, state)
        f = evaluate(spec, population, generation_seed(spec.seed, state.generation)).fitness
        digest.update(population.tobytes())
        digest.update(f.tobytes())
        fitness.append(f.tolist())
        populations.append(population)
        state = tell(spec.ga, state, population, f)
    return digest.hexdigest(), fitness, populations


def test_default_search_options_reproduce_the_first_edition_bit_for_bit():
    explicit = {
        **SMALL,
        "ga": {**SMALL["ga"], "mutation": "creep", "initial_chromosomes": []},
    }
    for spec_json in (SMALL, explicit):
        digest, fitness, _ = small_run(spec_json)
        assert fitness == FIRST_EDITION_FITNESS
        assert digest == FIRST_EDITION_SHA256


def test_gene_ranges_give_coefficients_init_range_and_abstract_constants_their_own():
    spec = ExperimentSpec.model_validate({"ga": {"init_range": 3.0, "abstract_init_range": 0.5}})
    layout = genome_layout(spec.organiser)
    ranges = gene_ranges(spec)
    for gene in layout.genes:
        width = 3.0 if gene.kind == "coefficient" else 0.5
        assert (ranges.low[gene.index], ranges.high[gene.index]) == (-width, width), gene
    default = gene_ranges(ExperimentSpec())
    assert np.all(default.low == -1.0) and np.all(default.high == 1.0)


def test_gaussian_search_changes_the_run_and_stays_deterministic():
    gaussian = {**SMALL, "ga": {**SMALL["ga"], "mutation": "gaussian", "mutation_sigma": 1.0}}
    first = small_run(gaussian)
    assert first[0] != FIRST_EDITION_SHA256
    assert small_run(gaussian)[0] == first[0]
    # Generation 0 does not depend on the mutation operator.
    assert first[2][0].tobytes() == small_run(SMALL)[2][0].tobytes()


def test_seeded_chromosome_of_the_wrong_length_is_refused_by_the_spec():
    n_genes = genome_layout(ExperimentSpec().organiser).n_genes
    with pytest.raises(ValidationError, match=f"have 3 genes but this organiser needs {n_genes}"):
        ExperimentSpec.model_validate({"ga": {"initial_chromosomes": [[0.0, 1.0, 2.0]]}})
