"""How a chromosome's genes become what the kernel uses (docs/MODEL.md, "Search options").

Two choices of the organiser spec change the GA's search metric, never the function class:

- `rate_encoding`: gene b3 is |b3| itself ("linear", the first edition) or its logarithm
  ("log": |b3| = exp(g), so time constants are searched on a log scale). `decode_rates` is the
  one decoding; `split` applies it, so the kernel and the renderers agree.
- `variable_scaling`: before the polynomial, each sensed variable z_i (S0..S7, E) is replaced
  by scale_i * z_i + offset_i ("none": scale 1, offset 0). Abstract variables are never scaled
  (they are 0 while their behaviour is inactive, and b1, b2 already set their scale).

`encode_natural` turns an organiser written in natural terms (coefficients of the raw
variables, linear |b3|) into the genes of any layout, so the hand-coded organiser can seed or
be compared under every encoding.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Literal

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from core.um.genome import GenomeLayout

FloatArray = npt.NDArray[np.float64]

RateEncoding = Literal["linear", "log"]
VariableScaling = Literal["none", "normalised"]
RATE_ENCODINGS: tuple[str, ...] = ("linear", "log")
VARIABLE_SCALINGS: tuple[str, ...] = ("none", "normalised")

#: Under "log", genes are clipped to [-LOG_RATE_LIMIT, LOG_RATE_LIMIT] before exp: |b3| stays
#: finite (so |b3| * t is never inf * 0 = NaN) and spans 4e-18 .. 2e17 per second, beyond what
#: any evaluation of at most 10^5 steps of >= 1 ms can tell apart from 0 or infinity.
LOG_RATE_LIMIT = 40.0

#: "normalised": every IR reading is multiplied by SENSOR_SCALE (readings of 1/16 become 1).
#: Measured on the hand-coded organiser (docs/MODEL.md, "Search options"): avoidance starts at
#: a largest single reading of 0.03-0.09 and a front sum of 0.05-0.13.
SENSOR_SCALE = 16.0
#: "normalised": E becomes BATTERY_SCALE * E + BATTERY_OFFSET = (E - 0.75) * 4: a full battery
#: is 1, half is -1, the hand-coded rule's thresholds 0.25 and 0.9 are -2 and 0.6.
BATTERY_SCALE = 4.0
BATTERY_OFFSET = -3.0


def check_choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not one of {list(allowed)}; pick one of them")


def decode_rates(genes: npt.ArrayLike, encoding: str) -> FloatArray:
    """The b3 values (used as |b3|, per second) that genes of `encoding` stand for."""
    g = np.asarray(genes, dtype=np.float64)
    if encoding == "linear":
        return g.copy()
    check_choice("rate_encoding", encoding, RATE_ENCODINGS)
    result: FloatArray = np.exp(np.clip(g, -LOG_RATE_LIMIT, LOG_RATE_LIMIT))
    return result


def encode_rates(rates: npt.ArrayLike, encoding: str) -> FloatArray:
    """Genes of `encoding` for rates |b3| (inverse of `decode_rates`; under "log" a rate
    below exp(-LOG_RATE_LIMIT), 0 included, becomes the smallest encodable one)."""
    r = np.abs(np.asarray(rates, dtype=np.float64))
    if encoding == "linear":
        return np.asarray(rates, dtype=np.float64).copy()
    check_choice("rate_encoding", encoding, RATE_ENCODINGS)
    floor = math.exp(-LOG_RATE_LIMIT)
    result: FloatArray = np.clip(np.log(np.maximum(r, floor)), -LOG_RATE_LIMIT, LOG_RATE_LIMIT)
    return result


def log_rate_range(dt_s: float, duration_s: float) -> tuple[float, float]:
    """Initial interval of a log-encoded b3: time constants from the evaluation's length T
    down to one step dt, i.e. |b3| in [1/T, 1/dt]."""
    if not 0 < dt_s < duration_s:
        raise ValueError(f"need 0 < dt_s={dt_s} < duration_s={duration_s}")
    return math.log(1.0 / duration_s), math.log(1.0 / dt_s)


def state_affine(scaling: str, n_sensors: int) -> tuple[FloatArray, FloatArray]:
    """(scale, offset), each (n_sensors + 1,): z_i -> scale_i * z_i + offset_i for S0.. and E."""
    check_choice("variable_scaling", scaling, VARIABLE_SCALINGS)
    scale = np.ones(n_sensors + 1)
    offset = np.zeros(n_sensors + 1)
    if scaling == "normalised":
        scale[:n_sensors] = SENSOR_SCALE
        scale[n_sensors] = BATTERY_SCALE
        offset[n_sensors] = BATTERY_OFFSET
    return scale, offset


def scaled_variable_legend(layout: GenomeLayout) -> dict[str, str]:
    """What each scaled variable's name stands for in the layout's rendered polynomials, e.g.
    {"S0": "16·S0", "E": "4·E - 3"}; empty under "none", where every name is the raw variable."""
    if layout.variable_scaling == "none":
        return {}
    legend = {}
    names = layout.variable_names[: layout.n_sensors + 1]
    for name, scale, offset in zip(names, layout.state_scale, layout.state_offset, strict=True):
        term = name if scale == 1.0 else f"{scale:g}·{name}"
        legend[name] = (
            term if offset == 0.0 else f"{term} {'+' if offset > 0 else '-'} {abs(offset):g}"
        )
    return legend


def scale_states(layout: GenomeLayout, z_raw: npt.ArrayLike) -> FloatArray:
    """States (..., n_variables) as the polynomial sees them: the layout's affine map on the
    sensed variables, computed as the kernel computes it (one multiply, one add)."""
    z = np.array(z_raw, dtype=np.float64, copy=True)
    if layout.variable_scaling == "none":
        return z
    k = layout.n_sensors + 1
    z[..., :k] = z[..., :k] * layout.state_scale + layout.state_offset
    return z


def encode_natural(layout: GenomeLayout, natural: npt.ArrayLike) -> FloatArray:
    """Genes of `layout` for an organiser written as a first-edition chromosome of the same
    behaviours and degree: coefficients of the raw variables, linear b3.

    Each raw variable is z = (z' - offset) / scale in the scaled ones z', so every monomial
    expands into monomials of no higher degree; the result computes the same utilities up to
    rounding (exactly when the products involved are exact, as with powers of two)."""
    genes = np.array(natural, dtype=np.float64, copy=True)
    if genes.shape != (layout.n_genes,):
        raise ValueError(f"natural chromosome has shape {genes.shape}, need ({layout.n_genes},)")
    blocks = genes.reshape(layout.n_utilities, layout.genes_per_utility)
    if layout.variable_scaling != "none":
        blocks[:, : layout.n_monomials] = _substitute(layout, blocks[:, : layout.n_monomials])
    blocks[:, -1] = encode_rates(blocks[:, -1], layout.rate_encoding)
    return blocks.reshape(layout.n_genes)


def _substitute(layout: GenomeLayout, coefficients: FloatArray) -> FloatArray:
    """Coefficients over scaled variables with the same polynomials as `coefficients` over raw."""
    n_scaled = layout.n_sensors + 1
    slope = np.ones(layout.n_variables)  # raw z_v = slope_v * z'_v + shift_v
    shift = np.zeros(layout.n_variables)
    slope[:n_scaled] = 1.0 / layout.state_scale
    shift[:n_scaled] = -layout.state_offset / layout.state_scale
    index = {tuple(int(v) for v in row if v >= 0): m for m, row in enumerate(layout.monomial_vars)}
    out = np.zeros_like(coefficients)
    for m, row in enumerate(layout.monomial_vars):
        factors = [int(v) for v in row if v >= 0]
        # Expand prod_k (slope z'_k + shift): each factor contributes z'_k or its shift.
        for keep in itertools.product((True, False), repeat=len(factors)):
            weight = 1.0
            kept = []
            for var, k in zip(factors, keep, strict=True):
                if k:
                    weight *= slope[var]
                    kept.append(var)
                else:
                    weight *= shift[var]
            if weight != 0.0:
                out[:, index[tuple(sorted(kept))]] += coefficients[:, m] * weight
    return out
