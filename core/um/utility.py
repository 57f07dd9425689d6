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
def utility_plan(monomial_vars: IntArray) -> tuple[IntArray, IntArray, FloatArray, int]:
    """What `evaluate_utilities` needs besides z: (children, index scratch, value scratch,
    top degree).

    children[m, v] is the monomial m * z_v for v at least m's last factor, or -1 (v below it,
    or m already of the top degree). monomial_vars is `GenomeLayout.monomial_vars`, in its
    graded lexicographic order (needed: a monomial's prefix is found by a forward scan). The
    scratch arrays make a plan usable by one thread at a time.
    """
    n_mono = monomial_vars.shape[0]
    top = monomial_vars.shape[1]
    n_vars = 0
    for m in range(n_mono):
        for k in range(top):
            n_vars = max(n_vars, monomial_vars[m, k] + 1)
    if monomial_vars[0, 0] >= 0:
        raise ValueError("monomial_vars must start with the constant monomial")
    children = np.full((n_mono, n_vars), -1, dtype=np.int64)
    # parent_from[d]: where the scan for a degree-d monomial's parent (of degree d - 1) resumes.
    parent_from = np.zeros(top + 1, dtype=np.int64)
    for m in range(n_mono):
        degree = 0
        while degree < top and monomial_vars[m, degree] >= 0:
            degree += 1
        if degree == 0:
            continue
        p = parent_from[degree]
        while p < n_mono:
            same = monomial_vars[p, degree - 1] < 0
            for k in range(degree - 1):
                same = same and monomial_vars[p, k] == monomial_vars[m, k]
            if same:
                break
            p += 1
        if p == n_mono:
            raise ValueError("monomial_vars is not in GenomeLayout's graded lexicographic order")
        parent_from[degree] = p
        children[p, monomial_vars[m, degree - 1]] = m
    return children, np.zeros(n_vars + 2 * n_mono, dtype=np.int64), np.zeros(n_mono), top


@njit(cache=True, inline="always", error_model="numpy")
def _nonzero_variables(z: FloatArray, index: IntArray) -> int:
    """Write the indices of z's nonzero entries to index[:n], ascending; return n.

    Without a branch: which sensors read zero changes from step to step, so a branch on it
    is hard to predict (docs/PERFORMANCE.md, fifth try)."""
    n = 0
    for v in range(z.shape[0]):
        index[n] = v
        n += z[v] != 0.0
    return n


@njit(cache=True, error_model="numpy")
def evaluate_quadratic(
    z: FloatArray,
    plan: tuple[IntArray, IntArray, FloatArray, int],
    coefficients: FloatArray,
    out: FloatArray,
) -> None:
    """`evaluate_utilities` for plans of degree 1 or 2 (the paper's), without its frontier:
    the constant, the nonzero variables, then their nonzero pairwise products, each group in
    increasing m: the same products and sums. A separate kernel, not a branch of the other:
    numba's reference-count pruning gives up on the merged control flow and adds 12 NRT calls
    per robot-step (measured), so callers pick one by the plan's degree (plan[3])."""
    children, index, _, top = plan
    n_util = coefficients.shape[0]
    n_nonzero = _nonzero_variables(z, index)
    for u in range(n_util):
        out[u] = 0.0
        out[u] += coefficients[u, 0] * 1.0
    for a in range(n_nonzero):
        var = index[a]
        m = children[0, var]
        product = 1.0 * z[var]
        for u in range(n_util):
            out[u] += coefficients[u, m] * product
    for a in range(n_nonzero if top == 2 else 0):
        first = index[a]
        parent = children[0, first]
        factor = 1.0 * z[first]
        for b in range(a, n_nonzero):
            var = index[b]
            product = factor * z[var]
            if product != 0.0:
                m = children[parent, var]
                for u in range(n_util):
                    out[u] += coefficients[u, m] * product


LANES = 4  # utilities `evaluate_quadratic_lanes` evaluates at once


@njit(cache=True, error_model="numpy")
def quadratic_lanes(coefficients: FloatArray, lanes: FloatArray) -> None:
    """Write coefficients (n_util <= LANES, n_mono) transposed into lanes (n_mono, LANES),
    zero-padded: the layout `evaluate_quadratic_lanes` reads."""
    for m in range(lanes.shape[0]):
        for u in range(LANES):
            lanes[m, u] = coefficients[u, m] if u < coefficients.shape[0] else 0.0


@njit(cache=True, inline="always", error_model="numpy")
def evaluate_quadratic_lanes(
    z: FloatArray,
    plan: tuple[IntArray, IntArray, FloatArray, int],
    lanes: FloatArray,
    out: FloatArray,
) -> None:
    """`evaluate_quadratic` for at most LANES utilities, bit for bit: the same products and
    sums per utility, in LANES accumulators the compiler keeps in registers (it must assume
    that stores to out may change the coefficients, so the other kernel goes through memory
    at every term). lanes is from `quadratic_lanes`; out (at least LANES) gets every lane,
    the padding ones meaningless."""
    children, index, _, top = plan
    n_nonzero = _nonzero_variables(z, index)
    u0 = 0.0 + lanes[0, 0] * 1.0
    u1 = 0.0 + lanes[0, 1] * 1.0
    u2 = 0.0 + lanes[0, 2] * 1.0
    u3 = 0.0 + lanes[0, 3] * 1.0
    # Indices as unsigned integers: numba then adds no negative-index wraparound to each
    # access (four integer instructions per index, ~1/3 of this loop's).
    for a in range(n_nonzero):
        var = np.uint64(index[a])
        m = np.uint64(children[0, var])
        product = 1.0 * z[var]
        u0 += lanes[m, 0] * product
        u1 += lanes[m, 1] * product
        u2 += lanes[m, 2] * product
        u3 += lanes[m, 3] * product
    # The pairs a <= b in one loop, a by a as `evaluate_quadratic` sums them: with a loop
    # per a, every a's exit is a hard-to-predict branch (their lengths change each step);
    # measured no slower than the nested loops (docs/PERFORMANCE.md, fifth try).
    a = 0
    b = 0
    for _ in range(n_nonzero * (n_nonzero + 1) // 2 if top == 2 else 0):
        first = np.uint64(index[a])
        var = np.uint64(index[b])
        product = (1.0 * z[first]) * z[var]
        if product != 0.0:
            m = np.uint64(children[np.uint64(children[0, first]), var])
            u0 += lanes[m, 0] * product
            u1 += lanes[m, 1] * product
            u2 += lanes[m, 2] * product
            u3 += lanes[m, 3] * product
        b += 1
        row_done = b == n_nonzero
        a += row_done
        b = a if row_done else b
    out[0] = u0
    out[1] = u1
    out[2] = u2
    out[3] = u3


@njit(cache=True, error_model="numpy")
def evaluate_utilities(
    z: FloatArray,
    plan: tuple[IntArray, IntArray, FloatArray, int],
    coefficients: FloatArray,
    out: FloatArray,
) -> None:
    """Write U_u(z) = sum_m coefficients[u, m] * monomial_m(z) into out (n_util,).

    plan is `utility_plan(GenomeLayout.monomial_vars)`. Only monomials whose factors are all
    nonzero are visited (most are not: idle sensors and inactive behaviours give z_i = 0),
    grown degree by degree from the constant, each as its parent's value times one factor, in
    increasing m, so the sum is the dense one's bit for bit; skipping a zero monomial only
    differs from 0 * inf = nan. The visited monomials are kept in plan's index scratch (after
    the nonzero variables: each one's m, then where its factors start).
    """
    children, index, value, _ = plan
    n_util = coefficients.shape[0]
    n_vars = children.shape[1]
    n_mono = children.shape[0]
    n_nonzero = _nonzero_variables(z, index)
    mono = n_vars
    start = n_vars + n_mono
    for u in range(n_util):
        out[u] = 0.0
        out[u] += coefficients[u, 0] * 1.0
    index[mono] = 0
    index[start] = 0
    value[0] = 1.0
    lo = 0
    hi = 1
    while lo < hi:
        end = hi
        for e in range(lo, hi):
            parent = index[mono + e]
            for t in range(index[start + e], n_nonzero):
                var = index[t]
                m = children[parent, var]
                if m < 0:
                    break
                product = value[e] * z[var]
                if product != 0.0:
                    for u in range(n_util):
                        out[u] += coefficients[u, m] * product
                    index[mono + end] = m
                    index[start + end] = t
                    value[end] = product
                    end += 1
        lo = hi
        hi = end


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
