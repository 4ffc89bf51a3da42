import numpy as np
import pytest

from massprops_env.core.world import intervals as iv
from massprops_env.core.world.intervals import (
    Interval,
    minimize_over_box,
    symmetric_lower_eigenvalue,
)

RNG = np.random.default_rng(0)


def _random_interval(n: int, scale: float = 3.0) -> Interval:
    a, b = RNG.uniform(-scale, scale, (2, n))
    return Interval(np.minimum(a, b), np.maximum(a, b))


def _points(x: Interval, k: int = 200) -> np.ndarray:
    """k points inside each interval, endpoints included (k, n)."""
    t = np.concatenate([[0.0, 1.0], RNG.uniform(size=k - 2)])[:, None]
    return x.lo + t * (x.hi - x.lo)


@pytest.mark.parametrize(
    ("function", "reference"),
    [
        (lambda x, y: x + y, np.add),
        (lambda x, y: x - y, np.subtract),
        (lambda x, y: x * y, np.multiply),
        (lambda x, y: 2.0 - x * 3.0 + y, lambda x, y: 2.0 - x * 3.0 + y),
        (lambda x, y: np.array(0.5) * x - y * np.array(1.5), lambda x, y: 0.5 * x - 1.5 * y),
        (lambda x, y: iv.square(x) + iv.cos(y), lambda x, y: x**2 + np.cos(y)),
        (lambda x, y: iv.sin(x * y), lambda x, y: np.sin(x * y)),
    ],
)
def test_every_operation_encloses_every_value(function, reference):
    x, y = _random_interval(500), _random_interval(500)
    enclosure = function(x, y)
    values = reference(_points(x), _points(y))
    assert np.all(values >= enclosure.lo - 1e-12) and np.all(values <= enclosure.hi + 1e-12)


def test_division_encloses_and_needs_a_positive_divisor():
    x = _random_interval(300)
    d = Interval(RNG.uniform(0.5, 1.0, 300), RNG.uniform(1.0, 2.0, 300))
    q = x / d
    values = _points(x) / _points(d)
    assert np.all(values >= q.lo - 1e-12) and np.all(values <= q.hi + 1e-12)
    with pytest.raises(ValueError, match="positive divisor"):
        x / Interval(-1.0, 1.0)


def test_the_ranges_of_square_and_cos_are_exact():
    # Straddling zero, square's range starts at 0; cos over [-1, 4] reaches both extrema.
    sq = iv.square(Interval(-2.0, 1.0))
    assert (sq.lo, sq.hi) == (0.0, 4.0)
    c = iv.cos(Interval(-1.0, 4.0))
    assert (c.lo, c.hi) == (-1.0, 1.0)
    c = iv.cos(Interval(0.2, 0.5))
    assert c.lo == pytest.approx(np.cos(0.5)) and c.hi == pytest.approx(np.cos(0.2))


def test_stack_and_sum_keep_endpoints():
    a, b = Interval([0.0, 1.0], [1.0, 2.0]), np.array([3.0, 4.0])
    s = iv.stack([a, b])
    assert s.shape == (2, 2)
    total = iv.sum_(s)
    np.testing.assert_array_equal(total.lo, [3.0, 5.0])
    np.testing.assert_array_equal(total.hi, [4.0, 6.0])


def test_the_eigenvalue_bound_holds_for_every_matrix_in_the_box():
    centre = RNG.standard_normal((50, 3, 3))
    centre = centre + np.swapaxes(centre, 1, 2)
    radius = RNG.uniform(0, 0.3, (50, 3, 3))
    radius = 0.5 * (radius + np.swapaxes(radius, 1, 2))
    bound = symmetric_lower_eigenvalue(centre, radius)
    for _ in range(200):
        e = RNG.uniform(-1, 1, (50, 3, 3))
        e = np.triu(e) + np.swapaxes(np.triu(e, 1), 1, 2)  # symmetric, |E| <= 1
        assert np.all(np.linalg.eigvalsh(centre + e * radius)[:, 0] >= bound - 1e-12)


def test_branch_and_bound_certifies_a_known_minimum():
    # f(x, y) = (x - 0.3)^2 + cos(3 y) + 2 on [-1, 1] x [0, 2]: minimum 1 at (0.3, pi / 3).
    def f(x, y):
        return iv.square(x - 0.3) + iv.cos(3.0 * y) + 2.0

    def bound(lo, hi):
        return f(Interval(lo[:, 0], hi[:, 0]), Interval(lo[:, 1], hi[:, 1])).lo

    def value(points):
        return f(points[:, 0], points[:, 1])

    result = minimize_over_box(
        bound, value, np.array([-1.0, 0.0]), np.array([1.0, 2.0]), rel_tol=1e-4
    )
    assert result.converged
    assert result.lower_bound <= 1.0 <= result.best_value
    assert result.best_value - result.lower_bound <= 1e-4 * result.best_value + 1e-15
    np.testing.assert_allclose(result.best_point, [0.3, np.pi / 3], atol=1e-2)


def test_branch_and_bound_stopped_early_still_gives_a_bound():
    def bound(lo, hi):
        return iv.square(Interval(lo[:, 0], hi[:, 0]) - 0.1).lo - 1.0

    def value(points):
        return (points[:, 0] - 0.1) ** 2 - 1.0

    result = minimize_over_box(
        bound, value, np.array([-5.0]), np.array([5.0]), rel_tol=0.0, max_boxes=20
    )
    assert not result.converged
    assert result.lower_bound <= -1.0 <= result.best_value


def test_an_interval_needs_lo_at_most_hi():
    with pytest.raises(ValueError, match="lo <= hi"):
        Interval(1.0, 0.0)
