"""The environment streams (training, tuning, selection, validation, broad validation) never
mix."""

from __future__ import annotations

import itertools

import numpy as np

from core import rng
from core.study import environments as env
from core.study.budgets import budget_for
from core.study.plan import BUDGETS, study_plan
from core.study.runs import every_run
from core.study.validation import validation_environments
from core.study.validation import validation_seeds as first_edition_validation_seeds


def test_each_stream_has_a_purpose_tag_of_its_own_unlike_every_other_stream_of_umevo() -> None:
    tags = list(env.STREAM_TAGS.values())
    assert len(set(tags)) == len(tags)
    others = {rng.STREAM_ENVIRONMENT, rng.STREAM_ROBOT, rng.STREAM_BASELINE, rng.STREAM_STARTS}
    assert not others & {
        env.STREAM_TAGS["tuning"],
        env.STREAM_TAGS["selection"],
        env.STREAM_TAGS["broad_validation"],
    }


def test_seeds_of_different_streams_come_from_different_seed_sequence_inputs() -> None:
    # Structural: the spawn key's first word is the stream's tag, so for any entropies and
    # indices two streams never feed SeedSequence the same (entropy, spawn_key).
    for a, b in itertools.combinations(env.STREAM_TAGS, 2):
        ka = np.random.SeedSequence(entropy=env.STUDY_SEED, spawn_key=(env.STREAM_TAGS[a], 3))
        kb = np.random.SeedSequence(entropy=env.STUDY_SEED, spawn_key=(env.STREAM_TAGS[b], 3))
        assert ka.spawn_key[0] != kb.spawn_key[0]
        assert env.environment_seed(a, env.STUDY_SEED, 3) != env.environment_seed(b, 7, 3)


def test_training_and_validation_are_drawn_exactly_as_in_the_first_edition() -> None:
    assert env.training_seeds(4, 3) == [rng.generation_seed(4, g) for g in range(3)]
    assert env.validation_seeds(5) == first_edition_validation_seeds(env.STUDY_SEED, 5)
    assert env.stream_seeds("validation", 5) == env.validation_seeds(5)


def test_no_seed_of_one_stream_equals_a_seed_of_another_over_the_full_study() -> None:
    runs = study_plan(BUDGETS["full"])
    run_seeds = {r.seed for r in runs}
    assert max(run_seeds) <= env.MAX_RUN_SEED < env.tuning_run_seed(0)
    generations = max(r.spec.ga.generations for r in runs)
    training = {s for seed in run_seeds for s in env.training_seeds(seed, generations)}
    tuning_runs = {s for k in range(64) for s in env.training_seeds(env.tuning_run_seed(k), 300)}
    streams = {
        "training": training,
        "tuning-runs' training": tuning_runs,
        "tuning": set(env.tuning_seeds(500)),
        "selection": set(env.selection_seeds(500)),
        "validation": set(env.validation_seeds(500)),
        "broad validation": set(env.broad_validation_seeds(500)),
    }
    for (name_a, a), (name_b, b) in itertools.combinations(streams.items(), 2):
        assert not a & b, f"{name_a} and {name_b} share an environment"
    assert all(0 <= s < 2**63 for s in set().union(*streams.values()))
    assert len(streams["tuning"]) == 500  # no repeats within a stream either
    assert len(streams["broad validation"]) == 500


def test_the_broad_validation_shares_no_episode_with_any_earlier_editions_validation() -> None:
    # The first and second editions validated on VAL episodes 0..19 (full) and 0..7
    # (reduced); the third edition's broad validation draws from a stream of its own.
    earlier = set(first_edition_validation_seeds(env.STUDY_SEED, 1000))
    broad = env.broad_validation_seeds(1000)
    assert not earlier & set(broad)
    assert broad[:50] == env.stream_seeds("broad_validation", 50)


def test_the_third_editions_streams_never_collide_over_its_full_budget() -> None:
    # Every run of the full third edition (basic, generality, scaling, seeded, GA and CMA-ES),
    # each over its own generations, against tuning, selection, the earlier validation and
    # the broader validation it reports on (and the oracle's, deaths' and baselines' episodes
    # are prefixes of these).
    budget = budget_for("full", 3)
    runs = every_run(budget, None, None)
    study = [r for r in runs if r.group != "tuning"]
    tuning_runs = [r for r in runs if r.group == "tuning"]
    assert max(r.seed for r in study) <= env.MAX_RUN_SEED < min(r.seed for r in tuning_runs)
    training: set[int] = set()
    for seed in {r.seed for r in runs}:
        generations = max(r.spec.ga.generations for r in runs if r.seed == seed)
        training |= set(env.training_seeds(seed, generations))
    episodes = max(budget.validation_episodes, budget.deaths_episodes, budget.oracle_episodes)
    streams = {
        "training": training,
        "tuning": set(env.tuning_seeds(1000)),
        "selection": set(env.selection_seeds(1000)),
        "validation": set(env.validation_seeds(1000)),
        "broad validation": set(env.broad_validation_seeds(1000)),
    }
    for (name_a, a), (name_b, b) in itertools.combinations(streams.items(), 2):
        assert not a & b, f"{name_a} and {name_b} share an environment"
    assert episodes <= 1000 and len(streams["broad validation"]) == 1000


def test_the_third_edition_reports_every_validation_on_the_broader_validation() -> None:
    third = validation_environments(3, 50)
    assert third.broad and third.seeds == env.broad_validation_seeds(50)
    spec = study_plan(budget_for("full", 3))[0].spec
    assert spec.evaluation.start_poses != "drawn"
    assert third.spec(spec).evaluation.start_poses == "drawn"
    assert third.describe()["stream"] == "broad_validation"
    earlier = validation_environments(2, 20)  # the first and second editions: unchanged
    assert not earlier.broad and earlier.seeds == env.validation_seeds(20)
    assert earlier.spec(spec) is spec
