"""The dominant terms of an organiser's utility polynomials: each polynomial with only its
largest coefficients, the few terms that decide which behaviour runs. A degree-3 polynomial
over 12 variables has 455 terms (91 at degree 2); nobody reads them all. `umevo run`,
`umevo results` and the dashboard (``GET /experiments/{id}/best``) show these."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from core.um.genome import GenomeLayout, render_utilities

#: How many terms of each utility polynomial are shown (ties at the smallest one are kept).
DOMINANT_TERMS = 6


def dominant_utilities(
    layout: GenomeLayout,
    chromosome: npt.ArrayLike,
    terms: int = DOMINANT_TERMS,
    precision: int = 2,
) -> dict[str, str]:
    """Each utility behaviour's polynomial with only its ``terms`` largest |coefficients|,
    keyed by behaviour in utility order (the zero-utility behaviour has none)."""
    genes = np.asarray(chromosome, dtype=np.float64)
    rendered: dict[str, str] = {}
    for code in layout.utility_behaviours:
        coefficients = np.abs(genes[layout.gene_slice(code)][: layout.n_monomials])
        threshold = float(np.sort(coefficients)[-min(terms, len(coefficients))])
        rendered[code] = render_utilities(layout, genes, precision=precision, min_abs=threshold)[
            code
        ]
    return rendered
