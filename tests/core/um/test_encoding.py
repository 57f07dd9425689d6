"""Rate encoding of b3 and scaling of the state variables (core.um.encoding): one decoding,
and scaled polynomials that are the unscaled ones with the variables substituted."""

import math

import numpy as np
import pytest

from core.um import GenomeLayout, render_abstract_variables, split, utilities_reference
from core.um.encoding import (
    BATTERY_OFFSET,
    BATTERY_SCALE,
    LOG_RATE_LIMIT,
    SENSOR_SCALE,
    decode_rates,
    encode_natural,
    encode_rates,
    log_rate_range,
    scale_states,
    scaled_variable_legend,
    state_affine,
)

QUARTET = ["B1.1", "B2.1", "B3.1", "B4.1"]


def test_log_rates_decode_as_exp_and_encode_back():
    genes = np.array([-3.0, 0.0, 2.5])
    np.testing.assert_allclose(decode_rates(genes, "log"), np.exp(genes))
    np.testing.assert_allclose(encode_rates(np.exp(genes), "log"), genes)
    np.testing.assert_array_equal(decode_rates(genes, "linear"), genes)
    np.testing.assert_array_equal(encode_rates(genes, "linear"), genes)


def test_log_rates_stay_finite_for_any_gene_and_zero_encodes_to_the_slowest():
    rates = decode_rates(np.array([-1e6, 1e6]), "log")
    assert np.all(np.isfinite(rates)) and rates[0] > 0
    np.testing.assert_allclose(rates, np.exp([-LOG_RATE_LIMIT, LOG_RATE_LIMIT]))
    assert encode_rates(np.array([0.0]), "log")[0] == -LOG_RATE_LIMIT
    # |b3| * t at t = 0 is 0, never inf * 0 = nan.
    assert rates[1] * 0.0 == 0.0


def test_log_rate_range_spans_time_constants_from_one_step_to_the_evaluation():
    low, high = log_rate_range(0.02, 40.0)
    assert 1 / math.exp(low) == pytest.approx(40.0) and 1 / math.exp(high) == pytest.approx(0.02)
    with pytest.raises(ValueError):
        log_rate_range(0.02, 0.02)


def test_split_decodes_b3_under_log_encoding_and_leaves_the_chromosome_alone():
    for behaviours, zero in ((QUARTET, "B3.1"), (["B1.1", "B3.1"], "B3.1")):
        linear = GenomeLayout.build(behaviours, zero_utility=zero)
        log = GenomeLayout.build(behaviours, zero_utility=zero, rate_encoding="log")
        genes = np.random.default_rng(0).uniform(-2, 2, log.n_genes)
        before = genes.copy()
        coef_lin, b_lin = split(linear, genes)
        coef_log, b_log = split(log, genes)
        np.testing.assert_array_equal(genes, before)
        np.testing.assert_array_equal(coef_log, coef_lin)
        np.testing.assert_array_equal(b_log[:, :2], b_lin[:, :2])
        np.testing.assert_allclose(b_log[:, 2], np.exp(b_lin[:, 2]))


def test_renderer_shows_the_decoded_rate():
    layout = GenomeLayout.build(
        ["B1.1", "B3.1"], zero_utility="B3.1", degree=1, n_sensors=1, rate_encoding="log"
    )
    genes = np.array([0.0, 0.0, 0.0, 0.0, 0.1, 0.5, math.log(3.0)])
    assert render_abstract_variables(layout, genes) == {
        "B1.1": "x[B1.1] = 0.10 + 0.50 exp(-3.00 t)"
    }


def test_no_scaling_is_the_identity_and_normalised_uses_the_documented_constants():
    scale, offset = state_affine("none", 8)
    assert np.all(scale == 1.0) and np.all(offset == 0.0)
    scale, offset = state_affine("normalised", 8)
    np.testing.assert_array_equal(scale, [SENSOR_SCALE] * 8 + [BATTERY_SCALE])
    np.testing.assert_array_equal(offset, [0.0] * 8 + [BATTERY_OFFSET])
    layout = GenomeLayout.build(QUARTET, zero_utility="B3.1", variable_scaling="normalised")
    z = np.r_[np.full(8, 1 / 16), 0.75, 0.3, 0.0, 0.0]
    np.testing.assert_array_equal(scale_states(layout, z), np.r_[np.ones(8), 0.0, 0.3, 0.0, 0.0])


def test_encodings_are_part_of_the_layout_identity_and_its_map():
    plain = GenomeLayout.build(QUARTET, zero_utility="B3.1")
    scaled = GenomeLayout.build(QUARTET, zero_utility="B3.1", variable_scaling="normalised")
    logged = GenomeLayout.build(QUARTET, zero_utility="B3.1", rate_encoding="log")
    assert plain != scaled and plain != logged and plain.n_genes == scaled.n_genes
    assert scaled.to_dict()["variable_scaling"] == "normalised"
    assert logged.to_dict()["rate_encoding"] == "log"
    assert scaled.to_dict()["state_offset"][8] == BATTERY_OFFSET
    with pytest.raises(ValueError, match="variable_scaling='unit' is not one of"):
        GenomeLayout.build(QUARTET, zero_utility="B3.1", variable_scaling="unit")
    with pytest.raises(ValueError, match="rate_encoding='exp' is not one of"):
        GenomeLayout.build(QUARTET, zero_utility="B3.1", rate_encoding="exp")


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_scaled_polynomial_equals_the_raw_one_with_substituted_variables(degree):
    raw = GenomeLayout.build(QUARTET, zero_utility="B3.1", degree=degree)
    scaled = GenomeLayout.build(
        QUARTET, zero_utility="B3.1", degree=degree, variable_scaling="normalised"
    )
    rng = np.random.default_rng(degree)
    natural = rng.uniform(-1, 1, raw.n_genes)
    genes = encode_natural(scaled, natural)
    z = np.c_[rng.uniform(0, 0.3, (50, 8)), rng.uniform(0, 1, 50), rng.uniform(-1, 1, (50, 3))]
    want = utilities_reference(z, raw.monomial_exponents, split(raw, natural)[0])
    got = utilities_reference(
        scale_states(scaled, z), scaled.monomial_exponents, split(scaled, genes)[0]
    )
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    # The abstract constants are untouched by the variable scaling.
    np.testing.assert_array_equal(split(scaled, genes)[1], split(raw, natural)[1])


def test_encode_natural_writes_log_rates_that_decode_to_the_natural_ones():
    layout = GenomeLayout.build(QUARTET, zero_utility="B3.1", rate_encoding="log")
    natural = np.random.default_rng(5).uniform(-1, 1, layout.n_genes)
    raw = GenomeLayout.build(QUARTET, zero_utility="B3.1")
    np.testing.assert_allclose(
        split(layout, encode_natural(layout, natural))[1][:, 2],
        np.abs(split(raw, natural)[1][:, 2]),
    )


@pytest.mark.parametrize("scaling", ["none", "normalised"])
def test_the_scaled_variable_legend_says_what_the_polynomial_sees(scaling: str) -> None:
    layout = GenomeLayout.build(QUARTET, zero_utility="B3.1", variable_scaling=scaling)
    legend = scaled_variable_legend(layout)
    if scaling == "none":
        assert legend == {}  # every rendered name is the raw variable
        return
    raw = np.array([0.01 * (i + 1) for i in range(8)] + [0.8])
    seen = scale_states(layout, np.concatenate([raw, np.zeros(3)]))[:9]
    names = layout.variable_names[:9]
    assert list(legend) == list(names)
    for k, name in enumerate(names):  # each meaning, read as arithmetic of the raw values
        expression = legend[name].replace("·", "*")
        value = eval(expression, {}, dict(zip(names, raw.tolist(), strict=True)))
        assert value == pytest.approx(seen[k])
