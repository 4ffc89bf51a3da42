import numpy as np
import pytest

from massprops_env.core.physics.params import (
    GyroParams,
    MassProperties,
    inertia_to_theta,
    theta_to_inertia,
)
from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA


def test_table2_is_physical_and_round_trips_through_theta():
    plant = MassProperties(TABLE2_INERTIA, TABLE2_COM)
    np.testing.assert_array_equal(plant.theta[:6], [50.07, 52.66, 20.07, 3.5, -7.4, 2.1])
    again = MassProperties.from_theta(plant.theta)
    np.testing.assert_array_equal(again.inertia, plant.inertia)
    np.testing.assert_array_equal(again.com, plant.com)
    np.testing.assert_array_equal(
        theta_to_inertia(inertia_to_theta(TABLE2_INERTIA)), TABLE2_INERTIA
    )


def test_parameters_are_read_only():
    plant = MassProperties(TABLE2_INERTIA, TABLE2_COM)
    with pytest.raises(ValueError):
        plant.inertia[0, 0] = 1.0
    with pytest.raises(AttributeError):
        plant.com = np.zeros(3)


@pytest.mark.parametrize(
    ("inertia", "message"),
    [
        (np.diag([1.0, 2.0, -3.0]), "positive definite"),
        (np.diag([1.0, 1.0, 3.0]), "triangle inequality"),
        ([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "symmetric"),
        (np.diag([1.0, np.nan, 1.0]), "finite"),
        (np.eye(2), r"shape \(3, 3\)"),
        ("heavy", "numeric"),
    ],
)
def test_non_physical_inertia_is_refused_with_the_reason(inertia, message):
    with pytest.raises(ValueError, match=message):
        MassProperties(inertia)


def test_bad_com_and_theta_are_named():
    with pytest.raises(ValueError, match="com must have shape"):
        MassProperties(TABLE2_INERTIA, [0.0, 1.0])
    with pytest.raises(ValueError, match="com must be finite"):
        MassProperties(TABLE2_INERTIA, [0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="theta must have 6 or 9"):
        MassProperties.from_theta(np.ones(7))


def test_gyro_defaults_are_the_papers_and_bad_values_are_named():
    gyro = GyroParams()
    assert gyro.dt == pytest.approx(0.02)
    assert np.rad2deg(gyro.noise_sd) == pytest.approx(0.1)
    assert np.all(gyro.bias == 0)
    assert GyroParams.from_degrees(50, 0.2, (1, 0, 0)).bias[0] == pytest.approx(np.pi / 180)
    with pytest.raises(ValueError, match="rate_hz"):
        GyroParams(rate_hz=0)
    with pytest.raises(ValueError, match="noise_sd"):
        GyroParams(noise_sd=-1.0)
    with pytest.raises(ValueError, match="bias must have shape"):
        GyroParams(bias=[0.0])
