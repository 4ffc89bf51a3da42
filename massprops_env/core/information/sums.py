"""The information of the calibrated model from a few sums over the gyro samples.

The sensitivities of every parameter are linear maps of a few integrated columns psi_k (3, q)
(`passes` module docstring: inertia, c.m., the torque's response, 3 per response unit, the
initial rates), and the output-side ones (gyro matrix, bias) are analytic in the rates. So
J^T J of every parameter is T^T Gamma T, with Gamma the Gram of the extended columns
[G psi | D | b] (`InformationSums`, `information_from_sums`) and T the sparse map from them
to the parameters (`parameter_transform`).

Used by `passes` (`calibrated_pass`) and by `engine.kernel` (`add_gram`: the env's running
information of the data so far).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


@njit(cache=True, fastmath={"reassoc", "contract"})
def add_gram(block, m, jtj):
    """jtj += B B^T over the first ``m`` columns of ``block`` (p, M): the information of m
    rows of sensitivities stored as columns (contiguous, so the dot products vectorize;
    reassociating their sums is what lets them)."""
    p = block.shape[0]
    for i in range(p):
        for j in range(i, p):
            acc = 0.0
            for k in range(m):
                acc += block[i, k] * block[j, k]
            jtj[i, j] += acc
            if j != i:
                jtj[j, i] += acc


class InformationSums(NamedTuple):
    """Sums over gyro samples from which the information of every parameter follows
    (`information_from_sums`). psi_k (3, q) are the integrated sensitivity columns at sample
    k (`psi_columns`: inertia, c.m., the torque's response, 3 per response unit, initial rates),
    G the gyro matrix and w_k the rates (rad/s).

    Attributes:
        gram: sum_k (G psi_k)^T (G psi_k) (q, q), symmetric.
        rate_cross: sum_k w_k[c] (G psi_k)[r, i] at [3 r + c, i] (9, q).
        sens_sum: sum_k (G psi_k) (3, q).
        rate_gram: sum_k w_k w_k^T (3, 3).
        rate_sum: sum_k w_k (3,).
        count: the number of samples summed, in a (1,) array (the sample at rest counts).
    """

    gram: np.ndarray
    rate_cross: np.ndarray
    sens_sum: np.ndarray
    rate_gram: np.ndarray
    rate_sum: np.ndarray
    count: np.ndarray


@njit(cache=True)
def new_sums(q):
    """Zero `InformationSums` for q integrated columns."""
    return InformationSums(
        np.zeros((q, q)),
        np.zeros((9, q)),
        np.zeros((3, q)),
        np.zeros((3, 3)),
        np.zeros(3),
        np.zeros(1),
    )


@njit(cache=True, inline="always")
def add_rates(sums, gs, w):
    """Add one sample's output-side terms to ``sums`` (all but the Gram, which `add_gram`
    adds from a block of samples' rows): ``gs`` = G psi_k (3, q), ``w`` = w_k (3,)."""
    q = gs.shape[1]
    cross, ssum = sums.rate_cross, sums.sens_sum
    for r in range(3):
        for c in range(3):
            wc = w[c]
            row = cross[3 * r + c]
            for i in range(q):
                row[i] += gs[r, i] * wc
        for i in range(q):
            ssum[r, i] += gs[r, i]
    for r in range(3):
        for c in range(3):
            sums.rate_gram[r, c] += w[r] * w[c]
        sums.rate_sum[r] += w[r]
    sums.count[0] += 1.0


@njit(cache=True, inline="always")
def stage_rows(gs, block, at):
    """Copy G psi_k (3, q) into the columns at, at+1, at+2 of ``block`` (q, M), the rows
    `add_gram` folds into the Gram in one pass."""
    for r in range(3):
        for i in range(gs.shape[1]):
            block[i, at + r] = gs[r, i]


GRAM_BLOCK = 64
"""Samples whose rows are folded into the Gram at once (vectorized dot products)."""


@njit(cache=True, inline="always")
def psi_columns(layout, n_units):
    """Where the integrated columns sit: (torque's response, first unit, initial rates, q)."""
    col_torque = 6 + layout.n_com
    col_units = col_torque + layout.n_torque
    col_w0 = col_units + 3 * n_units
    return col_torque, col_units, col_w0, col_w0 + 3 * layout.has_w0


@njit(cache=True, inline="always")
def block_offsets(layout):
    """Where the torque, the initial rates and the bias sit in theta (-1 if absent)."""
    base = 6 + layout.n_com
    torque_at = base if layout.n_torque > 0 else -1
    base += layout.n_torque
    w0_at = base if layout.has_w0 > 0 else -1
    base += 3 * layout.has_w0
    bias_at = base if layout.has_bias > 0 else -1
    return torque_at, w0_at, bias_at


@njit(cache=True)
def parameter_transform(layout, n_params, n_units, unit_jets, forcing, transform):
    """The map T from the extended columns [psi (q) | D (9) | b (3)] to the parameters'
    sensitivity columns, into ``transform`` (m, n_params): dy/dtheta_p = sum_e E_e T[e, p]
    (zeroed first). Jet parameter p of jet j: sum over the units u containing j of
    psi_u g_p (``forcing`` (n_jets, 3, 3) at the c.m.)."""
    col_torque, col_units, col_w0, q = psi_columns(layout, n_units)
    torque_at, w0_at, bias_at = block_offsets(layout)
    transform[:, :] = 0.0
    for i in range(6 + layout.n_com):
        transform[i, i] = 1.0
    for r in range(3):
        if torque_at >= 0:
            transform[col_torque + r, torque_at + r] = 1.0
        if w0_at >= 0:
            transform[col_w0 + r, w0_at + r] = 1.0
    ext = q
    if layout.gyro_at >= 0:
        for e in range(9):
            transform[ext + e, layout.gyro_at + e] = 1.0
        ext += 9
    if bias_at >= 0:
        for r in range(3):
            transform[ext + r, bias_at + r] = 1.0
    if layout.jets_at >= 0:
        for u in range(n_units):
            for j in range(unit_jets.shape[1]):
                if unit_jets[u, j] == 0.0:
                    continue
                for k in range(3):
                    p = layout.jets_at + 3 * j + k
                    for r in range(3):
                        transform[col_units + 3 * u + r, p] += forcing[j, k, r]


@njit(cache=True)
def _extended_gram(sums, has_gyro, has_bias, gram):
    """The Gram matrix (m, m) of the extended columns [G psi | D | b] from ``sums``:
    dy/dD_rc = e_r w_c, dy/db = I_3."""
    q = sums.gram.shape[0]
    for i in range(q):
        for j in range(q):
            gram[i, j] = sums.gram[i, j]
    ext = q
    if has_gyro:
        for i in range(q):
            for e in range(9):
                gram[i, q + e] = gram[q + e, i] = sums.rate_cross[e, i]
        for r in range(3):
            for c in range(3):
                for r2 in range(3):
                    for c2 in range(3):
                        value = sums.rate_gram[c, c2] if r == r2 else 0.0
                        gram[q + 3 * r + c, q + 3 * r2 + c2] = value
        ext += 9
    if has_bias:
        for i in range(q):
            for r in range(3):
                gram[i, ext + r] = gram[ext + r, i] = sums.sens_sum[r, i]
        if has_gyro:
            for r in range(3):
                for c in range(3):
                    for r2 in range(3):
                        value = sums.rate_sum[c] if r == r2 else 0.0
                        gram[q + 3 * r + c, ext + r2] = gram[ext + r2, q + 3 * r + c] = value
        for r in range(3):
            for r2 in range(3):
                gram[ext + r, ext + r2] = sums.count[0] if r == r2 else 0.0


@njit(cache=True)
def _congruence(transform, gram, out):
    """out = T^T gram T (n, n), skipping T's zeros (T is sparse)."""
    m, n = transform.shape
    gt = np.zeros((m, n))
    for p in range(n):
        for e in range(m):
            t = transform[e, p]
            if t != 0.0:
                for i in range(m):
                    gt[i, p] += gram[i, e] * t
    for p in range(n):
        for p2 in range(p, n):
            acc = 0.0
            for e in range(m):
                t = transform[e, p]
                if t != 0.0:
                    acc += t * gt[e, p2]
            out[p, p2] = acc
            out[p2, p] = acc


@njit(cache=True)
def information_from_sums(sums, layout, n_params, unit_jets, forcing, jtj):
    """J^T J (n_params, n_params) of every parameter from the samples' `InformationSums`
    (the information times the noise variance), into ``jtj``. ``unit_jets`` (U, n_jets):
    the jets of each response unit; ``forcing``: the jets' dm/dp at the c.m. (n_jets, 3, 3)."""
    n_units = unit_jets.shape[0] if layout.jets_at >= 0 else 0
    q = sums.gram.shape[0]
    m = q + (9 if layout.gyro_at >= 0 else 0) + 3 * layout.has_bias
    gram = np.zeros((m, m))
    _extended_gram(sums, layout.gyro_at >= 0, layout.has_bias > 0, gram)
    transform = np.empty((m, n_params))
    parameter_transform(layout, n_params, n_units, unit_jets, forcing, transform)
    _congruence(transform, gram, jtj)
