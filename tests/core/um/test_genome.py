"""Genome layout of the UM organiser: variables, monomial order, gene map, validation."""

import itertools
import json
from math import comb

import numpy as np
import pytest

from core.um import GenomeLayout, split

PAPER_QUARTET = ["B1.1", "B2.1", "B3.1", "B4.1"]


def test_paper_quartet_has_91_monomials_and_94_genes_per_utility():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")

    assert layout.utility_behaviours == ("B1.1", "B2.1", "B4.1")
    assert layout.variable_names == (
        *(f"S{i}" for i in range(8)),
        "E",
        "x[B1.1]",
        "x[B2.1]",
        "x[B4.1]",
    )
    assert layout.n_variables == 12
    assert layout.n_monomials == comb(14, 2) == 91
    assert layout.genes_per_utility == 94
    assert layout.n_genes == 3 * 94 == 282
    assert layout.monomial_exponents.shape == (91, 12)
    assert layout.monomial_vars.shape == (91, 2)


def test_monomial_order_is_graded_lexicographic():
    small = GenomeLayout.build(["B1.1", "B3.1"], zero_utility="B3.1", n_sensors=1)
    assert small.monomial_names == (
        "1",
        "S0",
        "E",
        "x[B1.1]",
        "S0^2",
        "S0 E",
        "S0 x[B1.1]",
        "E^2",
        "E x[B1.1]",
        "x[B1.1]^2",
    )

    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=3)
    exps = layout.monomial_exponents
    degrees = exps.sum(axis=1)
    assert np.all(np.diff(degrees) >= 0), "monomials must be grouped by ascending degree"
    for d in range(4):
        rows = [tuple(r) for r in exps[degrees == d]]
        assert len(rows) == comb(12 + d - 1, d)
        # Graded lex with z0 > z1 > ...: exponent vectors strictly decrease lexicographically.
        assert rows == sorted(rows, reverse=True)
        assert len(set(rows)) == len(rows)


def test_monomial_vars_lists_the_factors_of_each_monomial():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=3)
    assert layout.monomial_vars.dtype == np.int64
    for m in range(layout.n_monomials):
        row = layout.monomial_vars[m]
        factors = row[row >= 0]
        assert np.all(row[len(factors) :] == -1), "padding must follow the factors"
        counts = np.bincount(factors, minlength=layout.n_variables)
        np.testing.assert_array_equal(counts, layout.monomial_exponents[m])
    assert layout.monomial_names[layout.n_monomials - 1] == "x[B4.1]^3"


def test_gene_map_names_every_gene_once():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    genes = layout.genes

    assert len(genes) == layout.n_genes
    assert [g.index for g in genes] == list(range(layout.n_genes))
    meanings = [(g.behaviour, g.kind, g.monomial, g.b_index) for g in genes]
    assert len(set(meanings)) == len(meanings)
    for behaviour in layout.utility_behaviours:
        own = genes[layout.gene_slice(behaviour)]
        assert all(g.behaviour == behaviour for g in own)
        coefficients = [g for g in own if g.kind == "coefficient"]
        assert [g.monomial for g in coefficients] == list(layout.monomial_names)
        assert all(g.b_index is None for g in coefficients)
        abstract = own[-3:]
        assert [(g.kind, g.monomial, g.b_index) for g in abstract] == [
            ("abstract", None, 1),
            ("abstract", None, 2),
            ("abstract", None, 3),
        ]
    assert not any(g.behaviour == "B3.1" for g in genes)


def test_to_dict_is_json_safe_and_matches_the_layout():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    described = json.loads(json.dumps(layout.to_dict()))

    assert described["n_genes"] == 282
    assert described["zero_utility"] == "B3.1"
    assert described["variables"] == list(layout.variable_names)
    assert described["monomials"][:3] == ["1", "S0", "S1"]
    assert described["genes"][94] == {
        "index": 94,
        "behaviour": "B2.1",
        "kind": "coefficient",
        "monomial": "1",
        "b_index": None,
    }


def test_no_zero_utility_gives_every_behaviour_a_utility():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility=None)

    assert layout.utility_behaviours == tuple(PAPER_QUARTET)
    assert layout.n_variables == 8 + 1 + 4
    assert layout.n_monomials == comb(15, 2) == 105
    assert layout.n_genes == 4 * 108
    assert [layout.utility_slot(b) for b in PAPER_QUARTET] == [0, 1, 2, 3]
    assert "x[B3.1]" in layout.variable_names


def test_layout_equality_uses_the_inputs_and_arrays_are_read_only():
    a = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    b = GenomeLayout.build(tuple(PAPER_QUARTET), zero_utility="B3.1")
    assert a == b
    assert hash(a) == hash(b)
    assert a != GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=3)
    with pytest.raises(ValueError):
        a.monomial_vars[0, 0] = 3


def test_layout_rejects_unknown_behaviour():
    with pytest.raises(ValueError, match=r"unknown code 'B5\.1'.*B1\.1"):
        GenomeLayout.build(["B1.1", "B5.1"], zero_utility=None)


def test_layout_rejects_duplicates():
    with pytest.raises(ValueError, match=r"B2\.1 more than once"):
        GenomeLayout.build(["B1.1", "B2.1", "B2.1"], zero_utility=None)


def test_layout_rejects_zero_utility_not_available():
    with pytest.raises(ValueError, match=r"zero_utility='B3\.2' is not among"):
        GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.2")


@pytest.mark.parametrize("degree", [0, 5, True, 2.0])
def test_layout_rejects_degree_out_of_range(degree):
    with pytest.raises(ValueError, match=r"degree=.* not an int in the supported range 1\.\.4"):
        GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1", degree=degree)


def test_layout_rejects_a_bare_string_and_an_empty_list():
    with pytest.raises(ValueError, match="single string"):
        GenomeLayout.build("B1.1", zero_utility=None)
    with pytest.raises(ValueError, match="empty"):
        GenomeLayout.build([], zero_utility=None)
    with pytest.raises(ValueError, match="only available behaviour"):
        GenomeLayout.build(["B3.1"], zero_utility="B3.1")


def test_split_returns_coefficients_then_b_constants_per_utility():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    chromosome = np.arange(layout.n_genes, dtype=np.float64)

    coefficients, b = split(layout, chromosome)

    assert coefficients.shape == (3, 91)
    assert b.shape == (3, 3)
    assert coefficients.flags.c_contiguous and b.flags.c_contiguous
    np.testing.assert_array_equal(coefficients[1], np.arange(94, 94 + 91))
    np.testing.assert_array_equal(b[2], [2 * 94 + 91, 2 * 94 + 92, 2 * 94 + 93])
    for gene in layout.genes:
        slot = layout.utility_slot(gene.behaviour)
        if gene.kind == "coefficient":
            m = layout.monomial_names.index(gene.monomial)
            assert coefficients[slot, m] == gene.index
        else:
            assert b[slot, gene.b_index - 1] == gene.index


def test_split_accepts_a_population_batch():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    population = np.random.default_rng(1).normal(size=(5, layout.n_genes))

    coefficients, b = split(layout, population)

    assert coefficients.shape == (5, 3, 91)
    assert b.shape == (5, 3, 3)
    for i, chromosome in enumerate(population):
        c_i, b_i = split(layout, chromosome)
        np.testing.assert_array_equal(coefficients[i], c_i)
        np.testing.assert_array_equal(b[i], b_i)


def test_split_rejects_wrong_length():
    layout = GenomeLayout.build(PAPER_QUARTET, zero_utility="B3.1")
    for bad in (np.zeros(281), np.zeros(3 * 95), np.float64(1.0)):
        with pytest.raises(ValueError, match="needs 282 genes"):
            split(layout, bad)


def test_every_degree_and_sensor_count_gives_the_binomial_monomial_count():
    for degree, n_sensors in itertools.product(range(1, 5), (0, 3, 8)):
        layout = GenomeLayout.build(
            PAPER_QUARTET, zero_utility="B3.1", degree=degree, n_sensors=n_sensors
        )
        n_vars = n_sensors + 1 + 3
        assert layout.n_monomials == comb(n_vars + degree, degree)
        assert layout.monomial_vars.shape == (layout.n_monomials, degree)
