"""The error figures every estimator is scored by, percent.

- `relative_error`: eps = |theta_hat - theta| / |theta| x 100 %, the paper's figure (on the
  inertia block eps(I), on the c.m. block eps(R));
- `shape_error`: eps of the inertia's shape I / trace(I), which a common thrust scale error
  leaves alone;
- `acceleration_error`: eps(I^-1 m), the RMS relative error of the commands' angular
  accelerations from rest (what a controller uses).
"""

from __future__ import annotations

import numpy as np


def relative_error(theta_hat: np.ndarray, theta_true: np.ndarray) -> np.ndarray:
    """eps = |theta - theta_hat| / |theta| x 100 %, over the last axis."""
    theta_true = np.asarray(theta_true, float)
    return (
        100.0
        * np.linalg.norm(np.asarray(theta_hat) - theta_true, axis=-1)
        / np.linalg.norm(theta_true, axis=-1)
    )


def shape_error(theta_hat, theta_true) -> np.ndarray:
    """Relative error of the inertia's shape I / trace(I) (its 6 entries), percent (...,).

    An estimate without a positive trace (the zero estimate of a body that was never
    excited) has no shape: 100 %, as the zero estimate's eps(I), never NaN.
    """
    theta_hat = np.asarray(theta_hat, float)[..., :6]
    theta_true = np.asarray(theta_true, float)[..., :6]
    trace_hat = theta_hat[..., :3].sum(axis=-1, keepdims=True)
    trace_true = theta_true[..., :3].sum(axis=-1, keepdims=True)
    shapeless = trace_hat[..., 0] <= 0.0
    shape = theta_hat / np.where(trace_hat > 0.0, trace_hat, 1.0)
    return np.where(shapeless, 100.0, relative_error(shape, theta_true / trace_true))


def _checked_acceleration_inputs(inertia_hat, moments_hat, inertia_true, moments_true, valid):
    """The inputs of `acceleration_error` as arrays of the shapes it needs (ValueError
    naming the first that is not)."""
    inertia_hat = np.asarray(inertia_hat, float)
    inertia_true = np.asarray(inertia_true, float)
    moments_hat = np.asarray(moments_hat, float)
    moments_true = np.asarray(moments_true, float)
    valid = np.asarray(valid, bool)
    if moments_true.ndim != 3 or moments_true.shape[2] != 3:
        raise ValueError(f"moments_true must have shape (B, C, 3), got {moments_true.shape}")
    batch, n = moments_true.shape[:2]
    for name, array, shape in (
        ("inertia_hat", inertia_hat, (batch, 3, 3)),
        ("inertia_true", inertia_true, (batch, 3, 3)),
        ("moments_hat", moments_hat, (batch, n, 3)),
        ("valid", valid, (batch, n)),
    ):
        if array.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return inertia_hat, moments_hat, inertia_true, moments_true, valid


def acceleration_error(inertia_hat, moments_hat, inertia_true, moments_true, valid) -> np.ndarray:
    """RMS relative error of the commands' angular accelerations I^-1 m_c, percent (B,):

        100 sqrt(sum_c |Ihat^-1 mhat_c - I^-1 m_c|^2 / sum_c |I^-1 m_c|^2) over valid c.

    Args:
        inertia_hat, inertia_true: (B, 3, 3), kg m^2.
        moments_hat, moments_true: (B, C, 3), N m (about the c.m.).
        valid: the commands to score (B, C) bool; ValueError if a body has none (or all its
            true accelerations are zero), rather than a NaN or a silent 0.
    """
    inertia_hat, moments_hat, inertia_true, moments_true, valid = _checked_acceleration_inputs(
        inertia_hat, moments_hat, inertia_true, moments_true, valid
    )
    accel = []
    for name, inertia, moments in (
        ("inertia_hat", inertia_hat, moments_hat),
        ("inertia_true", inertia_true, moments_true),
    ):
        try:
            accel.append(np.linalg.solve(inertia[:, None], moments[..., None])[..., 0])
        except np.linalg.LinAlgError:
            raise ValueError(f"{name} holds a singular matrix") from None
    accel_hat, accel = accel
    scale = np.sum(np.where(valid[..., None], accel, 0.0) ** 2, axis=(1, 2))
    if np.any(scale == 0.0):
        raise ValueError(
            f"valid: bodies {np.flatnonzero(scale == 0.0).tolist()} have no valid command "
            "with a nonzero true acceleration"
        )
    diff = np.sum(np.where(valid[..., None], accel_hat - accel, 0.0) ** 2, axis=(1, 2))
    return 100.0 * np.sqrt(diff / scale)
