"""Interval arithmetic and a branch-and-bound minimiser, for bounds that hold over a whole box.

An `Interval` is a pair of arrays ``lo <= hi``; every operation returns an interval that
contains every value the operation can take when its operands range over their intervals
(the natural interval extension). A function written with these operations therefore gives,
for a box of inputs, an enclosure of its values over the whole box, not a sample. The
enclosure is wider than the true range (each operand is treated as independent of the
others: the dependency effect), but the excess shrinks in proportion to the box width, which
`minimize_over_box` uses: it bisects boxes until the certified lower bound is within a
relative tolerance of the best value found at box centres.

Floating point: the endpoints are computed in round-to-nearest, not rounded outwards, so an
enclosure may miss the true range by a few units in the last place per operation. Callers
that certify a bound subtract a margin far above that (see `population.lambda_min`).

Only the operations the project's mass-property model needs are provided: ``+ - *``, division
by a positive interval, `square`, `cos`, `sin`, `sum` and `stack`, all broadcasting like numpy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np


class Interval:
    """An array of closed intervals [lo, hi] (same shape), with numpy-style broadcasting.

    ``__array_ufunc__ = None`` makes ``ndarray <op> Interval`` defer to the interval's
    reflected operation, so constants may be plain arrays or floats on either side.
    """

    __array_ufunc__ = None

    def __init__(self, lo, hi=None) -> None:
        lo = np.asarray(lo, dtype=float)
        hi = lo if hi is None else np.asarray(hi, dtype=float)
        lo, hi = np.broadcast_arrays(lo, hi)
        if np.any(lo > hi):
            raise ValueError("an interval needs lo <= hi")
        self.lo, self.hi = lo, hi

    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    @property
    def rad(self) -> np.ndarray:
        """Half-width (>= 0)."""
        return 0.5 * (self.hi - self.lo)

    def __getitem__(self, index) -> Interval:
        return Interval(self.lo[index], self.hi[index])

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __add__(self, other) -> Interval:
        other = as_interval(other)
        return Interval(self.lo + other.lo, self.hi + other.hi)

    __radd__ = __add__

    def __sub__(self, other) -> Interval:
        return self + (-as_interval(other))

    def __rsub__(self, other) -> Interval:
        return as_interval(other) + (-self)

    def __mul__(self, other) -> Interval:
        if not isinstance(other, Interval):
            other = np.asarray(other, dtype=float)
            a, b = self.lo * other, self.hi * other
            return Interval(np.minimum(a, b), np.maximum(a, b))
        products = (self.lo * other.lo, self.lo * other.hi, self.hi * other.lo, self.hi * other.hi)
        return Interval(
            np.minimum.reduce(np.broadcast_arrays(*products)),
            np.maximum.reduce(np.broadcast_arrays(*products)),
        )

    __rmul__ = __mul__

    def __truediv__(self, other) -> Interval:
        other = as_interval(other)
        if np.any(other.lo <= 0):
            raise ValueError("interval division needs a positive divisor")
        return self * Interval(1.0 / other.hi, 1.0 / other.lo)


def as_interval(value) -> Interval:
    """``value`` as an interval (a number or array becomes a degenerate interval)."""
    return value if isinstance(value, Interval) else Interval(value)


def square(x):
    """x^2, elementwise; for an interval the exact range (0 when it straddles 0)."""
    if not isinstance(x, Interval):
        return np.square(x)
    lo2, hi2 = x.lo**2, x.hi**2
    straddles = (x.lo < 0) & (x.hi > 0)
    lo = np.where(straddles, 0.0, np.minimum(lo2, hi2))
    return Interval(lo, np.maximum(lo2, hi2))


def cos(x):
    """cos x, elementwise; for an interval its exact range (the extrema inside included)."""
    if not isinstance(x, Interval):
        return np.cos(x)
    a, b = np.cos(x.lo), np.cos(x.hi)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    # cos has its maxima at 2 pi n and its minima at pi + 2 pi n.
    has_max = np.floor(x.hi / (2 * np.pi)) * 2 * np.pi >= x.lo
    has_min = np.floor((x.hi - np.pi) / (2 * np.pi)) * 2 * np.pi + np.pi >= x.lo
    return Interval(np.where(has_min, -1.0, lo), np.where(has_max, 1.0, hi))


def sin(x):
    """sin x = cos(x - pi/2), elementwise."""
    if not isinstance(x, Interval):
        return np.sin(x)
    return cos(x - 0.5 * np.pi)


def sum_(x, axis: int = -1):
    """Sum along ``axis`` (intervals add endpoint by endpoint)."""
    if not isinstance(x, Interval):
        return np.sum(x, axis=axis)
    return Interval(np.sum(x.lo, axis=axis), np.sum(x.hi, axis=axis))


def stack(items: Sequence, axis: int = -1):
    """`numpy.stack` of arrays, or of intervals if any item is one."""
    if not any(isinstance(item, Interval) for item in items):
        return np.stack(np.broadcast_arrays(*items), axis=axis)
    items = [as_interval(item) for item in items]
    los = np.broadcast_arrays(*[item.lo for item in items])
    his = np.broadcast_arrays(*[item.hi for item in items])
    return Interval(np.stack(los, axis=axis), np.stack(his, axis=axis))


def symmetric_lower_eigenvalue(centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """A lower bound of the smallest eigenvalue of every symmetric matrix A in the interval
    matrix [centre - radius, centre + radius] (..., n, n).

    A = C + E with |E_ij| <= R_ij, so by Weyl lambda_min(A) >= lambda_min(C) - ||E||_2, and
    ||E||_2 = rho(E) <= rho(|E|) <= rho(R) (Perron-Frobenius: the spectral radius of a
    non-negative matrix grows with its entries), with rho(R) the largest eigenvalue of R.
    """
    return np.linalg.eigvalsh(centre)[..., 0] - np.linalg.eigvalsh(radius)[..., -1]


@dataclass(frozen=True)
class BoxMinimum:
    """The result of `minimize_over_box`.

    Attributes:
        lower_bound: certified: f(x) >= lower_bound for every x in the box.
        best_value: the smallest f found at a box centre (so the minimum lies in
            [lower_bound, best_value]).
        best_point: where ``best_value`` was found.
        boxes_evaluated: how many boxes were bounded.
        converged: the tolerance was reached (else ``max_boxes`` stopped the search; the
            lower bound still holds, with a wider gap).
    """

    lower_bound: float
    best_value: float
    best_point: np.ndarray
    boxes_evaluated: int
    converged: bool


def minimize_over_box(
    bound: Callable[[np.ndarray, np.ndarray], np.ndarray],
    value: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    rel_tol: float = 1e-3,
    abs_tol: float = 0.0,
    max_boxes: int = 400_000,
    batch: int = 4096,
    stop_below: float | None = None,
) -> BoxMinimum:
    """Branch and bound: a certified lower bound of min f over the box [lo, hi] (d,).

    Args:
        bound: (box_lo (N, d), box_hi (N, d)) -> (N,) lower bounds of f over each box (must
            hold over the whole box, e.g. from interval arithmetic).
        value: points (N, d) -> f at those points (N,).
        rel_tol, abs_tol: stop when the bound is within max(rel_tol * |best value|, abs_tol)
            of the best value.
        max_boxes: stop after bounding about this many boxes (the bound still holds).
        batch: boxes bounded per call of ``bound``.
        stop_below: stop as soon as f is found below this (e.g. 0 when only the sign
            matters); the bound returned then still holds (converged is False).

    Each round bounds the open boxes, evaluates f at their centres, drops the boxes whose
    bound is at least the best value minus the tolerance (nothing in them can be lower by more
    than the tolerance) and bisects the others along their widest side, measured relative to
    the initial box. Every dropped box keeps its bound, so the returned lower bound is the
    smallest bound over all leaves (and the open boxes, if ``max_boxes`` stops the search):
    min f >= lower_bound.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    scale = np.where(hi > lo, hi - lo, 1.0)
    open_lo, open_hi = lo[None, :], hi[None, :]
    best_value, best_point = np.inf, 0.5 * (lo + hi)
    settled = np.inf  # the smallest bound among the dropped boxes
    evaluated = 0
    while open_lo.shape[0]:
        bounds, centres, values = _bound_boxes(bound, value, open_lo, open_hi, batch)
        evaluated += open_lo.shape[0]
        k = int(np.argmin(values))
        if values[k] < best_value:
            best_value, best_point = float(values[k]), centres[k].copy()
        tol = max(rel_tol * abs(best_value), abs_tol)
        done = bounds >= best_value - tol
        if np.any(done):
            settled = min(settled, float(np.min(bounds[done])))
        open_lo, open_hi = open_lo[~done], open_hi[~done]
        if not open_lo.shape[0]:
            break
        if evaluated > max_boxes or (stop_below is not None and best_value < stop_below):
            lower = min(settled, float(np.min(bounds[~done])), best_value)
            return BoxMinimum(lower, best_value, best_point, evaluated, False)
        open_lo, open_hi = _bisect(open_lo, open_hi, scale)
    return BoxMinimum(min(settled, best_value), best_value, best_point, evaluated, True)


def _bound_boxes(bound, value, open_lo, open_hi, batch: int):
    """(the bounds of f over the boxes (N,), their centres (N, d), f there (N,)), ``batch``
    boxes per call."""
    bounds = np.concatenate(
        [
            bound(open_lo[i : i + batch], open_hi[i : i + batch])
            for i in range(0, open_lo.shape[0], batch)
        ]
    )
    centres = 0.5 * (open_lo + open_hi)
    values = np.concatenate(
        [value(centres[i : i + batch]) for i in range(0, centres.shape[0], batch)]
    )
    return bounds, centres, values


def _bisect(open_lo, open_hi, scale):
    """Each box (N, d) halved along its widest side relative to ``scale`` (d,): the lower
    halves, then the upper ones."""
    side = np.argmax((open_hi - open_lo) / scale, axis=1)
    rows = np.arange(open_lo.shape[0])
    middle = 0.5 * (open_lo[rows, side] + open_hi[rows, side])
    left_hi, right_lo = open_hi.copy(), open_lo.copy()
    left_hi[rows, side] = middle
    right_lo[rows, side] = middle
    return np.concatenate([open_lo, right_lo]), np.concatenate([left_hi, open_hi])
