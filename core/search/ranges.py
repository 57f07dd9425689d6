"""Each gene's initial interval under a spec: the GA draws from it and CMA-ES scales by it."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from core.evaluation.organiser import genome_layout
from core.ga import GeneRanges
from core.spec import ExperimentSpec
from core.um.encoding import log_rate_range


@lru_cache(maxsize=64)
def gene_ranges(spec: ExperimentSpec) -> GeneRanges:
    """Each gene's initial interval under `spec` (docs/MODEL.md, "Search options").

    Coefficients: [-ga.init_range, ga.init_range]. b1, b2 and a linear b3:
    [-a, a] with a = ga.abstract_init_range, or init_range when that is None. A log-encoded
    b3: [ln(1/T), ln(1/dt)], time constants from the evaluation's length T to one step."""
    layout = genome_layout(spec.organiser)
    ga, ev = spec.ga, spec.evaluation
    abstract = ga.init_range if ga.abstract_init_range is None else ga.abstract_init_range
    low = np.full(layout.n_genes, -ga.init_range)
    high = np.full(layout.n_genes, ga.init_range)
    log_rates = log_rate_range(ev.dt_s, max(ev.steps, 2) * ev.dt_s)
    for gene in layout.genes:
        if gene.kind != "abstract":
            continue
        if gene.b_index == 3 and layout.rate_encoding == "log":
            low[gene.index], high[gene.index] = log_rates
        else:
            low[gene.index], high[gene.index] = -abstract, abstract
    return GeneRanges(low, high)
