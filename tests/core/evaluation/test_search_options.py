"""Search options seen through a spec: defaults reproduce the first edition bit for bit, gene
ranges follow the gene kinds, seeded chromosomes are checked against the layout."""

import hashlib
import math

import numpy as np
import pytest
from pydantic import ValidationError

from core.editions import first_edition_overrides, merge_overrides
from core.evaluation.evaluate import evaluate, replay
from core.evaluation.organiser import genome_layout
from core.evolution import ask_spec, gene_ranges
from core.ga import initial_state, tell
from core.render.manifold import arbitrate
from core.rng import generation_seed
from core.spec import ExperimentSpec
from core.study.analysis import utilities_match_trace
from core.study.baselines import hand_coded_chromosome, random_chromosomes
from core.um.genome import split

# With the first edition's model (core.editions), so that only the search options vary.
SMALL = merge_overrides(
    {
        "seed": 11,
        "ga": {"population_size": 6, "generations": 3},
        "evaluation": {"copies": 2, "steps": 150, "battery_life_s": 2.0},
    },
    first_edition_overrides(),
)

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


SECOND = {"rate_encoding": "log", "variable_scaling": "normalised"}


def _spec(organiser=None, **evaluation):
    ev = {"copies": 3, "steps": 300, "battery_life_s": 4.0, **evaluation}
    return ExperimentSpec.model_validate({"organiser": organiser or {}, "evaluation": ev})


@pytest.mark.parametrize("organiser", [{"variable_scaling": "normalised"}, SECOND])
def test_kernel_utilities_under_scaling_match_the_reference_on_the_raw_trace(organiser):
    spec = _spec(organiser)
    layout = genome_layout(spec.organiser)
    for seed in range(3):
        genes = np.random.default_rng(seed).uniform(-1, 1, layout.n_genes)
        trace = replay(spec, genes, 7)
        assert utilities_match_trace(layout, genes, trace)
        # The trace keeps raw readings and battery: sensors in [0, 1], battery starts full.
        assert trace.sensors.max() <= 1.0 and trace.battery[0, 0] == 1.0


def test_hand_coded_organiser_behaves_identically_under_every_encoding():
    plain = _spec(steps=1000, battery_life_s=8.0)
    base = replay(plain, hand_coded_chromosome(genome_layout(plain.organiser)), 3)
    for organiser in ({"variable_scaling": "normalised"}, {"rate_encoding": "log"}, SECOND):
        spec = _spec(organiser, steps=1000, battery_life_s=8.0)
        trace = replay(spec, hand_coded_chromosome(genome_layout(spec.organiser)), 3)
        np.testing.assert_array_equal(trace.result.copy_fitness, base.result.copy_fitness)
        np.testing.assert_array_equal(trace.active, base.active)
        np.testing.assert_array_equal(trace.sensors, base.sensors)
        np.testing.assert_array_equal(trace.battery, base.battery)
    assert base.result.fitness[0] > 1.0  # it does something worth comparing


def test_log_encoded_rate_sets_the_abstract_variables_decay():
    spec = _spec({"rate_encoding": "log"}, copies=1, steps=50, battery_life_s=100.0)
    layout = genome_layout(spec.organiser)
    genes = np.zeros(layout.n_genes)
    for gene in layout.genes:
        if gene.kind == "coefficient" and gene.monomial == "1":
            genes[gene.index] = 1.0 if gene.behaviour == "B1.1" else -1.0
        if gene.kind == "abstract" and gene.behaviour == "B1.1":
            genes[gene.index] = {1: 0.5, 2: 1.0, 3: math.log(2.0)}[gene.b_index]
    trace = replay(spec, genes, 0)
    n = int((trace.active[0] >= 0).sum())
    assert n > 10 and np.all(trace.active[0, :n] == 0)  # B1.1 throughout
    # Step 0 computes the utilities before any behaviour is active (x = 0); B1.1 then runs,
    # and at step k it has been active for k * dt.
    t = np.arange(1, n) * spec.evaluation.dt_s
    assert trace.abstract[0, 0, 0] == 0.0
    np.testing.assert_allclose(trace.abstract[0, 1:n, 0], 0.5 + np.exp(-2.0 * t), rtol=1e-12)


def test_log_encoded_generation_zero_has_time_constants_from_one_step_to_the_evaluation():
    spec = ExperimentSpec.model_validate({"organiser": {"rate_encoding": "log"}})
    layout = genome_layout(spec.organiser)
    population = ask_spec(spec, initial_state(spec.ga, layout.n_genes, spec.seed))
    _, b = split(layout, population)
    tau = 1.0 / b[..., 2]
    ev = spec.evaluation
    assert tau.min() >= ev.dt_s and tau.max() <= ev.steps * ev.dt_s
    assert tau.min() < 0.05 and tau.max() > 10.0  # spread over the whole span
    # Linear encoding keeps the first edition's |b3| <= init_range, time constants >= 1 s.
    linear = genome_layout(ExperimentSpec().organiser)
    _, b_lin = split(linear, ask_spec(ExperimentSpec(), initial_state(spec.ga, linear.n_genes, 0)))
    assert np.abs(b_lin[..., 2]).max() <= 1.0


def test_seeded_hand_coded_organiser_is_kept_by_elitism():
    base = _spec(SECOND, steps=600, battery_life_s=6.0)
    layout = genome_layout(base.organiser)
    seed_genes = hand_coded_chromosome(layout)
    spec = ExperimentSpec.model_validate(
        {
            **base.model_dump(mode="json"),
            "ga": {"population_size": 6, "generations": 2, "initial_chromosomes": [seed_genes]},
        }
    )
    state = initial_state(spec.ga, layout.n_genes, spec.seed)
    generation0 = ask_spec(spec, state)
    assert generation0[0].tobytes() == seed_genes.tobytes()
    fitness = evaluate(spec, generation0, generation_seed(spec.seed, 0)).fitness
    assert int(np.argmax(fitness)) == 0  # the designer beats random organisers
    generation1 = ask_spec(spec, tell(spec.ga, state, generation0, fitness))
    assert generation1[0].tobytes() == seed_genes.tobytes()


@pytest.mark.parametrize("batch", [1, 5])
def test_results_under_the_search_options_do_not_depend_on_the_batch(batch):
    spec = _spec(SECOND)
    population = np.random.default_rng(2).uniform(
        -1, 1, (10, genome_layout(spec.organiser).n_genes)
    )
    whole = evaluate(spec, population, 5)
    for start in range(0, 10, batch):
        part = evaluate(spec, population[start : start + batch], 5)
        np.testing.assert_array_equal(part.copy_fitness, whole.copy_fitness[start : start + batch])


def test_manifold_slices_arbitrate_raw_states_as_the_kernel_does_under_scaling():
    spec = _spec(SECOND)
    layout = genome_layout(spec.organiser)
    genes = np.random.default_rng(4).uniform(-1, 1, layout.n_genes)
    trace = replay(spec, genes, 7)
    n = int((trace.active[0] >= 0).sum())
    z = np.concatenate(
        [trace.sensors[0, :n], trace.battery[0, :n, None], trace.abstract[0, :n]], axis=1
    )
    utilities, _ = arbitrate(layout, genes, z)
    np.testing.assert_allclose(utilities, trace.utilities[0, :n], rtol=1e-9, atol=1e-9)


def test_random_baseline_is_drawn_from_the_specs_gene_ranges():
    spec = ExperimentSpec.model_validate({"organiser": {"rate_encoding": "log"}})
    layout = genome_layout(spec.organiser)
    ranges = gene_ranges(spec)
    drawn = random_chromosomes(layout, spec.ga, 50, 1, ranges)
    assert np.all(drawn >= ranges.low) and np.all(drawn <= ranges.high)
    b3 = [g.index for g in layout.genes if g.b_index == 3]
    assert drawn[:, b3].min() < -3.0  # time constants out to T = 40 s, beyond linear's reach
    plain = ExperimentSpec()
    first_edition = random_chromosomes(layout, plain.ga, 50, 1)
    assert random_chromosomes(layout, plain.ga, 50, 1, gene_ranges(plain)).tobytes() == (
        first_edition.tobytes()
    )
