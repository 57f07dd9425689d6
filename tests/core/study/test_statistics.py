"""The study's statistics on cases whose answers are known in closed form."""

from __future__ import annotations

import gc
import itertools
import math

import numpy as np
import pytest

from core.study import statistics as st


def rng(name: str = "t") -> np.random.Generator:
    return st.rng_for(7, name)


def test_identical_samples_show_no_difference() -> None:
    result = st.mann_whitney([3.0, 3.0, 3.0], [3.0, 3.0, 3.0], rng())
    assert result.p == pytest.approx(1.0)
    assert result.effect == 0.0 and result.a12 == 0.5


def test_fully_separated_samples_give_the_exact_mann_whitney_p() -> None:
    a, b = [6.0, 7.0, 8.0, 9.0, 10.0], [1.0, 2.0, 3.0, 4.0, 5.0]
    result = st.mann_whitney(a, b, rng())
    # One of C(10, 5) equally likely rank splits is this extreme, in either direction.
    assert result.method == "exact"
    assert result.p == pytest.approx(2 / math.comb(10, 5))
    assert result.statistic == 25.0 and result.a12 == 1.0 and result.effect == 1.0
    assert result.difference.estimate == pytest.approx(5.0)
    flipped = st.mann_whitney(b, a, rng())
    assert flipped.effect == -1.0 and flipped.p == pytest.approx(result.p)


def test_tied_samples_use_a_seeded_permutation_test() -> None:
    a, b = [1.0, 2.0, 2.0, 5.0], [2.0, 3.0, 4.0, 4.0]
    first, again = st.mann_whitney(a, b, rng("x")), st.mann_whitney(a, b, rng("x"))
    assert first.method == "permutation"
    assert first == again
    assert 0.0 < first.p <= 1.0


def test_signed_rank_of_all_positive_differences_is_exact() -> None:
    values = [10.0 + k for k in range(1, 11)]
    result = st.signed_rank(values, 10.0, rng())
    # All 10 signs positive: 1 of the 2^10 sign patterns, doubled for two sides.
    assert result.method == "exact"
    assert result.p == pytest.approx(2 / 2**10)
    assert result.statistic == 55.0 and result.effect == 1.0 and result.a12 == 1.0
    assert result.n_a == 10 and result.n_b == 1
    assert result.difference.estimate == pytest.approx(5.5)


def test_two_seeds_can_never_reach_significance_against_a_fixed_value() -> None:
    assert st.signed_rank([20.0, 30.0], 5.0, rng()).p == pytest.approx(0.5)


def test_signed_rank_of_a_sample_equal_to_the_reference_is_p_one() -> None:
    result = st.signed_rank([4.0, 4.0, 4.0], 4.0, rng())
    assert result.p == 1.0 and result.effect == 0.0 and result.a12 == 0.5


def test_holm_matches_its_step_down_definition() -> None:
    # Sorted: 0.01 * 3 = 0.03; 0.03 * 2 = 0.06; 0.04 * 1 = 0.04 -> raised to 0.06 (monotone).
    assert st.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert st.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert st.holm([]) == []


def test_holm_is_statsmodels_with_the_heap_frozen_while_it_collects(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from statsmodels.stats.multitest import multipletests

    draw = np.random.default_rng(3)
    cases = [[0.01, 0.04, 0.03], [0.5, 0.9], [0.02, 0.02, 0.02, 0.5], [1.0, 0.0, 1e-300]]
    cases += [list(draw.uniform(0, 1, n) ** 3) for n in (1, 2, 5, 16, 40)]
    want = [[float(v) for v in multipletests(c, alpha=st.ALPHA, method="holm")[1]] for c in cases]
    frozen_at_collect: list[int] = []
    collect = gc.collect
    monkeypatch.setattr(
        "gc.collect", lambda *a: frozen_at_collect.append(gc.get_freeze_count()) or collect(*a)
    )
    heap = len(gc.get_objects())
    for case, expected in zip(cases, want, strict=True):
        assert st.holm(case) == expected
    # statsmodels collected once per call, each time with (at least) the whole heap frozen
    assert len(frozen_at_collect) == len(cases) and min(frozen_at_collect) >= heap
    assert gc.get_freeze_count() == 0  # and the heap is unfrozen after


def test_bootstrap_interval_contains_the_mean_and_is_deterministic() -> None:
    values = list(np.random.default_rng(0).normal(10.0, 2.0, size=20))
    first = st.interval(values, rng("i"))
    assert first.estimate == pytest.approx(np.mean(values))
    assert first.low < first.estimate < first.high
    assert first.contains(first.estimate)
    assert st.interval(values, rng("i")) == first
    assert st.interval(values, rng("other")) != first


def test_bootstrap_interval_of_one_value_is_undefined() -> None:
    one = st.interval([3.0], rng())
    assert one.estimate == 3.0 and math.isnan(one.low) and math.isnan(one.high)


def test_a_sample_must_be_finite_and_non_empty() -> None:
    with pytest.raises(ValueError, match="finite"):
        st.interval([], rng())
    with pytest.raises(ValueError, match="finite"):
        st.mann_whitney([1.0, float("nan")], [2.0], rng())


def test_main_effects_recover_an_additive_factorial() -> None:
    # Factor 1 adds 10 (plus 0.1 or 0.3 by factor 3, so no two differences tie); factor 2's
    # paired differences are s = +0.01, -0.02, +0.03, -0.04: no effect beyond noise.
    s = {(1, 1): 0.01, (1, 2): -0.02, (2, 1): 0.03, (2, 2): -0.04}
    cells = {
        (a, b, c): (10.0 + (0.1 if c == 1 else 0.3)) * (a - 1) + s[(a, c)] * (b - 1)
        for a, b, c in itertools.product((1, 2), repeat=3)
    }
    effects = st.main_effects(cells, lambda name: st.rng_for(1, name))
    assert [e.factor for e in effects] == [1, 2, 3]
    first, second = effects[0], effects[1]
    assert first.pairs == 4
    assert first.effect.estimate == pytest.approx(
        np.mean([cells[(2, b, c)] - cells[(1, b, c)] for b in (1, 2) for c in (1, 2)])
    )
    assert first.effect.low > 5.0 and first.test.effect == 1.0
    assert first.test.p == pytest.approx(2 / 2**4)  # 4 positive paired differences, exact
    assert second.effect.estimate == pytest.approx(-0.005)
    assert second.test.effect == pytest.approx(-0.2) and second.test.p > 0.5


def test_main_effects_need_every_cell() -> None:
    with pytest.raises(ValueError, match="all 4 cells"):
        st.main_effects({(1, 1): 1.0, (1, 2): 2.0, (2, 1): 3.0}, lambda n: st.rng_for(1, n))


@pytest.mark.parametrize(("a", "b"), [([0.0], [0.0]), ([2.0], [1.0, 2.0, 3.0])])
def test_a_single_tied_value_is_reported_untestable_not_a_crash(
    a: list[float], b: list[float]
) -> None:
    # A budget with one seed per configuration (a smoke test of the study) compares samples
    # of one value; with ties scipy's permutation test refuses them. p = 1 claims nothing.
    result = st.mann_whitney(a, b, rng())
    assert result.method.startswith("untestable") and result.p == 1.0
    assert (result.n_a, result.n_b) == (len(a), len(b))
