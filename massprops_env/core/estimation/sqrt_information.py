"""Square-root information factors R_aug = [[R, z], [0, rho]] of [Phi Y], upper triangular:
rows folded in (`givens_fold` one at a time, `householder_fold` a block at once) and solved
(`solve_body`), shared by the batch and incremental LSE (`lse`) and the env's kernels.

A one-sided Jacobi SVD of R gives theta = R^+ z, cond(Phi), Phi's singular values and the SDs
sd_i = s_hat sqrt((R^-1 R^-T)_ii), s_hat^2 = RSS / (N - p) = rho^2 / (N - p).

Bias compensation (`lse`'s module docstring builds the noise bias C of z z^T): the
compensated normal equations A theta = b with A = Phi^T Phi - C_ff, b = Phi^T Y - C_fy are
solved through R: A = R^T (I - G) R with G = R^-T C_ff R^-1. The smallest eigenvalue of I - G
is the share of the measured information that survives compensation in the weakest direction;
below the trust threshold the noise, not the motion, supplies the excitation and the
compensated estimate is not trusted: the result then carries the plain LSE and says so.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

SOLVE_PARALLEL_MIN_BATCH = 32
"""`solve_factors` solves the bodies in a parallel loop from this many on."""


@njit(cache=True)
def givens_fold(r, row):
    """Fold one row into the upper-triangular r (n, n) by Givens rotations; ``row`` is consumed."""
    n = r.shape[0]
    for i in range(n):
        b = row[i]
        if b == 0.0:
            continue
        a = r[i, i]
        rad = np.sqrt(a * a + b * b)  # no overflow risk at these magnitudes; hypot is slower
        inv = 1.0 / rad
        c, s = a * inv, b * inv
        r[i, i] = rad
        for j in range(i + 1, n):
            rij = r[i, j]
            rj = row[j]
            r[i, j] = c * rij + s * rj
            row[j] = c * rj - s * rij
        row[i] = 0.0


@njit(cache=True)
def householder_fold(r, block, m):
    """Fold m rows at once into the upper-triangular r (n, n) by Householder reflections.

    ``block`` (n, M) holds the rows as columns (so each reflection works on contiguous
    memory); its first m columns are consumed. The same factor as m Givens folds up to the
    rows' signs (the diagonal is kept non-negative), at a fraction of their serial latency.
    """
    n = r.shape[0]
    for j in range(n):
        sigma = 0.0
        for k in range(m):
            sigma += block[j, k] * block[j, k]
        if sigma == 0.0:
            continue
        a = r[j, j]
        norm = np.sqrt(a * a + sigma)
        alpha = -norm if a > 0.0 else norm  # the sign that avoids cancellation in v0
        v0 = a - alpha
        beta = 2.0 / (v0 * v0 + sigma)
        for c in range(j + 1, n):
            w = v0 * r[j, c]
            for k in range(m):
                w += block[j, k] * block[c, k]
            f = beta * w
            r[j, c] -= f * v0
            for k in range(m):
                block[c, k] -= f * block[j, k]
        r[j, j] = alpha
        for k in range(m):
            block[j, k] = 0.0
        if alpha < 0.0:  # flip the row: R^T R is unchanged, the diagonal stays >= 0
            for c in range(j, n):
                r[j, c] = -r[j, c]


@njit(cache=True)
def jacobi_svd(a):
    """Singular value decomposition a = U diag(s) V^T of a small square matrix.

    One-sided (Hestenes) Jacobi: plane rotations orthogonalize the columns of a; their norms
    are the singular values, which come out to high relative accuracy even when tiny. The
    6-9 parameter factors here are small enough for plain compiled loops (no LAPACK call).
    Returns (U, s, V) with s descending; U's columns for zero singular values are zero.
    """
    p = a.shape[0]
    w = a.copy()
    v = np.eye(p)
    for _ in range(60):
        rotated = False
        for i in range(p - 1):
            for j in range(i + 1, p):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for k in range(p):
                    alpha += w[k, i] * w[k, i]
                    beta += w[k, j] * w[k, j]
                    gamma += w[k, i] * w[k, j]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                if abs(zeta) > 1e150:
                    t = 0.5 / zeta
                else:
                    t = np.sign(zeta) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                    if zeta == 0.0:
                        t = 1.0
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for k in range(p):
                    wi, wj = w[k, i], w[k, j]
                    w[k, i] = c * wi - s * wj
                    w[k, j] = s * wi + c * wj
                    vi, vj = v[k, i], v[k, j]
                    v[k, i] = c * vi - s * vj
                    v[k, j] = s * vi + c * vj
        if not rotated:
            break
    sv = np.empty(p)
    for j in range(p):
        acc = 0.0
        for k in range(p):
            acc += w[k, j] * w[k, j]
        sv[j] = np.sqrt(acc)
    order = np.argsort(-sv)
    u_out, s_out, v_out = np.zeros((p, p)), np.empty(p), np.empty((p, p))
    for col in range(p):
        j = order[col]
        s_out[col] = sv[j]
        for k in range(p):
            v_out[k, col] = v[k, j]
            if sv[j] > 0.0:
                u_out[k, col] = w[k, j] / sv[j]
    return u_out, s_out, v_out


class SolveSettings(NamedTuple):
    """How a factor is solved: bias compensation on, Phi's rank tolerance
    (`lse.REGRESSOR_RANK_TOL`), the
    compensated estimate's trust threshold, and the cond(Phi) reported when rank-deficient."""

    compensate: bool
    rank_tol: float
    trust_threshold: float
    cond_cap: float


class Solution(NamedTuple):
    """Solved estimates of B bodies: reduced theta and SDs (B, p), Phi's singular values
    (B, p), cond(Phi) (B,) and [information retained, compensated used] (B, 2)."""

    theta: np.ndarray
    sd: np.ndarray
    sv: np.ndarray
    cond: np.ndarray
    status: np.ndarray


class BodySolution(NamedTuple):
    """Where one body's solve writes: reduced theta and SDs (p,), Phi's singular values (p,)
    and [information retained, compensated used] (2,) (`solve_body`)."""

    theta: np.ndarray
    sd: np.ndarray
    sv: np.ndarray
    status: np.ndarray


@njit(cache=True, inline="always")
def _minimum_norm_solve(u, s, v, zvec, floor, var, theta, sd):
    """theta = R^+ z from R's SVD (u, s, v), singular values at most ``floor`` dropped, and the
    SDs sqrt(var (R^-1 R^-T)_ii) with those singular values raised to ``floor``."""
    p = s.shape[0]
    utz = u.T @ zvec
    theta[:] = 0.0
    sd[:] = 0.0
    for j in range(p):
        sj = s[j] if s[j] > floor else floor
        coeff = utz[j] / s[j] if s[j] > floor else 0.0
        for i in range(p):
            theta[i] += v[i, j] * coeff
            sd[i] += (v[i, j] / sj) ** 2
    for i in range(p):
        sd[i] = np.sqrt(var * sd[i])


@njit(cache=True, inline="always")
def _compensated_solve(r, zvec, var, corr_red, trust_threshold, theta, sd):
    """The bias-compensated solve of a full-rank R (p, p): returns the information retained,
    the smallest eigenvalue of I - G, G = R^-T C_ff R^-1, and where it is at least
    ``trust_threshold`` overwrites theta and sd with the compensated ones. ``corr_red``
    (p+1, p+1) is the noise bias of z z^T with the known parameters moved right."""
    p = r.shape[0]
    r_inv = np.linalg.inv(r)
    g = r_inv.T @ np.ascontiguousarray(corr_red[:p, :p]) @ r_inv
    m = np.eye(p) - 0.5 * (g + g.T)
    retained = np.linalg.eigvalsh(m)[0]
    if retained >= trust_threshold:
        rhs = zvec - r_inv.T @ np.ascontiguousarray(corr_red[:p, p])
        theta[:] = r_inv @ np.linalg.solve(m, rhs)
        # SDs: the plain residual variance over the compensated information R^T M R.
        a_inv = r_inv @ np.linalg.inv(m) @ r_inv.T
        for i in range(p):
            sd[i] = np.sqrt(abs(var * a_inv[i, i]))
    return retained


@njit(cache=True)
def solve_body(r_aug, n_rows, corr, t_red, settings, out):
    """Solve one body's R_aug (p+1, p+1) into ``out`` (a `BodySolution`: theta, sd, sv (p,));
    returns cond(Phi).

    ``settings`` is the `SolveSettings`. ``out.status`` (2,) receives [information retained,
    1.0 if the compensated estimate is used]. With ``settings.compensate``, ``corr`` (P+1, P+1)
    is the accumulated noise bias of z z^T and ``t_red`` (p+1, P+1) the map z -> z' that
    moves known parameters to the right-hand side.
    """
    compensate, cond_cap = settings.compensate, settings.cond_cap
    theta, sd, sv, status = out
    p = r_aug.shape[0] - 1
    r = r_aug[:p, :p].copy()
    zvec = r_aug[:p, p].copy()
    rho = r_aug[p, p]
    u, s, v = jacobi_svd(r)
    for i in range(p):
        sv[i] = s[i]
    status[0] = 1.0
    status[1] = 0.0
    smax = s[0]
    if smax == 0.0:
        theta[:] = 0.0
        sd[:] = 0.0
        status[0] = 0.0 if compensate else 1.0
        return cond_cap
    floor = settings.rank_tol * smax
    dof = n_rows - p
    var = rho * rho / dof if dof > 0 else 0.0
    _minimum_norm_solve(u, s, v, zvec, floor, var, theta, sd)
    smin = s[p - 1]
    if compensate:
        if not smin > floor:
            status[0] = 0.0
        else:
            corr_red = t_red @ corr @ t_red.T
            retained = _compensated_solve(
                r, zvec, var, corr_red, settings.trust_threshold, theta, sd
            )
            status[0] = retained
            if retained >= settings.trust_threshold:
                status[1] = 1.0
    if smin <= smax / cond_cap:
        return cond_cap
    return smax / smin


@njit(cache=True)
def _solve_into(b, r_aug, n_rows, corr, t_red, settings, solution):
    """Body ``b``'s `solve_body` into ``solution`` (a function of its own: numba's prange
    loses stores made in the loop body itself into arrays reached through a tuple, seen with
    numba 0.68, while stores inside a called function are kept)."""
    solution.cond[b] = solve_body(
        r_aug[b],
        n_rows[b],
        corr[b],
        t_red[b],
        settings,
        BodySolution(solution.theta[b], solution.sd[b], solution.sv[b], solution.status[b]),
    )


def _make_solve_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(r_aug, n_rows, corr, t_red, settings, solution):
        for b in loop(r_aug.shape[0]):
            _solve_into(b, r_aug, n_rows, corr, t_red, settings, solution)

    return njit(cache=True, parallel=parallel)(kernel)


_solve_serial = _make_solve_kernel(parallel=False)
_solve_parallel = _make_solve_kernel(parallel=True)


def solve_factors(r_aug, n_rows, corr, t_red, settings: SolveSettings, solution: Solution) -> None:
    """`solve_body` of every body b of R_aug (B, p+1, p+1), n_rows (B,), corr (B, P+1, P+1) and
    t_red (B, p+1, P+1) into ``solution`` (a `Solution` of B bodies), in a parallel loop from
    `SOLVE_PARALLEL_MIN_BATCH` bodies on."""
    parallel = r_aug.shape[0] >= SOLVE_PARALLEL_MIN_BATCH
    kernel = _solve_parallel if parallel else _solve_serial
    kernel(r_aug, n_rows, corr, t_red, settings, solution)
