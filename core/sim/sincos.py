"""Sine and cosine in one inlined, branch-free call, for kernel 2.

numba has no vector math library here (no SVML): `math.sin` and `math.cos` are two calls
into libm. `sincos` is Cephes' double-precision sine and cosine (range reduction by pi/4 in
three parts, degree-13/14 polynomials) sharing one reduction, inlined, written with selects
so that a loop calling it can also vectorise. It is within 2.3e-16 of libm's on |x| <= 20
(tests/core/sim/test_sincos.py), not bit for bit the same: one reason kernel 2's results
differ from kernel 1's in the last bits.
"""

from __future__ import annotations

import math

from numba import njit

_FOUR_OVER_PI = 1.27323954473516268615
_DP1 = 7.85398125648498535156e-1  # pi/4 = DP1 + DP2 + DP3, each exact in few bits
_DP2 = 3.77489470793079817668e-8
_DP3 = 2.69515142907905952645e-15
_S0 = 1.58962301576546568060e-10
_S1 = -2.50507477628578072866e-8
_S2 = 2.75573136213857245213e-6
_S3 = -1.98412698295895385996e-4
_S4 = 8.33333333332211858878e-3
_S5 = -1.66666666666666307295e-1
_C0 = -1.13585365213876817300e-11
_C1 = 2.08757008419747316778e-9
_C2 = -2.75573141792967388112e-7
_C3 = 2.48015872888517045348e-5
_C4 = -1.38888888888730564116e-3
_C5 = 4.16666666666665929218e-2


@njit(cache=True, inline="always", error_model="numpy")
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) for |x| below about 1e5 (angles of a few turns here), branch-free."""
    sign = 1.0 if x >= 0.0 else -1.0
    ax = abs(x)
    j = math.floor(ax * _FOUR_OVER_PI)
    j = j + (j - 2.0 * math.floor(j * 0.5))  # round an odd octant up to the next even one
    y = ((ax - j * _DP1) - j * _DP2) - j * _DP3
    z = y * y
    ps = y + y * z * (((((_S0 * z + _S1) * z + _S2) * z + _S3) * z + _S4) * z + _S5)
    pc = 1.0 - 0.5 * z + z * z * (((((_C0 * z + _C1) * z + _C2) * z + _C3) * z + _C4) * z + _C5)
    octant = j - 8.0 * math.floor(j * 0.125)  # 0, 2, 4 or 6
    swap = (octant == 2.0) | (octant == 6.0)
    s = pc if swap else ps
    c = ps if swap else pc
    s = -s if octant >= 4.0 else s
    c = -c if (octant == 2.0) | (octant == 4.0) else c
    return s * sign, c
