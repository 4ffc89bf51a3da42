"""The information room's Cholesky factor and pivoted rank."""

import numpy as np

from massprops_env.core.information.linalg import cholesky_in_place, pivoted_rank


def _spd(p: int, seed: int = 0) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(p, p))
    return a @ a.T + p * np.eye(p)


def test_cholesky_factors_the_leading_block_in_its_lower_triangle():
    a = _spd(5)
    work = np.full((7, 7), np.nan)
    work[:5, :5] = a
    assert cholesky_in_place(work, 5, 0.0)
    factor = np.tril(work[:5, :5])
    np.testing.assert_allclose(factor, np.linalg.cholesky(a), rtol=1e-12)
    assert np.all(np.isnan(work[5:, :])) and np.all(np.isnan(work[:, 5:]))


def test_cholesky_fails_on_a_pivot_at_or_below_the_floor():
    a = _spd(4)
    a[3] = a[2]
    a[:, 3] = a[:, 2]  # singular: two equal rows and columns
    assert not cholesky_in_place(a.copy(), 4, 1e-9 * np.abs(a).max())
    assert not cholesky_in_place(-np.eye(3), 3, 0.0)


def test_pivoted_rank_counts_the_independent_directions():
    rows = np.random.default_rng(1).normal(size=(3, 6))
    assert pivoted_rank(rows.T @ rows, 1e-12) == 3
    assert pivoted_rank(_spd(6), 1e-12) == 6
    assert pivoted_rank(np.zeros((4, 4)), 1e-12) == 0
