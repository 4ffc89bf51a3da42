"""Rate-gyro model: samples of the true body rates plus white Gaussian noise and a constant bias."""

from __future__ import annotations

import numpy as np

from massprops_env.core.params import GyroParams


def gyro_noise(
    rng: np.random.Generator | None, shape: tuple[int, ...], gyro: GyroParams
) -> np.ndarray:
    """Noise plus bias to add to true rates of the given shape (..., 3), rad/s.

    The noise is drawn from ``rng`` (the caller's generator, so that a seed reproduces it);
    with ``gyro.noise_sd == 0`` no draw is made and ``rng`` may be None.
    """
    if shape[-1] != 3:
        raise ValueError(f"gyro samples must end in an axis of 3 rates, got shape {shape}")
    if gyro.noise_sd == 0.0:
        return np.broadcast_to(gyro.bias, shape).copy()
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"a noisy gyro needs a numpy.random.Generator, got {type(rng).__name__}")
    noise = rng.standard_normal(shape)
    noise *= gyro.noise_sd
    noise += gyro.bias
    return noise


def measure(
    true_rates: np.ndarray, gyro: GyroParams, rng: np.random.Generator | None
) -> np.ndarray:
    """Gyro samples of ``true_rates`` (..., 3) rad/s: true + bias + N(0, noise_sd^2) per axis."""
    true_rates = np.asarray(true_rates, dtype=float)
    return true_rates + gyro_noise(rng, true_rates.shape, gyro)
