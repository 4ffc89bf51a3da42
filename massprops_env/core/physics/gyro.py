"""Rate-gyro model: samples of the true body rates plus white Gaussian noise and a constant bias."""

from __future__ import annotations

import numpy as np
from numba import njit

from massprops_env.core.physics.params import GyroParams


@njit(cache=True)
def _fill_noise(rng, out, noise_sd, bias):
    """out[i, c] = N(0, 1) * noise_sd + bias[c], drawn from ``rng`` in order: the same numbers
    as NumPy's ``rng.standard_normal(shape) * noise_sd + bias`` (numba's Generator runs
    NumPy's own algorithms on the same bit generator), about twice as fast."""
    for i in range(out.shape[0]):
        for c in range(3):
            out[i, c] = rng.standard_normal() * noise_sd + bias[c]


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
    noise = np.empty(shape)
    _fill_noise(rng, noise.reshape(-1, 3), gyro.noise_sd, gyro.bias)
    return noise


def measure(
    true_rates: np.ndarray, gyro: GyroParams, rng: np.random.Generator | None
) -> np.ndarray:
    """Gyro samples of ``true_rates`` (..., 3) rad/s: true + bias + N(0, noise_sd^2) per axis."""
    true_rates = np.asarray(true_rates, dtype=float)
    return true_rates + gyro_noise(rng, true_rates.shape, gyro)
