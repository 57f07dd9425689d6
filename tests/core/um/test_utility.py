"""Numba kernels for eq. 8 (utilities) and eq. 9 (abstract variables)."""

import math

import numpy as np
import pytest

from core.um import (
    GenomeLayout,
    abstract_variable,
    evaluate_quadratic,
    evaluate_utilities,
    split,
    utilities_reference,
    utility_plan,
    write_abstract_variables,
)
from core.um.utility import LANES, evaluate_quadratic_lanes, quadratic_lanes

PAPER_QUARTET = ["B1.1", "B2.1", "B3.1", "B4.1"]


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_kernel_matches_numpy_reference(degree):
    rng = np.random.default_rng(degree)
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=degree)
    coefficients, _ = split(layout, rng.normal(size=layout.n_genes))
    z_batch = rng.uniform(-1.5, 1.5, size=(50, layout.n_variables))
    # Realistic states too: idle sensors and inactive behaviours are exactly zero.
    z_batch[25:] *= rng.random(size=(25, layout.n_variables)) < 0.3

    expected = utilities_reference(z_batch, layout.monomial_exponents, coefficients)
    out = np.full(layout.n_utilities, np.nan)
    plan = utility_plan(layout.monomial_vars)
    for z, want in zip(z_batch, expected, strict=True):
        evaluate_utilities(z, plan, coefficients, out)
        np.testing.assert_allclose(out, want, rtol=1e-12, atol=1e-12)


def test_kernel_computes_eq8_for_a_hand_made_polynomial():
    layout = GenomeLayout.build(["B1.1", "B3.1"], zero_utility="B3.1", n_sensors=1)
    # Monomials: 1, S0, E, x, S0^2, S0 E, S0 x, E^2, E x, x^2
    coefficients = np.array([[1.0, 2.0, 0.0, 0.0, 0.0, -3.0, 0.0, 0.5, 0.0, 4.0]])
    s0, e, x = 0.5, 0.8, -0.25
    out = np.zeros(1)

    evaluate_utilities(np.array([s0, e, x]), utility_plan(layout.monomial_vars), coefficients, out)

    assert out[0] == pytest.approx(1 + 2 * s0 - 3 * s0 * e + 0.5 * e**2 + 4 * x**2, abs=1e-15)


def test_abstract_variable_matches_eq9():
    assert abstract_variable(0.1, 0.5, 0.3, 0.0) == pytest.approx(0.6, abs=1e-15)
    assert abstract_variable(0.1, 0.5, 0.3, 2.0) == pytest.approx(0.1 + 0.5 * math.exp(-0.6))
    # |b3| is used: a negative rate still decays instead of blowing up.
    assert abstract_variable(0.1, 0.5, -0.3, 2.0) == abstract_variable(0.1, 0.5, 0.3, 2.0)
    assert abstract_variable(-1.0, 2.0, 0.0, 10.0) == pytest.approx(1.0, abs=1e-15)
    assert abstract_variable(0.25, 1.0, 4.0, 100.0) == pytest.approx(0.25, abs=1e-15)


def test_write_abstract_variables_zeroes_inactive_behaviours():
    b = np.array([[0.1, 0.5, 0.3], [1.0, -1.0, 2.0], [0.2, 0.2, 0.2]])
    z = np.full(6, 7.0)

    write_abstract_variables(b, 1, 0.5, z, 3)
    np.testing.assert_allclose(z, [7.0, 7.0, 7.0, 0.0, 1.0 - math.exp(-1.0), 0.0])

    write_abstract_variables(b, -1, 0.5, z, 3)
    np.testing.assert_array_equal(z[3:], 0.0)
    np.testing.assert_array_equal(z[:3], 7.0)


def test_reference_rejects_mismatched_shapes():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    with pytest.raises(ValueError, match="shapes do not fit"):
        utilities_reference(np.zeros((2, 11)), layout.monomial_exponents, np.zeros((3, 91)))


def _dense_utilities(z, monomial_vars, coefficients):
    """Every monomial in order as a left-to-right product, zero ones skipped: the sum that the
    sparse kernel must reproduce bit for bit."""
    out = np.zeros(coefficients.shape[0])
    for m, factors in enumerate(monomial_vars):
        value = 1.0
        for var in factors[factors >= 0]:
            value *= z[var]
        if value != 0.0:
            out += coefficients[:, m] * value
    return out


# (kernel, degree, seed, with underflowing products): the sparse kernel at every degree (its
# underflow has a test of its own below), the quadratic one at the degrees it serves.
KERNEL_CASES = [
    *[pytest.param(evaluate_utilities, d, 10 + d, False, id=f"sparse-{d}") for d in (1, 2, 3, 4)],
    *[pytest.param(evaluate_quadratic, d, 20 + d, True, id=f"quadratic-{d}") for d in (1, 2)],
]


@pytest.mark.parametrize(("kernel", "degree", "seed", "underflow"), KERNEL_CASES)
def test_utility_kernel_equals_the_dense_sum_bit_for_bit(kernel, degree, seed, underflow):
    rng = np.random.default_rng(seed)
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=degree)
    coefficients, _ = split(layout, rng.normal(size=layout.n_genes))
    plan = utility_plan(layout.monomial_vars)
    out = np.zeros(layout.n_utilities)
    for share in (0.0, 0.2, 0.5, 1.0):
        for _ in range(40):
            z = rng.uniform(-2.0, 2.0, size=layout.n_variables)
            z *= rng.random(size=layout.n_variables) < share
            if underflow:
                z[rng.random(size=layout.n_variables) < 0.1] = 1e-200  # products that underflow
            kernel(z, plan, coefficients, out)
            want = _dense_utilities(z, layout.monomial_vars, coefficients)
            np.testing.assert_array_equal(out, want)


def test_sparse_kernel_skips_products_that_underflow_like_the_dense_sum():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=3)
    coefficients = np.ones((layout.n_utilities, layout.n_monomials))
    z = np.zeros(layout.n_variables)
    z[[0, 3]] = 1e-200  # z0 * z3 underflows to 0, and so do its multiples
    z[8] = 0.5
    out = np.zeros(layout.n_utilities)

    evaluate_utilities(z, utility_plan(layout.monomial_vars), coefficients, out)

    np.testing.assert_array_equal(out, _dense_utilities(z, layout.monomial_vars, coefficients))


def test_plan_links_each_monomial_to_its_prefix_times_one_factor():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=3)
    children, _, _, top = utility_plan(layout.monomial_vars)
    assert top == 3
    factors = [tuple(int(v) for v in row if v >= 0) for row in layout.monomial_vars]
    linked = 0
    for parent, prefix in enumerate(factors):
        for var in range(layout.n_variables):
            child = children[parent, var]
            if len(prefix) < 3 and var >= (prefix[-1] if prefix else 0):
                assert factors[child] == (*prefix, var)
                linked += 1
            else:
                assert child == -1
    assert linked == layout.n_monomials - 1  # every monomial but the constant has one parent


def test_plan_refuses_monomials_out_of_graded_lexicographic_order():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=2)
    shuffled = np.ascontiguousarray(layout.monomial_vars[::-1])
    with pytest.raises(ValueError, match="constant monomial"):
        utility_plan(shuffled)
    swapped = np.ascontiguousarray(layout.monomial_vars.copy())
    swapped[[20, 60]] = swapped[[60, 20]]
    with pytest.raises(ValueError, match="graded lexicographic"):
        utility_plan(swapped)


@pytest.mark.parametrize(
    ("behaviours", "degree"),
    [
        (PAPER_QUARTET, 2),
        (PAPER_QUARTET, 1),
        (["B1.1", "B2.1"], 2),
        (["B1.1", "B1.2", "B2.1", "B4.1"], 2),
    ],
)
def test_lanes_kernel_equals_the_quadratic_kernel_bit_for_bit(behaviours, degree):
    # The rollout's fast path for up to LANES utilities must sum exactly what the general
    # degree-2 kernel sums, including products that underflow and a coefficient of -0.0.
    rng = np.random.default_rng(30 + degree + len(behaviours))
    layout = GenomeLayout.build(behaviours, zero_utility=None, degree=degree)
    assert 1 <= layout.n_utilities <= LANES
    coefficients, _ = split(layout, rng.normal(size=layout.n_genes))
    coefficients[:, 0] = -0.0
    plan = utility_plan(layout.monomial_vars)
    lanes = np.zeros((layout.n_monomials, LANES))
    quadratic_lanes(coefficients, lanes)
    want = np.zeros(layout.n_utilities)
    out = np.full(LANES, np.nan)
    checked = 0
    for share in (0.0, 0.2, 0.5, 1.0):
        for _ in range(40):
            z = rng.uniform(-2.0, 2.0, size=layout.n_variables)
            z *= rng.random(size=layout.n_variables) < share
            z[rng.random(size=layout.n_variables) < 0.1] = 1e-200
            evaluate_quadratic(z, plan, coefficients, want)
            evaluate_quadratic_lanes(z, plan, lanes, out)
            assert out[: layout.n_utilities].tobytes() == want.tobytes()
            checked += 1
    assert checked == 160
