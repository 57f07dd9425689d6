"""Utility-function and abstract-variable evaluation (paper eqs. 8 and 9).

The `@njit` kernels are meant to be called from the simulator's fused rollout loop, per robot
per step: scalar loops, no allocation, results written into preallocated arrays. They do not
check shapes; `GenomeLayout` and `split` produce arrays that fit. `utilities_reference` is a
plain numpy version for tests and offline analysis.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@njit(cache=True, error_model="numpy")
def abstract_variable(b1: float, b2: float, b3: float, t_s: float) -> float:
    """Eq. 9 while behaviour i is active: b1 + b2 * exp(-|b3| * t_s), t_s seconds since start.

    The caller sets x_i = 0 while the behaviour is inactive (see `write_abstract_variables`).
    """
    return b1 + b2 * math.exp(-abs(b3) * t_s)


@njit(cache=True, error_model="numpy")
def write_abstract_variables(
    b: FloatArray, active_slot: int, t_active_s: float, z: FloatArray, first_index: int
) -> None:
    """Fill z[first_index + u] for every utility behaviour u with its eq. 9 value.

    b is (n_util, 3); active_slot is the active behaviour's position among the utility
    behaviours, or -1 when the zero-utility behaviour is active (then every x is 0).
    """
    for u in range(b.shape[0]):
        if u == active_slot:
            z[first_index + u] = abstract_variable(b[u, 0], b[u, 1], b[u, 2], t_active_s)
        else:
            z[first_index + u] = 0.0


@njit(cache=True, error_model="numpy")
def evaluate_utilities(
    z: FloatArray, monomial_vars: IntArray, coefficients: FloatArray, out: FloatArray
) -> None:
    """Write U_u(z) = sum_m coefficients[u, m] * monomial_m(z) into out (n_util,).

    monomial_vars is `GenomeLayout.monomial_vars` (factor indices padded with -1). Each monomial
    is computed once and accumulated into every utility. Monomials that are exactly 0 are skipped
    (most are: idle sensors and inactive behaviours give z_i = 0); for finite coefficients this
    gives the same sum, it only differs from 0 * inf = nan.
    """
    n_util = coefficients.shape[0]
    max_factors = monomial_vars.shape[1]
    for u in range(n_util):
        out[u] = 0.0
    for m in range(monomial_vars.shape[0]):
        value = 1.0
        for k in range(max_factors):
            var = monomial_vars[m, k]
            if var < 0:
                break
            value *= z[var]
        if value != 0.0:
            for u in range(n_util):
                out[u] += coefficients[u, m] * value


def utilities_reference(
    z_batch: npt.ArrayLike, exponents: npt.ArrayLike, coefficients: npt.ArrayLike
) -> FloatArray:
    """Numpy reference: utilities (n_batch, n_util) for states z_batch (n_batch, n_variables).

    exponents is `GenomeLayout.monomial_exponents` (n_monomials, n_variables); coefficients is
    (n_util, n_monomials). A single state (n_variables,) gives (1, n_util).
    """
    z = np.atleast_2d(np.asarray(z_batch, dtype=np.float64))
    powers = np.asarray(exponents, dtype=np.int64)
    coef = np.asarray(coefficients, dtype=np.float64)
    if z.shape[1] != powers.shape[1] or coef.shape[1] != powers.shape[0]:
        raise ValueError(
            f"shapes do not fit: z_batch {z.shape}, exponents {powers.shape}, coefficients "
            f"{coef.shape}; need (n, n_variables), (n_monomials, n_variables), "
            "(n_util, n_monomials)"
        )
    monomials = np.prod(z[:, None, :] ** powers[None, :, :], axis=2)
    result: FloatArray = monomials @ coef.T
    return result
