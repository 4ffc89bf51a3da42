"""Rigid-body rotational dynamics (Eq. 1), fixed-step RK4, batched over many bodies.

    I w' + w x I w = M,    M = sum_i rho_i x F_i  (moment about the c.m., N m)

w: body rates, rad/s; I: inertia about the c.m., kg m^2. Jets are body-fixed and held constant
over each gyro sample interval, so M is constant over every RK4 step and the integration is
smooth inside an interval. Translation does not feed back into rotation (the paper's model).

The per-sample kernels are compiled with numba and shared by the reproduction, the single env
and the vector env.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def matrix_entries(a):
    """A 3x3 array's entries as a 9-tuple, row by row: the form the RK4 kernels take, so that
    a loop over samples keeps them in registers instead of handing an array to every call."""
    return (a[0, 0], a[0, 1], a[0, 2], a[1, 0], a[1, 1], a[1, 2], a[2, 0], a[2, 1], a[2, 2])


@njit(cache=True, inline="always")
def _rates_dot(w0, w1, w2, inertia, inertia_inv, m0, m1, m2):
    """w' = I^-1 (M - w x I w), component by component (rad/s^2); ``inertia`` and
    ``inertia_inv`` are 9-tuples (`matrix_entries`)."""
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = inertia
    j00, j01, j02, j10, j11, j12, j20, j21, j22 = inertia_inv
    h0 = i00 * w0 + i01 * w1 + i02 * w2
    h1 = i10 * w0 + i11 * w1 + i12 * w2
    h2 = i20 * w0 + i21 * w1 + i22 * w2
    r0 = m0 - (w1 * h2 - w2 * h1)
    r1 = m1 - (w2 * h0 - w0 * h2)
    r2 = m2 - (w0 * h1 - w1 * h0)
    return (
        j00 * r0 + j01 * r1 + j02 * r2,
        j10 * r0 + j11 * r1 + j12 * r2,
        j20 * r0 + j21 * r1 + j22 * r2,
    )


@njit(cache=True, inline="always")
def _rk4_substep(w, inertia, inertia_inv, m, h):
    """One classical RK4 step of length h (s) from the rates ``w`` under a constant moment
    ``m`` (both 3-tuples; ``inertia`` and ``inertia_inv`` as 9-tuples, `matrix_entries`).

    Returns the new rates and the four stages as (rates, rates' derivative) pairs, which the
    sensitivities are integrated at (`rk4_sensitivity_sample`).
    """
    w0, w1, w2 = w
    m0, m1, m2 = m
    a0, a1, a2 = _rates_dot(w0, w1, w2, inertia, inertia_inv, m0, m1, m2)
    x0, x1, x2 = w0 + 0.5 * h * a0, w1 + 0.5 * h * a1, w2 + 0.5 * h * a2
    b0, b1, b2 = _rates_dot(x0, x1, x2, inertia, inertia_inv, m0, m1, m2)
    y0, y1, y2 = w0 + 0.5 * h * b0, w1 + 0.5 * h * b1, w2 + 0.5 * h * b2
    c0, c1, c2 = _rates_dot(y0, y1, y2, inertia, inertia_inv, m0, m1, m2)
    z0, z1, z2 = w0 + h * c0, w1 + h * c1, w2 + h * c2
    d0, d1, d2 = _rates_dot(z0, z1, z2, inertia, inertia_inv, m0, m1, m2)
    new = (
        w0 + h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
        w1 + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        w2 + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
    )
    stages = (
        (w0, w1, w2, a0, a1, a2),
        (x0, x1, x2, b0, b1, b2),
        (y0, y1, y2, c0, c1, c2),
        (z0, z1, z2, d0, d1, d2),
    )
    return new, stages


@njit(cache=True, inline="always")
def rk4_rates(rates, inertia, inertia_inv, moment, dt, n_substeps):
    """The rates ``rates`` (w0, w1, w2) advanced over one sample interval ``dt`` (s) under a
    constant ``moment`` (m0, m1, m2) about the c.m.: ``n_substeps`` classical RK4 steps of
    dt / n_substeps. Scalars in and out (``inertia`` and ``inertia_inv`` as 9-tuples,
    `matrix_entries`), so that a compiled loop over samples keeps them in registers (the
    env's step inlines it)."""
    h = dt / n_substeps
    w0, w1, w2 = rates
    m0, m1, m2 = moment
    for _ in range(n_substeps):
        (w0, w1, w2), _stages = _rk4_substep((w0, w1, w2), inertia, inertia_inv, (m0, m1, m2), h)
    return w0, w1, w2


@njit(cache=True)
def rk4_sample(w, inertia, inertia_inv, moment, dt, n_substeps, out):
    """Advance rates ``w`` (3,) over one sample interval ``dt`` (s) under a constant ``moment``.

    ``n_substeps`` classical RK4 steps of dt / n_substeps (`rk4_rates`); the result goes to
    ``out`` (3,).
    """
    out[0], out[1], out[2] = rk4_rates(
        (w[0], w[1], w[2]), matrix_entries(inertia), matrix_entries(inertia_inv),
        (moment[0], moment[1], moment[2]), dt, n_substeps,
    )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Sensitivities: dw/dtheta by the variational equations, RK4 at the rates' own stages
# ----------------------------------------------------------------------------------------------
# A sensitivity block S = dw/dtheta is (3, n) with its columns in this order: the six inertia
# entries [I11 I22 I33 I12 I13 I23]; the c.m. [Rx Ry Rz] if ``n_com`` = 3; then one column per
# column of the held ``forcing`` (3, f): parameters p that enter the moment about the c.m.
# linearly, with dM/dp = forcing[:, j] over the sample interval (a constant disturbance torque:
# the identity; a jet's thrust scale: that jet's moment while it fires, else 0); then any
# further columns with no forcing term (the sensitivities to the initial rates, which start as
# the identity). n is a multiple of 3.
#
# With f(w, theta) = I^-1 (M - w x I w) the variational equations are S' = A S + B,
#     A s = I^-1 ((I w) x s - w x (I s))                          (df/dw)
#     B_j = -I^-1 (E_j w' + w x E_j w)   for inertia entry j      (I = sum_j I_j E_j)
#     B_k = -I^-1 (e_k x F)              for the c.m. R_k         (M = M_origin - R x F)
#     B_p = I^-1 dM/dp                   for a forcing parameter.
# Integrated by RK4 at the stages of the rates' own RK4 step, they are the exact derivatives of
# the RK4 rates (a Runge-Kutta method commutes with differentiation).


class Held(NamedTuple):
    """What the jets (and the environment) hold over one sample interval.

    Attributes:
        moment: the moment about the c.m., N m (3,).
        force: the jets' net force, N (3,) (it drives the c.m. columns).
        forcing: dM/dp of the forcing parameters, (3, f) (N m per unit of each parameter).
    """

    moment: np.ndarray
    force: np.ndarray
    forcing: np.ndarray


class Integration(NamedTuple):
    """The fixed-step RK4 of one sample interval: ``n_substeps`` steps of ``dt`` / n_substeps
    (dt in s)."""

    dt: float
    n_substeps: int


@njit(cache=True, inline="always")
def _stage_terms(stage, inertia, inertia_inv, held, n_com, st, work):
    """Write stage ``st``'s terms of Z' = M I^-1 Z + b (Z = I S, see `_sensitivity_substep`):
    M I^-1 into work[st, :, :3], with M = [I w]x - [w]x I (so A = I^-1 M), and the forcing b
    (B = I^-1 b) into work[st, :, 3:]. ``stage`` is (w0, w1, w2, w0', w1', w2') at the stage."""
    w0, w1, w2, d0, d1, d2 = stage
    h0 = inertia[0, 0] * w0 + inertia[0, 1] * w1 + inertia[0, 2] * w2
    h1 = inertia[1, 0] * w0 + inertia[1, 1] * w1 + inertia[1, 2] * w2
    h2 = inertia[2, 0] * w0 + inertia[2, 1] * w1 + inertia[2, 2] * w2
    m00 = -(w1 * inertia[2, 0] - w2 * inertia[1, 0])
    m01 = -h2 - (w1 * inertia[2, 1] - w2 * inertia[1, 1])
    m02 = h1 - (w1 * inertia[2, 2] - w2 * inertia[1, 2])
    m10 = h2 - (w2 * inertia[0, 0] - w0 * inertia[2, 0])
    m11 = -(w2 * inertia[0, 1] - w0 * inertia[2, 1])
    m12 = -h0 - (w2 * inertia[0, 2] - w0 * inertia[2, 2])
    m20 = -h1 - (w0 * inertia[1, 0] - w1 * inertia[0, 0])
    m21 = h0 - (w0 * inertia[1, 1] - w1 * inertia[0, 1])
    m22 = -(w0 * inertia[1, 2] - w1 * inertia[0, 2])
    for c in range(3):
        j0, j1, j2 = inertia_inv[0, c], inertia_inv[1, c], inertia_inv[2, c]
        work[st, 0, c] = m00 * j0 + m01 * j1 + m02 * j2
        work[st, 1, c] = m10 * j0 + m11 * j1 + m12 * j2
        work[st, 2, c] = m20 * j0 + m21 * j1 + m22 * j2
    # -(E_j w' + w x E_j w), E_j the symmetric unit matrix of inertia entry j.
    work[st, 0, 3], work[st, 1, 3], work[st, 2, 3] = -d0, -w2 * w0, w1 * w0
    work[st, 0, 4], work[st, 1, 4], work[st, 2, 4] = w2 * w1, -d1, -w0 * w1
    work[st, 0, 5], work[st, 1, 5], work[st, 2, 5] = -w1 * w2, w0 * w2, -d2
    work[st, 0, 6] = w2 * w0 - d1
    work[st, 1, 6] = -(d0 + w2 * w1)
    work[st, 2, 6] = w1 * w1 - w0 * w0
    work[st, 0, 7] = -(d2 + w1 * w0)
    work[st, 1, 7] = w0 * w0 - w2 * w2
    work[st, 2, 7] = w1 * w2 - d0
    work[st, 0, 8] = w2 * w2 - w1 * w1
    work[st, 1, 8] = w0 * w1 - d2
    work[st, 2, 8] = -(d1 + w0 * w2)
    col = 9
    if n_com > 0:  # -(e_k x F)
        force = held.force
        work[st, 0, col], work[st, 1, col], work[st, 2, col] = 0.0, force[2], -force[1]
        work[st, 0, col + 1], work[st, 1, col + 1] = -force[2], 0.0
        work[st, 2, col + 1] = force[0]
        work[st, 0, col + 2], work[st, 1, col + 2] = force[1], -force[0]
        work[st, 2, col + 2] = 0.0
        col += 3
    forcing = held.forcing
    for k in range(forcing.shape[1]):
        for r in range(3):
            work[st, r, col + k] = forcing[r, k]
    col += forcing.shape[1]
    for c in range(col, work.shape[2]):
        for r in range(3):
            work[st, r, c] = 0.0


@njit(cache=True, inline="always")
def _sensitivity_substep(momentum, h, work):
    """RK4 over one step h of Z' = M I^-1 Z + b, Z = I S (so S' = I^-1 (M S + b), the
    variational equations), with the stages' M I^-1 and b in ``work`` (`_stage_terms`).

    Integrating Z = I S instead of S saves one 3x3 product per column and stage (I is
    constant; RK4 commutes with the linear change of variables). Columns are independent given
    the stages, so each triple of columns runs all four stages in registers.
    """
    sixth = h / 6.0
    for c in range(0, momentum.shape[1], 3):
        p0, p1, p2 = momentum[0, c], momentum[1, c], momentum[2, c]
        q0, q1, q2 = momentum[0, c + 1], momentum[1, c + 1], momentum[2, c + 1]
        r0, r1, r2 = momentum[0, c + 2], momentum[1, c + 2], momentum[2, c + 2]
        tp0, tp1, tp2, tq0, tq1, tq2, tr0, tr1, tr2 = p0, p1, p2, q0, q1, q2, r0, r1, r2
        ap0 = ap1 = ap2 = aq0 = aq1 = aq2 = ar0 = ar1 = ar2 = 0.0
        for st in range(4):
            m00, m01, m02 = work[st, 0, 0], work[st, 0, 1], work[st, 0, 2]
            m10, m11, m12 = work[st, 1, 0], work[st, 1, 1], work[st, 1, 2]
            m20, m21, m22 = work[st, 2, 0], work[st, 2, 1], work[st, 2, 2]
            f = 3 + c
            kp0 = m00 * tp0 + m01 * tp1 + m02 * tp2 + work[st, 0, f]
            kp1 = m10 * tp0 + m11 * tp1 + m12 * tp2 + work[st, 1, f]
            kp2 = m20 * tp0 + m21 * tp1 + m22 * tp2 + work[st, 2, f]
            kq0 = m00 * tq0 + m01 * tq1 + m02 * tq2 + work[st, 0, f + 1]
            kq1 = m10 * tq0 + m11 * tq1 + m12 * tq2 + work[st, 1, f + 1]
            kq2 = m20 * tq0 + m21 * tq1 + m22 * tq2 + work[st, 2, f + 1]
            kr0 = m00 * tr0 + m01 * tr1 + m02 * tr2 + work[st, 0, f + 2]
            kr1 = m10 * tr0 + m11 * tr1 + m12 * tr2 + work[st, 1, f + 2]
            kr2 = m20 * tr0 + m21 * tr1 + m22 * tr2 + work[st, 2, f + 2]
            weight = 2.0 if st == 1 or st == 2 else 1.0
            ap0 += weight * kp0
            ap1 += weight * kp1
            ap2 += weight * kp2
            aq0 += weight * kq0
            aq1 += weight * kq1
            aq2 += weight * kq2
            ar0 += weight * kr0
            ar1 += weight * kr1
            ar2 += weight * kr2
            step = h if st == 2 else 0.5 * h  # to the next stage: h/2, h/2, h
            tp0, tp1, tp2 = p0 + step * kp0, p1 + step * kp1, p2 + step * kp2
            tq0, tq1, tq2 = q0 + step * kq0, q1 + step * kq1, q2 + step * kq2
            tr0, tr1, tr2 = r0 + step * kr0, r1 + step * kr1, r2 + step * kr2
        momentum[0, c] = p0 + sixth * ap0
        momentum[1, c] = p1 + sixth * ap1
        momentum[2, c] = p2 + sixth * ap2
        momentum[0, c + 1] = q0 + sixth * aq0
        momentum[1, c + 1] = q1 + sixth * aq1
        momentum[2, c + 1] = q2 + sixth * aq2
        momentum[0, c + 2] = r0 + sixth * ar0
        momentum[1, c + 2] = r1 + sixth * ar1
        momentum[2, c + 2] = r2 + sixth * ar2


SENSITIVITY_FASTMATH = {"contract"}
"""The sensitivity RK4 lets the compiler fuse multiply-adds (faster); its rates then agree
with `rk4_sample`'s to rounding (about 1e-16 relative per step), not bit for bit.
No NaN/inf assumptions are made."""


class RigidBody(NamedTuple):
    """The inertia about the c.m. (3, 3), kg m^2, and its inverse, 1/(kg m^2) (or B of each,
    (B, 3, 3))."""

    inertia: np.ndarray
    inertia_inv: np.ndarray


class VariationalState(NamedTuple):
    """What the sensitivity RK4 advances in place: the rates ``w`` (3,), rad/s, and
    ``momentum`` = I S (3, n), S = dw/dtheta (or B of each, (B, 3) and (B, 3, n))."""

    w: np.ndarray
    momentum: np.ndarray


@njit(cache=True, fastmath=SENSITIVITY_FASTMATH)
def rk4_sensitivity_samples(state, body, held, integration, n_com, rates, rows, work):
    """`rk4_sample` over K sample intervals for the rates and their sensitivities
    S = dw/dtheta together: the one implementation of the variational RK4.

    Advances ``state.w`` (3,) in place as `rk4_sample` would (the same RK4, with fused
    multiply-adds, see `SENSITIVITY_FASTMATH`) for the `RigidBody` ``body`` under the `Held`
    moment, K times (K = ``rates.shape[0]``), each over one `Integration` interval, and the
    sensitivities by RK4 of the variational equations at the same stages (see the section
    comment above): ``state.momentum`` = I S (3, n), advanced in place. Outputs: ``rates``
    (K, 3), the rates after each sample, and ``rows`` (n, 3K), S of sample k in its columns
    3k..3k+2 (S[r, c] at rows[c, 3k + r], the layout of a block of sensitivity rows).
    ``n_com``: 3 if the c.m. columns are present, else 0; ``work`` is scratch of shape
    (4, 3, n + 3). The loop over the samples is in here, so that the arrays change hands once
    per interval rather than once per sample.
    """
    w, momentum, inertia, inertia_inv = state.w, state.momentum, body.inertia, body.inertia_inv
    h = integration.dt / integration.n_substeps
    w0, w1, w2 = w[0], w[1], w[2]
    moment = held.moment
    m0, m1, m2 = moment[0], moment[1], moment[2]
    inertia_t, inertia_inv_t = matrix_entries(inertia), matrix_entries(inertia_inv)
    j00, j01, j02, j10, j11, j12, j20, j21, j22 = inertia_inv_t
    for k in range(rates.shape[0]):
        for _ in range(integration.n_substeps):
            (n0, n1, n2), stages = _rk4_substep(
                (w0, w1, w2), inertia_t, inertia_inv_t, (m0, m1, m2), h
            )
            # Unrolled: indexing the stages' tuple with a loop variable is slow in numba.
            _stage_terms(stages[0], inertia, inertia_inv, held, n_com, 0, work)
            _stage_terms(stages[1], inertia, inertia_inv, held, n_com, 1, work)
            _stage_terms(stages[2], inertia, inertia_inv, held, n_com, 2, work)
            _stage_terms(stages[3], inertia, inertia_inv, held, n_com, 3, work)
            _sensitivity_substep(momentum, h, work)
            w0, w1, w2 = n0, n1, n2
        rates[k, 0], rates[k, 1], rates[k, 2] = w0, w1, w2
        if rows.shape[1] > 0:
            for c in range(momentum.shape[1]):
                z0, z1, z2 = momentum[0, c], momentum[1, c], momentum[2, c]
                rows[c, 3 * k] = j00 * z0 + j01 * z1 + j02 * z2
                rows[c, 3 * k + 1] = j10 * z0 + j11 * z1 + j12 * z2
                rows[c, 3 * k + 2] = j20 * z0 + j21 * z1 + j22 * z2
    w[0], w[1], w[2] = w0, w1, w2


@njit(cache=True, fastmath=SENSITIVITY_FASTMATH)
def rk4_sensitivity_sample(state, body, held, integration, n_com, out, sens, work):
    """`rk4_sensitivity_samples` over one sample: the `VariationalState` ``state`` advanced
    in place, the new rates also into ``out`` (3,), S = I^-1 Z into ``sens`` (3, n)."""
    n = state.momentum.shape[1]
    rates = np.empty((1, 3))
    rows = np.empty((n, 3))
    rk4_sensitivity_samples(state, body, held, integration, n_com, rates, rows, work)
    out[0], out[1], out[2] = rates[0, 0], rates[0, 1], rates[0, 2]
    for c in range(n):
        sens[0, c], sens[1, c], sens[2, c] = rows[c, 0], rows[c, 1], rows[c, 2]


@njit(cache=True)
def propagate_body(w0, inertia, inertia_inv, moments, dt, n_substeps, rates):
    """Rates at the end of each of K sample intervals for one body.

    Args:
        w0: rates at the start, rad/s (3,).
        moments: moment about the c.m. held over each interval, N m (K, 3).
        rates: output, rad/s (K, 3); rates[k] is at the end of interval k.
    """
    w = w0.copy()
    for k in range(moments.shape[0]):
        rk4_sample(w, inertia, inertia_inv, moments[k], dt, n_substeps, rates[k])
        w[:] = rates[k]


def _make_propagate_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(w0, inertia, inertia_inv, moments, dt, n_substeps, rates):
        for b in loop(w0.shape[0]):
            propagate_body(w0[b], inertia[b], inertia_inv[b], moments[b], dt, n_substeps, rates[b])

    return njit(cache=True, parallel=parallel)(kernel)


_propagate_serial = _make_propagate_kernel(parallel=False)
_propagate_parallel = _make_propagate_kernel(parallel=True)


PARALLEL_MIN_BATCH = 32
"""Batches at least this large run on all cores; smaller ones avoid the thread start-up cost."""


def propagate(
    w0: np.ndarray,
    inertia: np.ndarray,
    moments: np.ndarray,
    dt: float,
    n_substeps: int = 1,
    inertia_inv: np.ndarray | None = None,
) -> np.ndarray:
    """Integrate Eq. 1 for B bodies over K sample intervals with fixed-step RK4.

    Args:
        w0: initial rates, rad/s, (B, 3).
        inertia: inertia about the c.m., kg m^2, (B, 3, 3).
        moments: moment about the c.m. held constant over each interval, N m, (B, K, 3).
        dt: sample interval, s.
        n_substeps: RK4 steps per sample interval (>= 1).
        inertia_inv: the inverses of ``inertia`` if already known.

    Returns:
        rates at the end of every interval, rad/s, (B, K, 3).
    """
    w0 = np.ascontiguousarray(w0, dtype=float)
    inertia = np.ascontiguousarray(inertia, dtype=float)
    moments = np.ascontiguousarray(moments, dtype=float)
    if w0.ndim != 2 or w0.shape[1] != 3:
        raise ValueError(f"w0 must have shape (B, 3), got {w0.shape}")
    batch = w0.shape[0]
    if inertia.shape != (batch, 3, 3):
        raise ValueError(f"inertia must have shape ({batch}, 3, 3), got {inertia.shape}")
    if moments.ndim != 3 or moments.shape[0] != batch or moments.shape[2] != 3:
        raise ValueError(f"moments must have shape ({batch}, K, 3), got {moments.shape}")
    if int(n_substeps) != n_substeps or n_substeps < 1:
        raise ValueError(f"n_substeps must be a positive integer, got {n_substeps!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    for name, array in (("w0", w0), ("inertia", inertia), ("moments", moments)):
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} contains NaN or inf")
    if inertia_inv is None:
        inertia_inv = np.linalg.inv(inertia)
    rates = np.empty(moments.shape)
    kernel = _propagate_parallel if batch >= PARALLEL_MIN_BATCH else _propagate_serial
    kernel(
        w0, inertia, np.ascontiguousarray(inertia_inv), moments, float(dt), int(n_substeps), rates
    )
    return rates


def kinetic_energy(w: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Rotational kinetic energy 1/2 w^T I w, J (broadcasts over leading axes)."""
    return 0.5 * np.einsum("...i,...ij,...j->...", w, inertia, w)


def angular_momentum(w: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Angular momentum I w about the c.m. in body axes, N m s."""
    return np.einsum("...ij,...j->...i", inertia, w)
