"""Square-root information factors: the folds agree with QR, the Jacobi SVD with LAPACK, the
solve with least squares, and the batched solve with body-by-body solves."""

import numpy as np

from massprops_env.core.estimation.sqrt_information import (
    SOLVE_PARALLEL_MIN_BATCH,
    BodySolution,
    Solution,
    SolveSettings,
    givens_fold,
    householder_fold,
    jacobi_svd,
    solve_body,
    solve_factors,
)

SETTINGS = SolveSettings(False, 1e-7, 0.5, 1e16)


def _rows(seed: int, m: int = 40, n: int = 5) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((m, n))


def test_both_folds_give_the_qr_factor_up_to_row_signs():
    rows = _rows(0)
    n = rows.shape[1]
    givens = np.zeros((n, n))
    for row in rows:
        givens_fold(givens, row.copy())
    householder = np.zeros((n, n))
    block = np.ascontiguousarray(rows.T)
    householder_fold(householder, block, rows.shape[0])
    reference = np.abs(np.linalg.qr(rows, mode="r"))
    np.testing.assert_allclose(np.abs(givens), reference, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(householder, reference * np.sign(householder), atol=1e-12)
    assert np.all(np.diag(householder) >= 0.0)
    np.testing.assert_allclose(householder.T @ householder, rows.T @ rows, rtol=1e-12)


def test_jacobi_svd_matches_lapack_and_reconstructs():
    a = np.triu(_rows(1, 6, 6))
    u, s, v = jacobi_svd(a)
    np.testing.assert_allclose(s, np.linalg.svd(a, compute_uv=False), rtol=1e-12)
    assert np.all(np.diff(s) <= 0.0)
    np.testing.assert_allclose(u @ np.diag(s) @ v.T, a, atol=1e-12)


def test_the_solve_is_least_squares_with_its_sds_and_cond():
    phi = _rows(2, 60, 4)
    y = phi @ np.array([1.0, -2.0, 0.5, 3.0]) + 0.01 * np.random.default_rng(3).standard_normal(60)
    r_aug = np.linalg.qr(np.column_stack([phi, y]), mode="r")
    theta, sd, sv, status = np.empty(4), np.empty(4), np.empty(4), np.empty(2)
    out = BodySolution(theta, sd, sv, status)
    cond = solve_body(r_aug, 60, np.zeros((5, 5)), np.eye(5), SETTINGS, out)
    expected, residual, *_ = np.linalg.lstsq(phi, y, rcond=None)
    np.testing.assert_allclose(theta, expected, rtol=1e-10)
    covariance = residual[0] / (60 - 4) * np.linalg.inv(phi.T @ phi)
    np.testing.assert_allclose(sd, np.sqrt(np.diag(covariance)), rtol=1e-10)
    singular = np.linalg.svd(phi, compute_uv=False)
    np.testing.assert_allclose(sv, singular, rtol=1e-12)
    assert cond == sv[0] / sv[-1]
    np.testing.assert_array_equal(status, [1.0, 0.0])


def test_an_empty_factor_solves_to_zero_at_the_cond_cap():
    theta, sd, sv, status = np.ones(3), np.ones(3), np.ones(3), np.ones(2)
    out = BodySolution(theta, sd, sv, status)
    cond = solve_body(np.zeros((4, 4)), 0, np.zeros((4, 4)), np.eye(4), SETTINGS, out)
    assert cond == SETTINGS.cond_cap
    np.testing.assert_array_equal(theta, 0.0)
    np.testing.assert_array_equal(sd, 0.0)


def test_the_batched_solve_is_the_body_by_body_solve():
    batch = SOLVE_PARALLEL_MIN_BATCH + 3
    factors = np.array([np.linalg.qr(_rows(10 + b, 30, 5), mode="r") for b in range(batch)])
    n_rows = np.full(batch, 30)
    corr = np.zeros((batch, 5, 5))
    t_red = np.broadcast_to(np.eye(5), (batch, 5, 5)).copy()

    def empty(b):
        return Solution(np.empty((b, 4)), np.empty((b, 4)), np.empty((b, 4)), np.empty(b),
                        np.empty((b, 2)))  # fmt: skip

    together = empty(batch)
    solve_factors(factors, n_rows, corr, t_red, SETTINGS, together)
    for b in range(batch):
        alone = empty(1)
        solve_factors(factors[b : b + 1], n_rows[:1], corr[:1], t_red[:1], SETTINGS, alone)
        for got, want in zip(together, alone, strict=True):
            np.testing.assert_array_equal(got[b], want[0])
