"""Rigid-body rotational dynamics (Eq. 1), fixed-step RK4, batched over many bodies.

    I w' + w x I w = M,    M = sum_i rho_i x F_i  (moment about the c.m., N m)

w: body rates, rad/s; I: inertia about the c.m., kg m^2. Jets are body-fixed and held constant
over each gyro sample interval, so M is constant over every RK4 step and the integration is
smooth inside an interval. Translation does not feed back into rotation (the paper's model).

The per-sample kernels are compiled with numba and shared by the reproduction, the single env
and the vector env.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _rates_dot(w0, w1, w2, inertia, inertia_inv, m0, m1, m2):
    """w' = I^-1 (M - w x I w), component by component (rad/s^2)."""
    h0 = inertia[0, 0] * w0 + inertia[0, 1] * w1 + inertia[0, 2] * w2
    h1 = inertia[1, 0] * w0 + inertia[1, 1] * w1 + inertia[1, 2] * w2
    h2 = inertia[2, 0] * w0 + inertia[2, 1] * w1 + inertia[2, 2] * w2
    r0 = m0 - (w1 * h2 - w2 * h1)
    r1 = m1 - (w2 * h0 - w0 * h2)
    r2 = m2 - (w0 * h1 - w1 * h0)
    return (
        inertia_inv[0, 0] * r0 + inertia_inv[0, 1] * r1 + inertia_inv[0, 2] * r2,
        inertia_inv[1, 0] * r0 + inertia_inv[1, 1] * r1 + inertia_inv[1, 2] * r2,
        inertia_inv[2, 0] * r0 + inertia_inv[2, 1] * r1 + inertia_inv[2, 2] * r2,
    )


@njit(cache=True)
def rk4_sample(w, inertia, inertia_inv, moment, dt, n_substeps, out):
    """Advance rates ``w`` (3,) over one sample interval ``dt`` (s) under a constant ``moment``.

    ``n_substeps`` classical RK4 steps of dt / n_substeps; the result goes to ``out`` (3,).
    """
    h = dt / n_substeps
    w0, w1, w2 = w[0], w[1], w[2]
    m0, m1, m2 = moment[0], moment[1], moment[2]
    for _ in range(n_substeps):
        a0, a1, a2 = _rates_dot(w0, w1, w2, inertia, inertia_inv, m0, m1, m2)
        b0, b1, b2 = _rates_dot(
            w0 + 0.5 * h * a0,
            w1 + 0.5 * h * a1,
            w2 + 0.5 * h * a2,
            inertia,
            inertia_inv,
            m0,
            m1,
            m2,
        )
        c0, c1, c2 = _rates_dot(
            w0 + 0.5 * h * b0,
            w1 + 0.5 * h * b1,
            w2 + 0.5 * h * b2,
            inertia,
            inertia_inv,
            m0,
            m1,
            m2,
        )
        d0, d1, d2 = _rates_dot(
            w0 + h * c0, w1 + h * c1, w2 + h * c2, inertia, inertia_inv, m0, m1, m2
        )
        w0 += h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        w1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        w2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    out[0], out[1], out[2] = w0, w1, w2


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
