"""Small compiled linear algebra of the information room: the Cholesky factor and the
pivoted rank of a symmetric positive semi-definite matrix. Used by `fisher`, `posterior`,
`running_posterior` and `estimation.ml` (the damped normal equations).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def cholesky_in_place(a, p, floor) -> bool:
    """Cholesky factor a[:p, :p] = L L^T into the lower triangle of ``a``'s leading block, by
    dot products along rows; False (``a`` left partly factored) if a pivot is not above
    ``floor``. Inlined, it runs under its caller's floating-point flags."""
    for j in range(p):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > floor:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, p):
            acc = a[i, j]
            for k in range(j):
                acc -= a[i, k] * a[j, k]
            a[i, j] = acc / d
    return True


@njit(cache=True)
def pivoted_rank(a, tol) -> int:
    """Numerical rank of the symmetric positive semi-definite ``a`` (p, p) by Cholesky with
    diagonal pivoting: pivots above ``tol`` x the largest diagonal entry count (``a`` is
    overwritten)."""
    p = a.shape[0]
    top = 0.0
    for i in range(p):
        top = max(top, a[i, i])
    if not top > 0.0:
        return 0
    order = np.arange(p)
    for j in range(p):
        best, at = -1.0, j
        for i in range(j, p):
            d = a[order[i], order[i]]
            for k in range(j):
                d -= a[order[i], order[k]] ** 2
            if d > best:
                best, at = d, i
        if not best > tol * top:
            return j
        order[j], order[at] = order[at], order[j]
        pj = order[j]
        root = math.sqrt(best)
        a[pj, pj] = root
        for i in range(j + 1, p):
            pi = order[i]
            acc = a[pi, pj]
            for k in range(j):
                acc -= a[pi, order[k]] * a[pj, order[k]]
            a[pi, pj] = acc / root
            a[pj, pi] = a[pi, pj]
    return p
