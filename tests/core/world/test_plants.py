import numpy as np
import pytest

from massprops_env.core.physics.params import check_physical_inertia
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.plants import PlantDistribution, axis_angle_rotation

NOMINAL = SaferModel().nominal


def test_draws_are_physical_and_within_the_documented_spread():
    dist = PlantDistribution(NOMINAL, moment_spread=0.3, axis_tilt=np.deg2rad(20), com_offset=0.05)
    rng = np.random.default_rng(0)
    nominal_moments = np.linalg.eigvalsh(NOMINAL.inertia)
    for _ in range(2000):
        plant = dist.sample(rng)
        moments = check_physical_inertia(plant.inertia)  # raises if not physical
        # The moments are a permutation-free scaling: each within the spread of its nominal one.
        ratio = moments / nominal_moments
        assert np.all(ratio > 0.7 - 1e-9) and np.all(ratio < 1.3 + 1e-9)
        assert np.all(np.abs(plant.com - NOMINAL.com) <= 0.05)


def test_tilt_is_bounded_by_axis_tilt():
    dist = PlantDistribution(NOMINAL, moment_spread=0.0, axis_tilt=np.deg2rad(10), com_offset=0.0)
    rng = np.random.default_rng(1)
    _, nominal_axes = np.linalg.eigh(NOMINAL.inertia)
    for _ in range(200):
        inertia, _ = dist.sample_arrays(rng)
        _, axes = np.linalg.eigh(inertia)
        # Without scaling the moments are Table 2's; each axis turns by at most 10 deg.
        cosines = np.abs(np.sum(axes * nominal_axes, axis=0))
        assert np.all(np.rad2deg(np.arccos(np.minimum(cosines, 1.0))) <= 10 + 1e-6)


def test_same_seed_same_plant_and_zero_spread_is_nominal():
    dist = PlantDistribution(NOMINAL)
    a = dist.sample(np.random.default_rng(5))
    b = dist.sample(np.random.default_rng(5))
    np.testing.assert_array_equal(a.inertia, b.inertia)
    assert not np.allclose(a.inertia, NOMINAL.inertia)
    fixed = PlantDistribution(NOMINAL, 0.0, 0.0, 0.0).sample(np.random.default_rng(5))
    np.testing.assert_allclose(fixed.inertia, NOMINAL.inertia, atol=1e-12)


def test_rotation_is_orthonormal():
    rot = axis_angle_rotation(np.array([0.0, 0.6, 0.8]), 0.7)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(rot) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"moment_spread": 0.6}, "moment_spread"),
        ({"axis_tilt": 2.0}, "axis_tilt"),
        ({"com_offset": -1}, "com_offset"),
    ],
)
def test_bad_distribution_is_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PlantDistribution(NOMINAL, **kwargs)


def test_the_crew_population_of_a_spread_is_made_once_and_widened():
    from massprops_env.core.world.plants import crew_population
    from massprops_env.core.world.population import CrewPopulation

    assert crew_population(1.0) is crew_population(1.0)
    assert crew_population(1.0).stature_range == CrewPopulation().stature_range
    wide = crew_population(1.5)
    assert wide.stature_range == CrewPopulation().widened(1.5).stature_range
    assert wide.stature_range[0] < CrewPopulation().stature_range[0]
    for spread in (0.99, float("nan")):
        with pytest.raises(ValueError, match="population_spread"):
            crew_population(spread)
