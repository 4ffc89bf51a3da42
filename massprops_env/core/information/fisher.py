"""Fisher information of the gyro data and the Cramér–Rao bound.

F = sum_k S_k^T S_k / s^2 over the free parameters (S_k the sensitivities, `passes`); the
Cramér–Rao covariance C = F^-1 bounds any unbiased estimator. As a relative figure
comparable to eps,

    crlb_I = sqrt(trace C_II) / |theta_I| x 100 %,   crlb_R likewise for the c.m.,

the RMS relative error of an efficient estimator. Information with a null direction has an
infinite bound, reported with the rank (`FISHER_RANK_TOL`), never as NaN. `predict` runs the
same passes for the model's gyro samples alone.

Used by `posterior` and `running_posterior` here, by the estimators (`estimation.ml`: the
SDs at the estimate and the parameters' scales; `estimation.map`: `predict`), by
`engine.kernel` (`relative_bounds` of the env's running information), and by
massprops/reproduce.py and scripts/priors_price.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from massprops_env.core.information.data import (
    GyroData,
    OutputErrorModel,
    batch_data,
    body_of,
    checked_theta,
)
from massprops_env.core.information.linalg import cholesky_in_place
from massprops_env.core.information.passes import PassOutput, PassRequest, evaluate_pass

FISHER_RANK_TOL = 1e-12
"""The rank tolerance of the Fisher information scaled to a unit diagonal: its Cholesky pivots
(or eigenvalues) below FISHER_RANK_TOL x the largest count as zero (about 1e-6 on the singular
values of the sensitivities: the information's conditioning is squared)."""


@njit(cache=True)
def relative_bounds(jtj, scale, group, noise_sd, norms, out) -> bool:
    """Cramér–Rao bounds of two parameter groups from unnormalized information J^T J.

    Args:
        jtj: J^T J of the free parameters (p, p), with C = noise_sd^2 (J^T J)^-1.
        scale: a typical magnitude per parameter (p,) (conditioning only: G = D jtj D).
        group: 0 for an inertia entry, 1 for a c.m. coordinate, -1 for other parameters (p,).
        norms: |theta_I| and |theta_R| the bounds are relative to (2,).
        out: receives [crlb_I, crlb_R] in percent (inf if the information is singular).

    Returns:
        False if the information is singular: a Cholesky pivot of G at most `FISHER_RANK_TOL` x its
        largest diagonal entry (also when some parameter has no information at all).
    """
    p = jtj.shape[0]
    g = np.empty((p, p))
    top = 0.0
    for i in range(p):
        for j in range(p):
            g[i, j] = jtj[i, j] * scale[i] * scale[j]
        top = max(top, g[i, i])
    out[0], out[1] = np.inf, np.inf
    if not top > 0.0:
        return False
    if not cholesky_in_place(g, p, FISHER_RANK_TOL * top):
        return False
    # diag(G^-1) = column sums of squares of L^-1 (lower triangular, by forward substitution).
    sums = np.zeros(2)
    column = np.empty(p)
    for c in range(p):
        for i in range(p):
            acc = 1.0 if i == c else 0.0
            for k in range(c, i):
                acc -= g[i, k] * column[k]
            column[i] = acc / g[i, i] if i >= c else 0.0
        # (G^-1)_cc = sum_i (L^-1)_ic^2
        diag = 0.0
        for i in range(c, p):
            diag += column[i] * column[i]
        if group[c] >= 0:
            sums[group[c]] += diag * scale[c] * scale[c]
    for k in range(2):
        out[k] = 100.0 * noise_sd * math.sqrt(sums[k]) / norms[k] if norms[k] > 0 else 0.0
    return True


def _make_information_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(theta, batch, geometry, layout, request, jtj, predicted):
        n = theta.shape[1]
        for b in loop(theta.shape[0]):
            evaluate_pass(
                theta[b], body_of(batch, b), geometry, layout, request,
                PassOutput(jtj[b], np.empty(n), predicted[b]),
            )  # fmt: skip

    return njit(cache=True, parallel=parallel)(kernel)


_information_serial = _make_information_kernel(parallel=False)
_information_parallel = _make_information_kernel(parallel=True)
PARALLEL_MIN_BATCH = 4
"""Batches at least this large are computed on all cores (smaller ones in one thread: their
bodies are too few to pay for the threads)."""


def parameter_scale(model: OutputErrorModel, theta: np.ndarray) -> np.ndarray:
    """A typical magnitude of every parameter (B, n_params), for conditioning and step sizes:
    |theta_I| for the inertia entries, |R| (at least 0.1 m) for the c.m., 1e-3 N m for a
    torque, 1 rad/s for initial rates, 1e-3 rad/s for a gyro bias."""
    theta = np.asarray(theta, dtype=float)
    scale = np.empty(theta.shape)
    scale[:, :6] = np.linalg.norm(theta[:, :6], axis=1, keepdims=True)
    for block, value in (("torque", 1e-3), ("initial_rate", 1.0), ("bias", 1e-3)):
        if block in _blocks(model):
            scale[:, model.index(block)] = value
    if model.estimate_com:
        com = model.index("com")
        scale[:, com] = np.maximum(np.linalg.norm(theta[:, com], axis=1, keepdims=True), 0.1)
    return scale


def _blocks(model: OutputErrorModel) -> tuple[str, ...]:
    present = [("com", model.estimate_com), ("torque", model.estimate_torque)]
    present += [("initial_rate", model.estimate_initial_rate), ("bias", model.estimate_bias)]
    return tuple(name for name, on in present if on)


def groups_of(model: OutputErrorModel) -> np.ndarray:
    """Group of every free parameter: 0 inertia, 1 c.m., -1 anything else."""
    group = np.full(model.n_params, -1, dtype=np.int64)
    group[:6] = 0
    if model.estimate_com:
        group[model.index("com")] = 1
    return group[model.free]


def information(model: OutputErrorModel, data: GyroData, theta, last: int | None = None):
    """J^T J of the model's free parameters at ``theta`` (B, n_params): the Fisher
    information times the noise variance, over samples first_sample..last (all by default).

    Returns (B, p, p), p = the free parameters.
    """
    theta = checked_theta(model, data, theta)
    data.check_fit(model)
    last = data.n_samples - 1 if last is None else int(last)
    jtj = full_information(model, data, theta, last)
    return jtj[:, model.free[:, None], model.free[None, :]]


def full_information(model: OutputErrorModel, data: GyroData, theta, last: int | None = None):
    """`information` of every parameter, known ones included (B, n_params, n_params);
    ``theta`` as checked by the caller."""
    last = data.n_samples - 1 if last is None else int(last)
    jtj = np.empty((data.batch, model.n_params, model.n_params))
    _run_passes(model, data, theta, PassRequest(model.first_sample, last, True), jtj, None)
    return jtj


def predict(model: OutputErrorModel, data: GyroData, theta) -> np.ndarray:
    """The model's gyro samples G w_k + b at ``theta`` (B, n_params), rad/s (B, K+1, 3); the
    samples before ``model.first_sample`` are zero."""
    theta = checked_theta(model, data, theta)
    if model.jet_names:
        data.check_fit(model)
    predicted = np.zeros(data.measured.shape)
    request = PassRequest(model.first_sample, data.n_samples - 1, False)
    _run_passes(model, data, theta, request, None, predicted)
    return predicted


def _run_passes(model: OutputErrorModel, data: GyroData, theta, request, jtj, predicted):
    """Every body's pass (`passes.evaluate_pass`) at ``theta`` as ``request`` asks, J^T J into
    ``jtj`` (B, n, n) and the predicted samples into ``predicted`` (B, K+1, 3), either None
    for none; in parallel from `PARALLEL_MIN_BATCH` bodies on."""
    if jtj is None:
        jtj = np.zeros((data.batch, model.n_params, model.n_params))
    if predicted is None:
        predicted = np.zeros((data.batch, 0, 3))
    batch, geometry = batch_data(model, data)
    kernel = _information_parallel if data.batch >= PARALLEL_MIN_BATCH else _information_serial
    layout = model.layout(data.dt, data.n_substeps)
    kernel(theta, batch, geometry, layout, request, jtj, predicted)


@dataclass(frozen=True, eq=False)
class Bounds:
    """Cramér–Rao bounds of B data sets.

    Attributes:
        crlb_I: RMS relative error bound of the inertia entries, percent (inf if singular) (B,).
        crlb_R: the same for the c.m. (None if the model does not estimate it) (B,).
        sd: bound on each parameter's SD, 0 for known ones, inf if singular (B, n_params).
        rank: numerical rank of the scaled information (`FISHER_RANK_TOL`) (B,).
        singular: the information has a null direction (B,).
    """

    crlb_I: np.ndarray
    crlb_R: np.ndarray | None
    sd: np.ndarray
    rank: np.ndarray
    singular: np.ndarray


def bounds(model: OutputErrorModel, jtj, theta, noise_sd: float) -> Bounds:
    """The Cramér–Rao bounds of information ``jtj`` (B, p, p) (J^T J, as `information`
    returns) at parameters ``theta`` (B, n_params) with gyro noise ``noise_sd`` (rad/s)."""
    theta = np.asarray(theta, dtype=float)
    jtj = np.ascontiguousarray(jtj, dtype=float)
    batch, p = jtj.shape[0], len(model.free)
    if jtj.shape != (batch, p, p):
        raise ValueError(f"jtj must have shape {(batch, p, p)}, got {jtj.shape}")
    scale = parameter_scale(model, theta)[:, model.free]
    group = groups_of(model)
    norms = np.zeros((batch, 2))
    norms[:, 0] = np.linalg.norm(theta[:, :6], axis=1)
    if model.estimate_com:
        norms[:, 1] = np.linalg.norm(theta[:, model.index("com")], axis=1)
    relative = np.empty((batch, 2))
    full_rank = np.empty(batch, dtype=bool)
    sd = np.zeros((batch, model.n_params))
    rank = np.empty(batch, dtype=np.int64)
    for b in range(batch):
        full_rank[b] = relative_bounds(jtj[b], scale[b], group, noise_sd, norms[b], relative[b])
        scaled = jtj[b] * scale[b][:, None] * scale[b][None, :]
        eig = np.linalg.eigvalsh(scaled)
        rank[b] = int(np.sum(eig > FISHER_RANK_TOL * max(eig[-1], 0.0))) if eig[-1] > 0 else 0
        if full_rank[b]:
            cov = np.linalg.inv(scaled) * scale[b][:, None] * scale[b][None, :]
            sd[b, model.free] = noise_sd * np.sqrt(np.maximum(np.diag(cov), 0.0))
        else:
            sd[b, model.free] = np.inf
    return Bounds(
        crlb_I=relative[:, 0],
        crlb_R=relative[:, 1] if model.estimate_com else None,
        sd=sd,
        rank=rank,
        singular=~full_rank,
    )


def cramer_rao(model: OutputErrorModel, data: GyroData, theta) -> Bounds:
    """The Cramér–Rao bounds of ``data`` at the true parameters ``theta`` (B, n_params)."""
    return bounds(model, information(model, data, theta), theta, data.noise_sd)
