"""simulate_maneuver: a maneuver flown on a batch of plants, by the physics it must obey."""

import numpy as np
import pytest

from massprops_env.core.physics.dynamics import angular_momentum, kinetic_energy
from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver
from massprops_env.core.physics.params import GyroParams, MassProperties
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.physics.simulate import simulate_maneuver

MODEL = SaferModel()
NOMINAL = MODEL.nominal
OFF_CENTRE = MassProperties(NOMINAL.inertia * 1.1, com=np.array([0.02, -0.01, 0.03]))


def _coast_samples(record, start: float) -> np.ndarray:
    """Sample indices from ``start`` (s) to the end, the body coasting throughout."""
    first = round(start / record.dt)
    assert np.all(record.command[first:] == 0)
    return np.arange(first, record.t.size)


@pytest.mark.parametrize("plant", [NOMINAL, OFF_CENTRE], ids=["nominal", "off-centre"])
def test_the_final_coast_conserves_energy_and_angular_momentum(plant):
    record = simulate_maneuver(MANEUVERS["triple"], plant, model=MODEL)
    coast = _coast_samples(record, MANEUVERS["triple"].coast_windows()[0])
    rates = record.true_rates[0, coast]
    energy = kinetic_energy(rates, plant.inertia)
    momentum = np.linalg.norm(angular_momentum(rates, plant.inertia), axis=-1)
    assert np.abs(energy / energy[0] - 1).max() < 1e-9
    assert np.abs(momentum / momentum[0] - 1).max() < 1e-9
    # Three spin-ups about three axes: the body tumbles, the rates move while the two stay.
    assert np.ptp(rates, axis=0).max() > 1e-3


def test_firing_changes_the_energy_by_the_work_of_the_jets():
    """d(w^T I w / 2)/dt = w . M: over the spin-up the energy gained is the integral of the
    power of the moment about the c.m."""
    record = simulate_maneuver(MANEUVERS["single"], OFF_CENTRE, model=MODEL, n_substeps=4)
    rates, moments = record.true_rates[0], record.moment_cm[0]
    energy = kinetic_energy(rates, OFF_CENTRE.inertia)
    # Trapezoid over each interval; the moment is held constant within it.
    power = 0.5 * (
        np.einsum("ki,ki->k", rates[:-1], moments) + np.einsum("ki,ki->k", rates[1:], moments)
    )
    work = np.concatenate([[0.0], np.cumsum(power * record.dt)])
    assert energy[-1] > 0
    np.testing.assert_allclose(energy, work, rtol=1e-5, atol=1e-12)


def test_the_moment_about_the_centre_of_mass_takes_out_the_offset_force():
    record = simulate_maneuver(MANEUVERS["thrusting"], [NOMINAL, OFF_CENTRE], model=MODEL)
    for b, plant in enumerate(record.plants):
        expected = record.moment_origin[b] - np.cross(plant.com, record.force[b])
        np.testing.assert_array_equal(record.moment_cm[b], expected)
    # The thrusting maneuver has a net force, so the offset plant feels another moment.
    assert np.abs(record.force).max() > 0
    assert not np.allclose(record.moment_cm[0], record.moment_cm[1])


def test_record_follows_the_maneuver_timeline():
    maneuver = MANEUVERS["triple"]
    record = simulate_maneuver(maneuver, NOMINAL, model=MODEL)
    dt = MODEL.gyro.dt
    k = maneuver.command_per_interval(dt).size
    assert record.dt == pytest.approx(dt)
    np.testing.assert_array_equal(record.command, maneuver.command_per_interval(dt))
    np.testing.assert_allclose(record.t, np.arange(k + 1) * dt)
    assert record.true_rates.shape == record.measured.shape == (1, k + 1, 3)
    assert record.moment_cm.shape == record.force.shape == (1, k, 3)
    assert np.all(record.true_rates[:, 0] == 0.0)  # from rest
    assert record.t[-1] == pytest.approx(maneuver.duration)


def test_a_pure_coast_from_rest_stays_at_rest():
    record = simulate_maneuver(Maneuver("coast", (), 2.0), OFF_CENTRE, model=MODEL)
    assert np.all(record.true_rates == 0.0) and np.all(record.moment_cm == 0.0)


def test_noise_is_the_gyros_and_reproducible_by_seed():
    maneuver = MANEUVERS["single"]
    plants = [NOMINAL, OFF_CENTRE]

    def fly(seed):
        rngs = [np.random.default_rng([seed, b]) for b in range(len(plants))]
        return simulate_maneuver(maneuver, plants, rngs, model=MODEL)

    first, again, other = fly(1), fly(1), fly(2)
    np.testing.assert_array_equal(first.measured, again.measured)
    assert not np.array_equal(first.measured, other.measured)
    np.testing.assert_array_equal(first.true_rates, other.true_rates)  # noise only
    noise = first.measured - first.true_rates
    assert np.std(noise) == pytest.approx(MODEL.gyro.noise_sd, rel=0.05)
    assert abs(np.mean(noise)) < 0.05 * MODEL.gyro.noise_sd
    clean = simulate_maneuver(maneuver, plants, model=MODEL)
    np.testing.assert_array_equal(clean.measured, clean.true_rates)


def test_a_gyro_bias_shifts_the_samples_and_no_generator_means_a_perfect_gyro():
    gyro = GyroParams(noise_sd=0.0, bias=np.array([1e-3, -2e-3, 3e-3]))
    rngs = [np.random.default_rng(0)]
    record = simulate_maneuver(MANEUVERS["single"], NOMINAL, rngs, model=MODEL, gyro=gyro)
    perfect = simulate_maneuver(MANEUVERS["single"], NOMINAL, model=MODEL, gyro=gyro)
    np.testing.assert_array_equal(perfect.measured, perfect.true_rates)
    np.testing.assert_allclose(
        record.measured - record.true_rates, np.broadcast_to(gyro.bias, record.measured.shape)
    )


def test_a_batch_flies_like_its_plants_one_by_one():
    plants = [NOMINAL, OFF_CENTRE, MassProperties(np.diag([40.0, 45.0, 50.0]))]
    together = simulate_maneuver(MANEUVERS["thrusting"], plants, model=MODEL)
    for b, plant in enumerate(plants):
        alone = simulate_maneuver(MANEUVERS["thrusting"], plant, model=MODEL)
        np.testing.assert_array_equal(together.true_rates[b], alone.true_rates[0])


def test_bad_batches_are_refused():
    with pytest.raises(ValueError, match="at least one plant"):
        simulate_maneuver(MANEUVERS["single"], [])
    with pytest.raises(ValueError, match="2 plants, 1 generators"):
        simulate_maneuver(MANEUVERS["single"], [NOMINAL] * 2, [np.random.default_rng(0)])
