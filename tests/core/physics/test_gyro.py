import numpy as np
import pytest

from massprops_env.core.physics.gyro import gyro_noise, measure
from massprops_env.core.physics.params import GyroParams


def test_noise_has_the_specified_sd_and_is_white():
    gyro = GyroParams()
    noise = gyro_noise(np.random.default_rng(1), (100_000, 3), gyro)
    assert np.std(noise, axis=0) == pytest.approx([gyro.noise_sd] * 3, rel=0.01)
    assert np.abs(np.mean(noise, axis=0)).max() < 5 * gyro.noise_sd / np.sqrt(100_000)
    lag1 = np.mean(noise[1:] * noise[:-1]) / gyro.noise_sd**2
    assert abs(lag1) < 0.02
    assert abs(np.corrcoef(noise[:, 0], noise[:, 1])[0, 1]) < 0.02


def test_same_generator_seed_same_samples():
    rates = np.ones((10, 3))
    a = measure(rates, GyroParams(), np.random.default_rng(7))
    b = measure(rates, GyroParams(), np.random.default_rng(7))
    c = measure(rates, GyroParams(), np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_bias_is_added_and_noise_free_needs_no_generator():
    gyro = GyroParams(noise_sd=0.0, bias=[0.01, -0.02, 0.0])
    np.testing.assert_array_equal(measure(np.zeros((4, 3)), gyro, None), np.tile(gyro.bias, (4, 1)))


def test_noisy_gyro_needs_a_generator():
    with pytest.raises(ValueError, match="Generator"):
        measure(np.zeros((4, 3)), GyroParams(), None)
    with pytest.raises(ValueError, match="axis of 3"):
        gyro_noise(np.random.default_rng(0), (4, 2), GyroParams())
