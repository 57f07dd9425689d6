"""Utility-manifold (UM) behavioural organiser: genome layout and utility evaluation."""

from core.um.genome import (
    BEHAVIOUR_CODES,
    MAX_DEGREE,
    MIN_DEGREE,
    N_ABSTRACT_CONSTANTS,
    GeneInfo,
    GenomeLayout,
    render_abstract_variables,
    render_utilities,
    split,
)
from core.um.utility import (
    abstract_variable,
    evaluate_quadratic,
    evaluate_utilities,
    utilities_reference,
    utility_plan,
    write_abstract_variables,
)

__all__ = [
    "BEHAVIOUR_CODES",
    "MAX_DEGREE",
    "MIN_DEGREE",
    "N_ABSTRACT_CONSTANTS",
    "GeneInfo",
    "GenomeLayout",
    "abstract_variable",
    "evaluate_quadratic",
    "evaluate_utilities",
    "render_abstract_variables",
    "render_utilities",
    "split",
    "utilities_reference",
    "utility_plan",
    "write_abstract_variables",
]
