"""Genome layout of the utility-manifold (UM) organiser (paper Sect. V-C).

A chromosome is a flat float vector. For each behaviour that has a utility function (in the
order of the available list) it holds the polynomial coefficients in monomial order, then the
three constants b1, b2, b3 of that behaviour's abstract variable (eq. 9). `GenomeLayout` is the
single source of truth for that layout and its encoding (`core.um.encoding`: how b3 is
encoded, how the sensed variables are scaled); `split` and the renderers decode a chromosome
with it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from core.um.encoding import (
    RATE_ENCODINGS,
    VARIABLE_SCALINGS,
    check_choice,
    decode_rates,
    state_affine,
)

BEHAVIOUR_CODES: tuple[str, ...] = (
    "B1.1",
    "B1.2",
    "B2.1",
    "B2.2",
    "B2.3",
    "B3.1",
    "B3.2",
    "B4.1",
    "B4.2",
)
"""Every behaviour implementation the paper defines (Sect. IV)."""

MIN_DEGREE = 1
MAX_DEGREE = 4
N_ABSTRACT_CONSTANTS = 3
"""b1, b2, b3 of eq. 9."""

GeneKind = Literal["coefficient", "abstract"]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class GeneInfo:
    """Meaning of one gene: a polynomial coefficient or an abstract-variable constant."""

    index: int
    behaviour: str
    kind: GeneKind
    monomial: str | None
    """Monomial the coefficient multiplies ("1", "S0", "S0 E", "E^2"); None for b-constants."""
    b_index: int | None
    """1, 2 or 3 for b1, b2, b3 of eq. 9 (the paper's b_{i,j}); None for coefficients."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form of this gene."""
        return {
            "index": self.index,
            "behaviour": self.behaviour,
            "kind": self.kind,
            "monomial": self.monomial,
            "b_index": self.b_index,
        }


def _readonly(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    array.setflags(write=False)
    return array


def _monomial_name(factors: tuple[int, ...], variable_names: Sequence[str]) -> str:
    """Name a monomial from sorted factor indices: () -> "1", (0, 8) -> "S0 E", (8, 8) -> "E^2"."""
    if not factors:
        return "1"
    parts = []
    for var, group in itertools.groupby(factors):
        power = len(list(group))
        name = variable_names[var]
        parts.append(name if power == 1 else f"{name}^{power}")
    return " ".join(parts)


def _reject_string(behaviours: Sequence[str]) -> None:
    if isinstance(behaviours, str):
        raise ValueError(
            f"behaviours={behaviours!r} is a single string; pass a list of codes such as "
            '["B1.1", "B2.1", "B3.1", "B4.1"]'
        )


@dataclass(frozen=True)
class GenomeLayout:
    """Variables, monomials and gene map of a UM organiser for a list of available behaviours.

    Build it with `GenomeLayout.build(...)`; the constructor takes the same inputs and
    derives everything else. Two layouts are equal when their inputs are equal.
    """

    behaviours: tuple[str, ...]
    zero_utility: str | None
    degree: int = 2
    n_sensors: int = 8
    rate_encoding: str = "linear"
    """How gene b3 encodes |b3|: "linear" or "log" (see `core.um.encoding`)."""
    variable_scaling: str = "none"
    """Affine map of S0.., E before the polynomial: "none" or "normalised"."""

    utility_behaviours: tuple[str, ...] = field(init=False)
    """Behaviours with a utility function (all but `zero_utility`), in available order."""
    variable_names: tuple[str, ...] = field(init=False)
    """"S0".."S{n-1}", "E", then "x[<code>]" for each utility behaviour."""
    monomial_exponents: IntArray = field(init=False, compare=False, repr=False)
    """(n_monomials, n_variables): exponent of each variable in each monomial."""
    monomial_vars: IntArray = field(init=False, compare=False, repr=False)
    """(n_monomials, degree): variable index of each factor, sorted, padded with -1 at the end."""
    monomial_names: tuple[str, ...] = field(init=False, repr=False)
    n_monomials: int = field(init=False)
    genes_per_utility: int = field(init=False)
    n_genes: int = field(init=False)
    genes: tuple[GeneInfo, ...] = field(init=False, repr=False)
    """Gene index -> meaning; `genes[i].index == i`."""
    state_scale: FloatArray = field(init=False, compare=False, repr=False)
    """(n_sensors + 1,): the polynomial sees scale * z + offset for S0.., E."""
    state_offset: FloatArray = field(init=False, compare=False, repr=False)

    @classmethod
    def build(
        cls,
        behaviours: Sequence[str],
        zero_utility: str | None,
        degree: int = 2,
        n_sensors: int = 8,
        rate_encoding: str = "linear",
        variable_scaling: str = "none",
    ) -> GenomeLayout:
        """Validate the inputs and derive the layout; raises ValueError saying what to fix."""
        _reject_string(behaviours)
        return cls(
            tuple(behaviours), zero_utility, degree, n_sensors, rate_encoding, variable_scaling
        )

    def __post_init__(self) -> None:
        _reject_string(self.behaviours)
        object.__setattr__(self, "behaviours", tuple(self.behaviours))
        self._validate()
        utility = tuple(b for b in self.behaviours if b != self.zero_utility)
        names = (
            *(f"S{i}" for i in range(self.n_sensors)),
            "E",
            *(f"x[{b}]" for b in utility),
        )
        n_vars = len(names)
        # Graded lexicographic order: combinations_with_replacement yields, for each degree,
        # sorted index tuples in lexicographic order (z0^2, z0 z1, ..., z1^2, z1 z2, ...).
        factor_tuples = [
            combo
            for d in range(self.degree + 1)
            for combo in itertools.combinations_with_replacement(range(n_vars), d)
        ]
        n_mon = len(factor_tuples)
        exponents = np.zeros((n_mon, n_vars), dtype=np.int64)
        factors = np.full((n_mon, self.degree), -1, dtype=np.int64)
        for m, combo in enumerate(factor_tuples):
            for k, var in enumerate(combo):
                exponents[m, var] += 1
                factors[m, k] = var
        monomial_names = tuple(_monomial_name(c, names) for c in factor_tuples)

        per_utility = n_mon + N_ABSTRACT_CONSTANTS
        genes: list[GeneInfo] = []
        for behaviour in utility:
            for name in monomial_names:
                genes.append(GeneInfo(len(genes), behaviour, "coefficient", name, None))
            for j in range(1, N_ABSTRACT_CONSTANTS + 1):
                genes.append(GeneInfo(len(genes), behaviour, "abstract", None, j))

        scale, offset = state_affine(self.variable_scaling, self.n_sensors)
        derived: dict[str, Any] = {
            "state_scale": _readonly(scale),
            "state_offset": _readonly(offset),
            "utility_behaviours": utility,
            "variable_names": names,
            "monomial_exponents": _readonly(exponents),
            "monomial_vars": _readonly(factors),
            "monomial_names": monomial_names,
            "n_monomials": n_mon,
            "genes_per_utility": per_utility,
            "n_genes": per_utility * len(utility),
            "genes": tuple(genes),
        }
        for key, value in derived.items():
            object.__setattr__(self, key, value)

    def _validate(self) -> None:
        if not self.behaviours:
            raise ValueError(
                "behaviours is empty; list the available behaviours, e.g. "
                '["B1.1", "B2.1", "B3.1", "B4.1"]'
            )
        for code in self.behaviours:
            if code not in BEHAVIOUR_CODES:
                raise ValueError(
                    f"behaviours contains unknown code {code!r}; use codes from "
                    f"{', '.join(BEHAVIOUR_CODES)}"
                )
        duplicates = sorted({b for b in self.behaviours if self.behaviours.count(b) > 1})
        if duplicates:
            raise ValueError(
                f"behaviours lists {', '.join(duplicates)} more than once; "
                "list each available behaviour once"
            )
        if self.zero_utility is not None and self.zero_utility not in self.behaviours:
            raise ValueError(
                f"zero_utility={self.zero_utility!r} is not among the available behaviours "
                f"{list(self.behaviours)}; add it to behaviours or pick one of them (or None)"
            )
        if len(self.behaviours) == 1 and self.zero_utility is not None:
            raise ValueError(
                f"zero_utility={self.zero_utility!r} is the only available behaviour, "
                "so no utility function is left to evolve; add behaviours or set it to None"
            )
        if (
            isinstance(self.degree, bool)
            or not isinstance(self.degree, int)
            or not MIN_DEGREE <= self.degree <= MAX_DEGREE
        ):
            raise ValueError(
                f"degree={self.degree!r} is not an int in the supported range "
                f"{MIN_DEGREE}..{MAX_DEGREE}; the paper uses 2"
            )
        if isinstance(self.n_sensors, bool) or not isinstance(self.n_sensors, int):
            raise ValueError(f"n_sensors={self.n_sensors!r} must be an int; the Khepera has 8")
        if self.n_sensors < 0:
            raise ValueError(f"n_sensors={self.n_sensors} is negative; the Khepera has 8")
        check_choice("rate_encoding", self.rate_encoding, RATE_ENCODINGS)
        check_choice("variable_scaling", self.variable_scaling, VARIABLE_SCALINGS)

    @property
    def n_variables(self) -> int:
        """Length of the state vector z."""
        return len(self.variable_names)

    @property
    def n_utilities(self) -> int:
        """Number of behaviours with a utility function."""
        return len(self.utility_behaviours)

    @property
    def battery_index(self) -> int:
        """Index of E in the state vector."""
        return self.n_sensors

    @property
    def first_abstract_index(self) -> int:
        """Index of the first abstract variable in the state vector."""
        return self.n_sensors + 1

    def utility_slot(self, behaviour: str) -> int:
        """Position of `behaviour` among `utility_behaviours`, or -1 for the zero-utility one."""
        if behaviour == self.zero_utility:
            return -1
        if behaviour not in self.utility_behaviours:
            raise ValueError(
                f"behaviour {behaviour!r} is not available in this layout; "
                f"available: {list(self.behaviours)}"
            )
        return self.utility_behaviours.index(behaviour)

    def gene_slice(self, behaviour: str) -> slice:
        """Genes of one utility behaviour: its coefficients then b1, b2, b3."""
        slot = self.utility_slot(behaviour)
        if slot < 0:
            raise ValueError(
                f"behaviour {behaviour!r} is the zero-utility behaviour and has no genes"
            )
        start = slot * self.genes_per_utility
        return slice(start, start + self.genes_per_utility)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description of the layout, gene map included."""
        return {
            "behaviours": list(self.behaviours),
            "utility_behaviours": list(self.utility_behaviours),
            "zero_utility": self.zero_utility,
            "degree": self.degree,
            "n_sensors": self.n_sensors,
            "rate_encoding": self.rate_encoding,
            "variable_scaling": self.variable_scaling,
            "state_scale": self.state_scale.tolist(),
            "state_offset": self.state_offset.tolist(),
            "variables": list(self.variable_names),
            "monomials": list(self.monomial_names),
            "n_monomials": self.n_monomials,
            "genes_per_utility": self.genes_per_utility,
            "n_genes": self.n_genes,
            "genes": [gene.to_dict() for gene in self.genes],
        }


def split(layout: GenomeLayout, chromosome: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Decode a chromosome into (coefficients, b).

    `chromosome` has shape (..., n_genes); the result has shapes (..., n_util, n_monomials) and
    (..., n_util, 3), float64 and C-contiguous (ready for `evaluate_utilities`). b holds
    b1, b2 and the decoded b3 (`decode_rates` under the layout's rate encoding); the
    coefficients multiply the scaled state variables (`core.um.encoding.scale_states`).
    """
    genes = np.asarray(chromosome, dtype=np.float64)
    if genes.ndim == 0 or genes.shape[-1] != layout.n_genes:
        raise ValueError(
            f"chromosome has shape {genes.shape} but this layout needs {layout.n_genes} genes "
            f"on the last axis ({layout.n_utilities} utilities x {layout.genes_per_utility}); "
            "build it with the same behaviours, zero_utility and degree"
        )
    blocks = genes.reshape(*genes.shape[:-1], layout.n_utilities, layout.genes_per_utility)
    coefficients = np.ascontiguousarray(blocks[..., : layout.n_monomials])
    b = np.ascontiguousarray(blocks[..., layout.n_monomials :])
    if layout.rate_encoding != "linear":
        b = b.copy()  # never write into the caller's chromosome (a view when n_util == 1)
        b[..., 2] = decode_rates(b[..., 2], layout.rate_encoding)
    return coefficients, b


def _format_terms(terms: Sequence[tuple[float, str]], precision: int, min_abs: float) -> str:
    """Join (coefficient, monomial) pairs as "c0 + c1 m1 - c2 m2"; "1" is the constant."""
    pieces: list[str] = []
    for coef, monomial in terms:
        if abs(coef) < min_abs:
            continue
        magnitude = f"{abs(coef):.{precision}f}"
        body = magnitude if monomial == "1" else f"{magnitude} {monomial}"
        negative = coef < 0
        if not pieces:
            pieces.append(f"-{body}" if negative else body)
        else:
            pieces.append(f"- {body}" if negative else f"+ {body}")
    return " ".join(pieces) if pieces else "0"


def render_utilities(
    layout: GenomeLayout,
    chromosome: npt.ArrayLike,
    precision: int = 2,
    min_abs: float = 0.0,
) -> dict[str, str]:
    """Readable utility polynomials keyed by behaviour, in available order.

    e.g. "U[B1.1] = 0.31 + 0.20 S0 - 1.40 E x[B2.1]"; terms with |coefficient| < min_abs are
    left out; the zero-utility behaviour renders as "U[B3.1] = 0".
    """
    coefficients, _ = split(layout, chromosome)
    if coefficients.ndim != 2:
        raise ValueError(f"render_utilities takes one chromosome, got shape {np.shape(chromosome)}")
    rendered: dict[str, str] = {}
    for behaviour in layout.behaviours:
        slot = layout.utility_slot(behaviour)
        if slot < 0:
            rendered[behaviour] = f"U[{behaviour}] = 0"
            continue
        terms = list(zip(coefficients[slot].tolist(), layout.monomial_names, strict=True))
        rendered[behaviour] = f"U[{behaviour}] = {_format_terms(terms, precision, min_abs)}"
    return rendered


def render_abstract_variables(
    layout: GenomeLayout, chromosome: npt.ArrayLike, precision: int = 2
) -> dict[str, str]:
    """Eq. 9 for each utility behaviour, e.g. "x[B1.1] = 0.10 + 0.50 exp(-0.30 t)".

    t is the time in seconds since the behaviour became active; x is 0 while it is inactive.
    """
    _, b = split(layout, chromosome)
    if b.ndim != 2:
        raise ValueError(
            f"render_abstract_variables takes one chromosome, got shape {np.shape(chromosome)}"
        )
    rendered: dict[str, str] = {}
    for slot, behaviour in enumerate(layout.utility_behaviours):
        b1, b2, b3 = b[slot].tolist()
        decay = f"exp(-{abs(b3):.{precision}f} t)"
        body = _format_terms([(b1, "1"), (b2, decay)], precision, 0.0)
        rendered[behaviour] = f"x[{behaviour}] = {body}"
    return rendered
