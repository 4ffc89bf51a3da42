"""The posterior (Van Trees) bounds of the gyro data under priors on the calibration.

With priors on the calibration (`calibration.Priors`: zero-mean Gaussians), the posterior
(Bayesian, Van Trees) information is J_B = F + P, P = diag(1 / sigma_p^2) on the parameters
with a prior (none on the inertia, the c.m. and the initial rates). Its inverse bounds the
error covariance of any estimator; the inertia's block of J_B^-1 is the Schur complement over
the nuisance parameters. `posterior_bounds` reports, in percent (`POSTERIOR_FIGURES`),

    posterior_I      = sqrt(trace C_II) / |theta_I|,
    posterior_shape  = sqrt(trace(G_s C_II G_s^T)) / |s|,  s = theta_I / trace(I),
                       G_s = ds/dtheta_I = (I_6 - s e^T) / trace(I), e = [1 1 1 0 0 0],
    posterior_R      = sqrt(trace C_RR) / |R|  (0 without the c.m.),
    posterior_Iinv_m = sqrt(sum_c trace(A_c C A_c^T) / sum_c |a_c|^2),  a_c = I^-1 m_c,
                       A_c = da_c/dtheta, over the fired command groups c (as
                       `augmented.acceleration_error` scores eps(I^-1 m)).

Used by `estimation.map` and `estimation.ml` (the bounds at a fit), agents/estimators.py,
massprops/reproduce.py and scripts/priors_price.py; `engine.info` takes `POSTERIOR_FIGURES`
from here, and the engine follows the same bounds as an episode runs through
`running_posterior` (which takes `inertia_bound_figures` from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from massprops_env.core.information.data import GyroData, OutputErrorModel, checked_theta
from massprops_env.core.information.fisher import FISHER_RANK_TOL, full_information
from massprops_env.core.information.linalg import cholesky_in_place, pivoted_rank
from massprops_env.core.information.passes import group_commands, inertia_of
from massprops_env.core.world.calibration import Priors


class BoundTargets(NamedTuple):
    """What `posterior_bounds` needs beyond the information: the fired command groups.

    Attributes:
        valid: 1 for a group that fired, 0 for padding (C,).
        group_jets: the jets of each group, 0/1 (C, n_jets) (none without jet calibration).
        group_moment: each group's moment about the c.m. at theta, N m (C, 3).
        group_force: each group's net force at theta, N (C, 3).
        jet_forcing: the jets' dm/dp at the c.m. (n_jets, 3, 3) (`jet_forcing_at`).
    """

    valid: np.ndarray
    group_jets: np.ndarray
    group_moment: np.ndarray
    group_force: np.ndarray
    jet_forcing: np.ndarray


POSTERIOR_FIGURES = ("posterior_I", "posterior_shape", "posterior_R", "posterior_Iinv_m")
"""What `posterior_bounds` writes, in this order (percent)."""


@njit(cache=True)
def posterior_bounds(fisher, theta, layout, precision, free, targets, out, covariance) -> int:
    """The posterior (Van Trees) bounds of J_B = F + P over the free parameters.

    Args:
        fisher: F = J^T J / s^2 of every parameter (n, n) (1/units^2).
        theta: the parameters the bounds are relative to (n,), SI units.
        layout: the model's `PassLayout` (where the blocks sit).
        precision: 1 / prior SD^2 of every parameter (n,) (0: no prior).
        free: which parameters are estimated (n,) bool (the others are known exactly).
        targets: the fired command groups (`BoundTargets`), for posterior_Iinv_m.
        out: receives [posterior_I, posterior_shape, posterior_R, posterior_Iinv_m] in
            percent (module docstring; posterior_R is 0 without the c.m., posterior_Iinv_m 0
            without a fired group); all inf if J_B is singular.
        covariance: if not empty (n, n), receives J_B^-1 (zero rows and columns for the
            known parameters; inf on the diagonal of the free ones if singular).

    Returns:
        the numerical rank of J_B (scaled to a unit diagonal; `FISHER_RANK_TOL`); full rank is the
        number of free parameters.
    """
    index = np.flatnonzero(free)
    p = index.shape[0]
    fisher_free = np.empty((p, p))
    for i in range(p):
        for j in range(p):
            fisher_free[i, j] = fisher[index[i], index[j]]
    return free_bounds(fisher_free, index, theta, layout, precision, targets, out, covariance)


@njit(cache=True)
def free_bounds(fisher_free, index, theta, layout, precision, targets, out, covariance) -> int:
    """`posterior_bounds` from the free parameters' information ``fisher_free`` (p, p),
    ``index`` (p,) saying which parameters they are (ascending)."""
    n = theta.shape[0]
    p = index.shape[0]
    where = np.full(n, -1)
    for i in range(p):
        where[index[i]] = i
    scale = np.empty(p)
    g = np.empty((p, p))
    for i in range(p):
        d = fisher_free[i, i] + precision[index[i]]
        scale[i] = 1.0 / math.sqrt(d) if d > 0.0 else 1.0
    for i in range(p):
        for j in range(p):
            g[i, j] = fisher_free[i, j] * scale[i] * scale[j]
        g[i, i] += precision[index[i]] * scale[i] * scale[i]
    backup = g.copy()
    top = 0.0
    for i in range(p):
        top = max(top, g[i, i])
    for k in range(out.shape[0]):
        out[k] = np.inf
    if covariance.shape[0] > 0:
        covariance[:, :] = 0.0
        for i in range(p):
            covariance[index[i], index[i]] = np.inf
    if not (top > 0.0 and cholesky_in_place(g, p, FISHER_RANK_TOL * top)):
        return pivoted_rank(backup, FISHER_RANK_TOL)
    # C = D (L^-T L^-1) D with L^-1 by forward substitution.
    linv = np.zeros((p, p))
    for c in range(p):
        for i in range(c, p):
            acc = 1.0 if i == c else 0.0
            for k in range(c, i):
                acc -= g[i, k] * linv[k, c]
            linv[i, c] = acc / g[i, i]
    cov = np.empty((p, p))
    for i in range(p):
        for j in range(i, p):
            acc = 0.0
            for k in range(j, p):
                acc += linv[k, i] * linv[k, j]
            cov[i, j] = cov[j, i] = acc * scale[i] * scale[j]
    if covariance.shape[0] > 0:
        for i in range(p):
            for j in range(p):
                covariance[index[i], index[j]] = cov[i, j]
    # The inertia's (and c.m.'s) block; known entries have no variance.
    n_block = 6 + layout.n_com
    block = np.zeros((n_block, n_block))
    for a in range(n_block):
        for b in range(n_block):
            if where[a] >= 0 and where[b] >= 0:
                block[a, b] = cov[where[a], where[b]]
    inertia_bound_figures(theta, block, layout.n_com, out)
    out[3] = _acceleration_bound(theta, layout, where, cov, targets)
    return p


@njit(cache=True)
def inertia_bound_figures(theta, cov, n_com, out):
    """posterior_I, posterior_shape and posterior_R (0 without the c.m.) of the inertia's
    (and c.m.'s) covariance ``cov`` (6 + n_com square, zero for known entries) into out[:3],
    percent: RMS relative errors of theta_I, of the shape s = theta_I / tr(I) (C_ss = G_s C_II
    G_s^T, G_s = (I_6 - s e^T) / tr) and of the c.m."""
    norm_i, trace_i = 0.0, 0.0
    for a in range(6):
        norm_i += theta[a] ** 2
        trace_i += cov[a, a]
    out[0] = 100.0 * math.sqrt(trace_i / norm_i) if norm_i > 0.0 else 0.0
    trace = theta[0] + theta[1] + theta[2]
    if trace > 0.0:
        gs = np.empty((6, 6))
        norm_s = 0.0
        for a in range(6):
            s_a = theta[a] / trace
            norm_s += s_a * s_a
            for b in range(6):
                gs[a, b] = ((1.0 if a == b else 0.0) - (s_a if b < 3 else 0.0)) / trace
        acc = 0.0
        for a in range(6):
            for b in range(6):
                for c in range(6):
                    acc += gs[a, b] * cov[b, c] * gs[a, c]
        out[1] = 100.0 * math.sqrt(max(acc, 0.0) / norm_s)
    out[2] = 0.0
    if n_com > 0:
        norm_r, trace_r = 0.0, 0.0
        for k in range(6, 9):
            norm_r += theta[k] ** 2
            trace_r += cov[k, k]
        out[2] = 100.0 * math.sqrt(trace_r / norm_r) if norm_r > 0.0 else 0.0


@njit(cache=True, inline="always")
def _inertia_rows(a, inertia_inv, where, basis, rows):
    """d a / d theta_e = -I^-1 E_e a of the free inertia entries e into their columns of
    ``rows`` (3, p), E_e the symmetric unit matrix of entry e."""
    for e in range(6):
        if where[e] < 0:
            continue
        inertia_lever(e, a, basis)
        for r in range(3):
            rows[r, where[e]] = -(
                inertia_inv[r, 0] * basis[0] + inertia_inv[r, 1] * basis[1]
                + inertia_inv[r, 2] * basis[2]
            )  # fmt: skip


@njit(cache=True, inline="always")
def inertia_lever(e, a, basis):
    """E_e a into ``basis`` (3,), E_e the symmetric unit matrix of inertia entry e (the order
    of `params.INERTIA_PARAMETER_NAMES`): how I a moves with entry e."""
    basis[:] = 0.0
    if e < 3:
        basis[e] = a[e]
    else:
        i, j = (0, 1) if e == 3 else ((0, 2) if e == 4 else (1, 2))
        basis[i] = a[j]
        basis[j] = a[i]


@njit(cache=True, inline="always")
def com_lever(k, f0, f1, f2, basis):
    """dm/dR_k = -e_k x F into ``basis`` (3,), N: how the moment about the c.m. R of a net
    force F = (f0, f1, f2) moves with the c.m.'s coordinate k (m = M_origin - R x F)."""
    basis[0], basis[1], basis[2] = 0.0, 0.0, 0.0
    if k == 0:
        basis[1], basis[2] = f2, -f1
    elif k == 1:
        basis[0], basis[2] = -f2, f0
    else:
        basis[0], basis[1] = f1, -f0


@njit(cache=True, inline="always")
def _com_rows(f, inertia_inv, where, basis, rows):
    """d a / d R_k = I^-1 dm/dR_k (m = M_origin - R x F: dm/dR_k = -e_k x F) of the free c.m.
    coordinates into their columns of ``rows``, F = ``f`` the group's net force."""
    for k in range(3):
        if where[6 + k] < 0:
            continue
        basis[0], basis[1], basis[2] = 0.0, 0.0, 0.0
        if k == 0:
            basis[1], basis[2] = f[2], -f[1]
        elif k == 1:
            basis[0], basis[2] = -f[2], f[0]
        else:
            basis[0], basis[1] = f[1], -f[0]
        for r in range(3):
            rows[r, where[6 + k]] = (
                inertia_inv[r, 0] * basis[0] + inertia_inv[r, 1] * basis[1]
                + inertia_inv[r, 2] * basis[2]
            )  # fmt: skip


@njit(cache=True, inline="always")
def _jet_rows(c, targets, jets_at, inertia_inv, where, rows):
    """d a / d p = I^-1 g_p of the free parameters p of group c's jets into their columns of
    ``rows`` (g_p: the jets' dm/dp, ``targets.jet_forcing``)."""
    for j in range(targets.group_jets.shape[1]):
        if targets.group_jets[c, j] == 0.0:
            continue
        for k in range(3):
            at = where[jets_at + 3 * j + k]
            if at < 0:
                continue
            g = targets.jet_forcing[j, k]
            for r in range(3):
                rows[r, at] = (
                    inertia_inv[r, 0] * g[0] + inertia_inv[r, 1] * g[1] + inertia_inv[r, 2] * g[2]
                )


@njit(cache=True)
def _acceleration_bound(theta, layout, where, cov, targets) -> float:
    """100 sqrt(sum_c trace(A_c C A_c^T) / sum_c |a_c|^2), a_c = I^-1 m_c (percent)."""
    inertia, inertia_inv = np.empty((3, 3)), np.empty((3, 3))
    if not inertia_of(theta, inertia, inertia_inv):
        return np.inf
    p = cov.shape[0]
    num, den = 0.0, 0.0
    rows = np.zeros((3, p))
    basis = np.zeros(3)
    for c in range(targets.valid.shape[0]):
        if targets.valid[c] == 0.0:
            continue
        m = targets.group_moment[c]
        a = np.empty(3)
        for r in range(3):
            a[r] = inertia_inv[r, 0] * m[0] + inertia_inv[r, 1] * m[1] + inertia_inv[r, 2] * m[2]
        den += a[0] ** 2 + a[1] ** 2 + a[2] ** 2
        rows[:, :] = 0.0
        _inertia_rows(a, inertia_inv, where, basis, rows)
        if layout.n_com > 0:
            _com_rows(targets.group_force[c], inertia_inv, where, basis, rows)
        if layout.jets_at >= 0 and targets.group_jets.shape[0] > c:
            _jet_rows(c, targets, layout.jets_at, inertia_inv, where, rows)
        for r in range(3):
            for i in range(p):
                if rows[r, i] == 0.0:
                    continue
                acc = 0.0
                for j in range(p):
                    acc += cov[i, j] * rows[r, j]
                num += rows[r, i] * acc
    return 100.0 * math.sqrt(max(num, 0.0) / den) if den > 0.0 else 0.0


@dataclass(frozen=True, eq=False)
class PosteriorBounds:
    """Posterior (Van Trees) bounds of B data sets under Gaussian priors (module docstring).

    Attributes:
        posterior_I: RMS relative bound of the inertia entries, percent (B,) (inf if
            singular).
        posterior_shape: the same for I / trace(I), percent (B,).
        posterior_R: the same for the c.m., percent (B,), None without it.
        posterior_Iinv_m: RMS relative bound of the fired commands' I^-1 m, percent (B,)
            (0 where nothing fired).
        sd: sqrt(diag J_B^-1) of every parameter (B, n_params), SI units: 0 for the known
            ones, inf if singular.
        rank: numerical rank of J_B (`FISHER_RANK_TOL`) (B,).
        singular: J_B has a null direction (B,).
        free: which parameters are estimated (B, n_params) (`free_parameters`).
        covariance: J_B^-1 (B, n_params, n_params), zero rows and columns for the known
            parameters (inf on the free ones' diagonal if singular).
    """

    posterior_I: np.ndarray
    posterior_shape: np.ndarray
    posterior_R: np.ndarray | None
    posterior_Iinv_m: np.ndarray
    sd: np.ndarray
    rank: np.ndarray
    singular: np.ndarray
    free: np.ndarray
    covariance: np.ndarray


def free_parameters(model: OutputErrorModel, data: GyroData, priors: Priors | None) -> np.ndarray:
    """Which parameters are estimated per body (B, n_params) bool: the model's free ones,
    except those with a zero prior SD (known exactly) and the calibration of jets the body
    never fired (the data say nothing of them: they keep their prior)."""
    mask = np.zeros((data.batch, model.n_params), dtype=bool)
    mask[:, model.free] = True
    mask &= (model.prior_sd(priors) != 0.0)[None, :]
    if model.jet_names:
        jets = model.index("jets")
        mask[:, jets] &= np.repeat(data.jets.fired, 3, axis=1)
    return mask


def prior_precision(model: OutputErrorModel, priors: Priors | None) -> np.ndarray:
    """1 / prior SD^2 of every parameter (n_params,): 0 without a prior, and 0 for the
    known ones (they are not free)."""
    sd = model.prior_sd(priors)
    precision = np.zeros(model.n_params)
    has = np.isfinite(sd) & (sd > 0)
    precision[has] = 1.0 / sd[has] ** 2
    return precision


def bound_targets(model: OutputErrorModel, data: GyroData, theta: np.ndarray) -> list:
    """Every body's `BoundTargets` at ``theta`` (B, n_params): its fired command groups with
    their moments about its c.m. (calibrated if the model calibrates the jets, else the
    nominal ones) and net forces."""
    from massprops_env.core.world.calibration import jet_forcing

    out = []
    for b in range(data.batch):
        com = theta[b, 6:9] if model.estimate_com else data.com[b]
        if data.jets is not None:
            jets = data.jets
            used = np.zeros(jets.group_jets.shape[1])
            used[np.unique(jets.labels[b][jets.labels[b] >= 0])] = 1.0
            forcing = jet_forcing(jets.geometry, com)
            group_jets = np.ascontiguousarray(jets.group_jets[b], dtype=float)
            moment, force = np.zeros((used.size, 3)), np.zeros((used.size, 3))
            group_commands(
                theta[b],
                model.index("jets").start if model.jet_names else -1,
                jets.geometry,
                group_jets,
                forcing,
                moment,
                force,
            )
            if not model.jet_names:
                group_jets = np.zeros((used.size, jets.n_jets))
        else:
            pairs = np.concatenate([data.moment_origin[b], data.force[b]], axis=1)
            unique = np.unique(pairs[np.any(pairs != 0.0, axis=1)], axis=0)
            used = np.ones(unique.shape[0])
            force = np.ascontiguousarray(unique[:, 3:])
            moment = unique[:, :3] - np.cross(com, force)
            group_jets, forcing = np.zeros((used.size, 0)), np.zeros((0, 3, 3))
        out.append(BoundTargets(used, group_jets, np.ascontiguousarray(moment), force, forcing))
    return out


def posterior(
    model: OutputErrorModel, data: GyroData, theta, priors: Priors | None, jtj=None
) -> PosteriorBounds:
    """The posterior bounds of ``data`` at the parameters ``theta`` (B, n_params) (the true
    ones, for the bound on any estimator) with ``priors`` on the calibration; ``jtj``: the
    models' full J^T J (B, n_params, n_params) if already known (`full_information`)."""
    theta = checked_theta(model, data, theta)
    data.check_fit(model)
    if not data.noise_sd > 0:
        raise ValueError("the posterior bound needs the gyro noise SD (data.noise_sd > 0)")
    if jtj is None:
        jtj = full_information(model, data, theta)
    free = free_parameters(model, data, priors)
    precision = prior_precision(model, priors)
    layout = model.layout(data.dt, data.n_substeps)
    figures = np.empty((data.batch, 4))
    cov = np.empty((data.batch, model.n_params, model.n_params))
    rank = np.empty(data.batch, dtype=np.int64)
    for b, targets in enumerate(bound_targets(model, data, theta)):
        fisher = np.ascontiguousarray(jtj[b]) / data.noise_sd**2
        rank[b] = posterior_bounds(
            fisher, theta[b], layout, precision, free[b], targets, figures[b], cov[b]
        )
    sd = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    singular = rank < free.sum(axis=1)
    return PosteriorBounds(
        posterior_I=figures[:, 0],
        posterior_shape=figures[:, 1],
        posterior_R=figures[:, 2] if model.estimate_com else None,
        posterior_Iinv_m=figures[:, 3],
        sd=sd,
        rank=rank,
        singular=singular,
        free=free,
        covariance=cov,
    )
