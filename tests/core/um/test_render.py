"""Readable rendering of utility polynomials and abstract variables."""

import numpy as np
import pytest

from core.um import GenomeLayout, render_abstract_variables, render_utilities


@pytest.fixture
def tiny_layout():
    # Variables S0, E, x[B1.1]; degree 1 -> monomials 1, S0, E, x[B1.1]; 4 + 3 genes.
    return GenomeLayout.build(["B1.1", "B3.1"], zero_utility="B3.1", degree=1, n_sensors=1)


def test_render_shows_signed_terms(tiny_layout):
    chromosome = np.array([0.31, 0.2, -1.4, 0.001, 0.1, 0.5, -0.3])

    assert render_utilities(tiny_layout, chromosome) == {
        "B1.1": "U[B1.1] = 0.31 + 0.20 S0 - 1.40 E + 0.00 x[B1.1]",
        "B3.1": "U[B3.1] = 0",
    }
    assert render_utilities(tiny_layout, chromosome, min_abs=0.01)["B1.1"] == (
        "U[B1.1] = 0.31 + 0.20 S0 - 1.40 E"
    )
    assert render_abstract_variables(tiny_layout, chromosome) == {
        "B1.1": "x[B1.1] = 0.10 + 0.50 exp(-0.30 t)"
    }


def test_render_leading_negative_term_and_all_dropped(tiny_layout):
    chromosome = np.array([-0.5, 0.0, 0.0, 2.34, -0.1, -0.5, 0.3])

    assert render_utilities(tiny_layout, chromosome, precision=1, min_abs=0.05)["B1.1"] == (
        "U[B1.1] = -0.5 + 2.3 x[B1.1]"
    )
    assert render_utilities(tiny_layout, np.zeros(7), min_abs=0.05)["B1.1"] == "U[B1.1] = 0"
    assert render_abstract_variables(tiny_layout, chromosome)["B1.1"] == (
        "x[B1.1] = -0.10 - 0.50 exp(-0.30 t)"
    )


def test_render_names_degree_two_monomials():
    layout = GenomeLayout.build(["B1.1", "B2.1"], zero_utility="B2.1", n_sensors=1)
    chromosome = np.zeros(layout.n_genes)
    chromosome[layout.monomial_names.index("S0 E")] = -1.4
    chromosome[layout.monomial_names.index("E^2")] = 0.05

    assert render_utilities(layout, chromosome, min_abs=1e-9) == {
        "B1.1": "U[B1.1] = -1.40 S0 E + 0.05 E^2",
        "B2.1": "U[B2.1] = 0",
    }


def test_render_rejects_a_population(tiny_layout):
    with pytest.raises(ValueError, match="one chromosome"):
        render_utilities(tiny_layout, np.zeros((2, 7)))
