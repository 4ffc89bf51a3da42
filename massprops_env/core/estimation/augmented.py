"""Least-squares variants beyond the paper: a constant gyro bias, or every fired command's
moment, estimated jointly with the mass properties.

Gyro bias, by the momentum equation (`estimate_with_bias`)
---------------------------------------------------------
The gyro reads w_m = w + b with b constant, the body at rest at t_0. The paper's energy
equation cannot carry b at the gyro's noise: in 1/2 (w_m-b)^T I (w_m-b) = int (w_m-b)^T M dt
the bias terms -w_m . I b + b . int M dt nearly cancel (from rest I w ~ int M dt), leaving b
only in the small gyroscopic part, and a least-squares bias from it at the paper's gyro noise
is far larger than the bias. The momentum equation from rest keeps it in plain sight:

    I (w_m,k - b) + int_0^t_k (w_m - b) x I (w_m - b) dt = int_0^t_k (M - R x F) dt,

linear in theta (and in R in the full model, column -[int F dt x]); to first order in b the
bias terms are B_k b with B_k = -I + [(I W_k) x] - [W_k x] I, W_k = int_0^t_k w_m dt, formed
at the previous estimate's I. Each pass solves [theta, (R,) b] on the rates corrected so far
(the commands held over each interval exactly, the gyroscopic integral by the trapezoid),
adds its b and forms the next pass's B_k at its own inertia; the paper's LSE (optionally
bias-compensated for the gyro noise) then runs on w_m - b_hat. The noise enters this regressor
linearly (and the gyroscopic term's noise bias vanishes: E[n x I n] = 0 for isotropic
noise), so b_hat is nearly unbiased; the mass properties are the paper's estimator's on the
corrected data.

Per-command moments, by the momentum equation (`estimate_command_moments`)
------------------------------------------------------------------------
Thrust-magnitude and jet-misalignment errors make every command's true moment m_c (about the
c.m.) differ from its nominal one. The sample intervals are grouped by distinct nominal command
(`command_groups`: distinct nonzero (moment about the origin, force) pairs; coast belongs to
none), and every group's moment is an unknown.

Not the energy equation. With its moments free, chi(w) theta = sum_c W_c . m_c (W_c the
integral of w over the intervals of c) has a second exact null direction besides the scale:
d/dt 1/2 w^T I^2 w = (I w) . (I w') = (I w) . m = w . (I m) because (I w) . (w x I w) = 0, so
(I^2, I m_c) fits as well as (I, m_c). The shape I / trace(I) is then not observable at all, and
the scale and this direction are told from the rest by a weak gyroscopic signal only (the
regressor's third singular value is tiny beside its largest even noise-free, and with both
null directions gauged out the accelerations are still lost at a small fraction of the
paper's gyro noise).

Instead Euler's equation, integrated from t_0 to each sample t_k,

    I (w_k - w_0) + int_0^t_k w x I w dt - sum_c tau_c(t_k) m_c = 0,

is linear in theta and the m_c; tau_c(t_k) is the time group c was held up to t_k (exact: the
command is held over whole intervals) and the gyroscopic integral takes the estimator kernel's
rule for the rates, the trapezoid over each interval. It gives three rows per sample, needs no
start at rest, and its only null direction is the common scale.

What is and is not observable:
- The scale. (theta, m_1 .. m_C) x s fits as well for every s: a common thrust scale cannot be
  told from an inertia scale. It is fixed by a choice: the mean over commands of |m_c|^2 equals
  its nominal value. The estimate is the constrained least-squares solution (min |Phi x| on that
  sphere): with A_theta the inertia (and bias) columns and A_m the moments', m is the smallest
  right singular vector of A_m projected off A_theta's span, scaled to the nominal norm and
  signed to agree with the nominal moments; theta = -A_theta^+ A_m m. Pseudo-measurements
  m_c = m_c,nominal with some weight are not used: they pull every moment, and with it theta,
  toward the nominal values and bias both.
- The c.m. Only the moments about it drive the rotation; with every command's moment free,
  a c.m. shift dR only changes each m_c by -dR x F_c, which the free m_c absorb. So there is no
  c.m.-estimating form: the moments come out about the true c.m. whatever ``data.com`` says
  (the known c.m. only sets the nominal moments, which fix the scale and the sign).
- What is observable, and what this estimator is for: each fired command's angular acceleration
  from rest, I^-1 m_c (scale-invariant, rad/s^2), and the inertia's shape I / trace(I). theta's
  scale is the nominal thrust's assumption, not a measurement.

With ``estimate_bias`` a residual gyro bias db is estimated too: since w_k - w_0 does not see a
constant bias, it enters through the gyroscopic integral only, int (w_m - db) x I (w_m - db) dt
= int w_m x I w_m dt + (-[W x] I + [(I W) x]) db + O(db^2), W = int w_m dt, with I at the
previous solve's estimate (the same normalization, so db comes out in rad/s); the passes iterate
the second-order errors away and a last solve runs on the corrected rates. The solves are plain
least squares (the gyro noise is not compensated).

`metrics.shape_error` and `metrics.acceleration_error` score these two observables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from massprops_env.core.estimation.lse import (
    REGRESSOR_RANK_TOL,
    Estimate,
    EstimatorSpec,
    estimate_batch,
)
from massprops_env.core.information.data import GyroData
from massprops_env.core.physics.dynamics import angular_momentum
from massprops_env.core.physics.params import theta_to_inertia
from massprops_env.core.physics.safer import moment_about_com

# ----------------------------------------------------------------------------------------------
# Shared pieces
# ----------------------------------------------------------------------------------------------


def _check_data(data) -> GyroData:
    if not isinstance(data, GyroData):
        raise ValueError(f"data must be a GyroData, got {type(data).__name__}")
    return data


def _check_iterations(iterations) -> int:
    if not (isinstance(iterations, (int, np.integer)) and iterations >= 1):
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    return int(iterations)


def _scaled_lstsq(a: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, bool]:
    """Minimum-norm least squares of a x = y with a's columns scaled to unit norm first (their
    units differ); returns x and whether a has full column rank at `REGRESSOR_RANK_TOL`."""
    norm = np.linalg.norm(a, axis=0)
    norm[norm == 0.0] = 1.0
    u, s, vt = np.linalg.svd(a / norm, full_matrices=False)
    keep = s > REGRESSOR_RANK_TOL * s[0] if s[0] > 0.0 else np.zeros(s.size, bool)
    x = vt[keep].T @ ((u[:, keep].T @ y) / s[keep])
    return x / norm, bool(keep.all())


# ----------------------------------------------------------------------------------------------
# Gyro bias
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BiasEstimate:
    """Mass properties and gyro bias of B bodies.

    Attributes:
        theta: the ordinary estimate on the bias-corrected rates (B, 6 or 9), kg m^2 and m.
        bias: the estimated constant gyro bias (B, 3), rad/s.
        ok: every pass's augmented regressor had full rank, the final estimate is not
            rank-deficient and, when compensating, the compensated estimate was trusted (B,).
        estimate: the final ordinary `Estimate` (SDs, cond(Phi), ...) on the corrected rates.
    """

    theta: np.ndarray
    bias: np.ndarray
    ok: np.ndarray
    estimate: Estimate


def _residual_bias(dt, rates, moment, force, estimate_com, inertia):
    """One momentum-equation solve per body (see the module docstring): the residual bias
    (B, 3) rad/s of ``rates`` (its columns formed at ``inertia`` (B, 3, 3), the previous
    estimate's), the solve's own inertia theta (B, 6) and whether the regressor had full
    rank (B,)."""
    batch, k = rates.shape[0], rates.shape[1] - 1
    theta = np.zeros((batch, 6))
    held_moment = np.cumsum(moment * dt, axis=1)  # int M dt at t_1..t_K: the commands held
    held_force = np.cumsum(force * dt, axis=1)
    bias = np.zeros((batch, 3))
    full = np.zeros(batch, bool)
    for b in range(batch):
        momentum, gyroscopic = _momentum_terms(dt, rates[b])
        columns = [np.swapaxes(momentum[1:] + gyroscopic, 1, 2)]  # I w_k + int w x I w dt
        if estimate_com:  # - R x int F dt on the right: the column -[int F dt x]
            columns.append(-_skew(held_force[b]))
        # I (w - b) + int (w - b) x I (w - b) dt = I w + int w x I w dt + B_k b to first
        # order in b, B_k = -I + [(I W_k) x] - [W_k x] I, W_k = int_0^t_k w dt.
        w_int = _cumulative_trapezoid(rates[b], dt)
        ib = inertia[b]
        columns.append(-ib + _skew(w_int @ ib) - _skew(w_int) @ ib)
        a = np.concatenate(columns, axis=2).reshape(3 * k, -1)
        x, full[b] = _scaled_lstsq(a, held_moment[b].reshape(-1))
        bias[b], theta[b] = x[-3:], x[:6]
    return bias, theta, full


def estimate_with_bias(
    data: GyroData, estimate_com: bool, compensate: bool = False, iterations: int = 2
) -> BiasEstimate:
    """Mass properties with a constant gyro bias: the bias by the momentum equation from rest,
    then the paper's LSE (or the bias-compensated LSE) on the corrected rates.

    Args:
        data: the maneuvers, with the nominal commands; the body starts at rest at t_0.
        estimate_com: the full model (inertia and c.m.); else the c.m. is ``data.com``.
        compensate: the final estimate is bias-compensated for ``data.noise_sd``.
        iterations: bias passes, each on the rates corrected so far (at least 1).
    """
    data = _check_data(data)
    iterations = _check_iterations(iterations)
    spec = EstimatorSpec(
        estimate_com=bool(estimate_com), compensate_bias=bool(compensate), noise_sd=data.noise_sd
    )
    moment = data.estimator_moment(spec.estimate_com)
    bias = np.zeros((data.batch, 3))
    ok = np.ones(data.batch, bool)
    # The first pass's columns at the paper's LSE's inertia, the next ones at the last
    # momentum solve's (which has the bias in it).
    plain = EstimatorSpec(estimate_com=spec.estimate_com)
    theta = estimate_batch(plain, data.dt, data.measured, moment, data.force).theta[:, :6]
    for _ in range(iterations):
        corrected = data.measured - bias[:, None, :]
        residual, theta, full = _residual_bias(
            data.dt, corrected, moment, data.force, spec.estimate_com, theta_to_inertia(theta)
        )
        bias = bias + residual
        ok &= full
    estimate = estimate_batch(spec, data.dt, data.measured - bias[:, None, :], moment, data.force)
    ok &= ~estimate.rank_deficient
    if compensate:
        ok &= estimate.compensated
    return BiasEstimate(theta=estimate.theta, bias=bias, ok=ok, estimate=estimate)


# ----------------------------------------------------------------------------------------------
# Per-command moments
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CommandGroups:
    """The distinct nominal commands of B maneuvers, padded to C = the most any body fires.

    Attributes:
        labels: group of every sample interval, -1 for coast (B, K) int.
        moment_origin: each group's nominal moment about the body origin, N m (B, C, 3).
        force: each group's nominal net force, N (B, C, 3).
        valid: which of the C slots hold a command (B, C) bool (padding is zero).
    """

    labels: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    valid: np.ndarray

    def moment_cm(self, com) -> np.ndarray:
        """The groups' nominal moments about ``com`` (B, 3), N m (B, C, 3); 0 for padding."""
        com = np.asarray(com, float)
        return np.where(
            self.valid[..., None], moment_about_com(self.moment_origin, self.force, com[:, None]), 0
        )


def command_groups(data: GyroData) -> CommandGroups:
    """Group the sample intervals by distinct nominal command: a distinct nonzero pair of
    (moment about the origin, force) held over the interval, in order of first firing."""
    data = _check_data(data)
    pairs = np.concatenate([data.moment_origin, data.force], axis=2)  # (B, K, 6)
    labels = np.full(pairs.shape[:2], -1, dtype=np.int64)
    found = []
    for b in range(data.batch):
        fired = np.flatnonzero(np.any(pairs[b] != 0.0, axis=1))
        unique, first, inverse = np.unique(
            pairs[b, fired], axis=0, return_index=True, return_inverse=True
        )
        order = np.argsort(first)  # number the groups by first firing
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        labels[b, fired] = rank[inverse.ravel()]
        found.append(unique[order])
    n = max(len(u) for u in found)
    padded = np.zeros((data.batch, n, 6))
    valid = np.zeros((data.batch, n), bool)
    for b, unique in enumerate(found):
        padded[b, : len(unique)] = unique
        valid[b, : len(unique)] = True
    return CommandGroups(labels, padded[..., :3], padded[..., 3:], valid)


@dataclass(frozen=True, eq=False)
class CommandMomentEstimate:
    """Inertia and per-command moments of B bodies, at the common scale that the nominal
    moments' RMS fixes (see the module docstring).

    Attributes:
        theta: inertia [I11 I22 I33 I12 I13 I23] (B, 6), kg m^2, at that scale.
        moments: each command group's moment about the true c.m. (B, C, 3), N m; 0 for padding.
        nominal: the groups' nominal moments about ``data.com`` (B, C, 3), N m.
        groups: the command groups (labels, nominal commands, valid slots).
        bias: the estimated gyro bias (B, 3), rad/s (zeros unless estimated).
        ok: in every solve only the scale was undetermined (the regressor's second-smallest
            singular value counts at `REGRESSOR_RANK_TOL`) and the inertia is positive
            definite (B,).
    """

    theta: np.ndarray
    moments: np.ndarray
    nominal: np.ndarray
    groups: CommandGroups
    bias: np.ndarray
    ok: np.ndarray

    @property
    def angular_acceleration(self) -> np.ndarray:
        """I^-1 m_c of every group from rest (B, C, 3), rad/s^2 (scale-invariant)."""
        inertia = theta_to_inertia(self.theta)
        return np.einsum("bij,bcj->bci", np.linalg.inv(inertia), self.moments)


_INERTIA_BASIS = theta_to_inertia(np.eye(6))
"""dI/dtheta_j (6, 3, 3): I w = sum_j theta_j _INERTIA_BASIS[j] w."""


def _cumulative_trapezoid(values: np.ndarray, dt: float) -> np.ndarray:
    """sum_{j<=k} (dt/2) (f_{j-1} + f_j), k = 1..K, of samples f_0..f_K (K+1, ...): the
    estimator kernel's rule for a function of the rates."""
    return np.cumsum(0.5 * dt * (values[:-1] + values[1:]), axis=0)


def _skew(v: np.ndarray) -> np.ndarray:
    """[v x] (..., 3, 3) of vectors v (..., 3)."""
    out = np.zeros((*v.shape, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def _momentum_terms(dt: float, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The momentum equation's parts, linear in theta, of one body's rates (K+1, 3):
    d(I w_k)/dtheta (K+1, 6, 3) at every sample and d(int_0^t_k w x I w dt)/dtheta (K, 6, 3)
    by the trapezoid."""
    momentum = angular_momentum(rates[:, None, :], _INERTIA_BASIS)
    return momentum, _cumulative_trapezoid(np.cross(rates[:, None, :], momentum), dt)


def _momentum_rows(dt: float, rates: np.ndarray, labels: np.ndarray, n_groups: int):
    """The momentum equation's columns for one body (3K rows: sample k's x, y, z).

    Returns A_theta (3K, 6) with A_theta theta = I (w_k - w_0) + int_0^t_k w x I w dt,
    A_m (3K, 3C) = -tau_c(t_k) I_3 with tau_c the time group c was held (exact), and
    W = int_0^t_k w dt (K, 3).
    """
    k = labels.size
    momentum, gyroscopic = _momentum_terms(dt, rates)
    a_theta = np.swapaxes(momentum[1:] - momentum[0] + gyroscopic, 1, 2).reshape(3 * k, 6)
    held = np.cumsum(dt * (labels[:, None] == np.arange(n_groups)), axis=0)  # (K, C), s
    a_m = -np.einsum("kc,ij->kicj", held, np.eye(3)).reshape(3 * k, 3 * n_groups)
    return a_theta, a_m, _cumulative_trapezoid(rates, dt)


def _command_solve(a_theta: np.ndarray, a_m: np.ndarray, nominal: np.ndarray):
    """Scale-fixed LSE of one body: min |A_theta u + A_m m| over u and m on the sphere
    sum_c |m_c|^2 = sum_c |nominal_c|^2, m signed to agree with ``nominal`` (C, 3).

    Returns (u, m (C, 3), ok): ok if only the scale is undetermined.
    """
    p = a_theta.shape[1]
    norm = np.linalg.norm(a_theta, axis=0)
    norm[norm == 0.0] = 1.0
    # One QR of [A_theta, A_m]: R22 is A_m projected off A_theta's span, so m is its smallest
    # right singular vector (unweighted: the constraint is on m's plain norm, all N m) and
    # R11 u = -R12 m gives u.
    r = np.linalg.qr(np.hstack([a_theta / norm, a_m]), mode="r")
    _, _, vt = np.linalg.svd(r[p:, p:])
    m = vt[-1] * np.linalg.norm(nominal)
    if m @ nominal.ravel() < 0.0:
        m = -m
    u, _ = _scaled_lstsq(r[:p, :p], -r[:p, p:] @ m)
    # R's columns have the original columns' norms: the regressor's scaled singular values.
    r_norm = np.linalg.norm(r, axis=0)
    r_norm[r_norm == 0.0] = 1.0
    s = np.linalg.svd(r / r_norm, compute_uv=False)
    return u / norm, m.reshape(nominal.shape), bool(s[-2] > REGRESSOR_RANK_TOL * s[0])


def estimate_command_moments(
    data: GyroData, estimate_bias: bool = False, iterations: int = 2
) -> CommandMomentEstimate:
    """Inertia and every fired command's moment about the c.m. from nominal-command data, by
    the momentum equation (see the module docstring).

    The c.m. is not observable alongside: the moments come out about the true c.m. and
    ``data.com`` only sets the nominal moments that fix the scale and sign.

    Args:
        data: the maneuvers, with the nominal commands (no start at rest needed).
        estimate_bias: estimate a constant gyro bias too: after a first solve without it,
            ``iterations`` passes that each estimate the residual bias (its columns at the
            previous solve's inertia), then a last solve without it on the corrected rates.
        iterations: bias passes, at least 1 (unused without the bias).

    Raises ValueError if a body fires no command.
    """
    data = _check_data(data)
    iterations = _check_iterations(iterations)
    groups = command_groups(data)
    counts = groups.valid.sum(axis=1)
    if np.any(counts == 0):
        raise ValueError(
            f"data: bodies {np.flatnonzero(counts == 0).tolist()} fire no command (coast only)"
        )
    nominal = groups.moment_cm(data.com)
    theta = np.zeros((data.batch, 6))
    moments = np.zeros(nominal.shape)
    bias = np.zeros((data.batch, 3))
    ok = np.ones(data.batch, bool)
    for b in range(data.batch):
        n, labels = counts[b], groups.labels[b]
        for step in range(iterations + 2 if estimate_bias else 1):
            with_bias = 0 < step <= iterations and estimate_bias
            rates = data.measured[b] - bias[b]
            a_theta, a_m, w_int = _momentum_rows(data.dt, rates, labels, n)
            if with_bias:
                # Residual bias db: the gyroscopic integral of w - db is that of w plus
                # (-[W x] I + [(I W) x]) db to first order (I: the previous solve's).
                inertia = theta_to_inertia(theta[b])
                columns = -_skew(w_int) @ inertia + _skew(w_int @ inertia)
                a_theta = np.hstack([a_theta, columns.reshape(-1, 3)])
            u, moments[b, :n], full = _command_solve(a_theta, a_m, nominal[b, :n])
            theta[b] = u[:6]
            ok[b] &= full
            if with_bias:
                bias[b] += u[6:]
    inertia_pd = np.all(np.linalg.eigvalsh(theta_to_inertia(theta)) > 0.0, axis=1)
    return CommandMomentEstimate(theta, moments, nominal, groups, bias, ok & inertia_pd)
