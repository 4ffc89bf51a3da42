"""The true plant's errors: each changes the simulated rates as its model says."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.estimation.lse import EstimatorSpec
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.params import GyroParams
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.errors import ErrorSources, draw_errors, quantize
from massprops_env.core.world.plants import PlantDistribution

DEG = math.pi / 180.0


def _params(errors: ErrorSources, noise_sd=0.0, **overrides) -> EpisodeParams:
    model = SaferModel(gyro=GyroParams(noise_sd=noise_sd))
    return EpisodeParams(
        model=model,
        estimator=EstimatorSpec(),
        plants=PlantDistribution(model.nominal),
        plant="randomized",
        record_episode=True,
        errors=errors,
        **overrides,
    )


def _fly(errors: ErrorSources, seed=3, maneuver="triple", noise_sd=0.0, batch=2):
    """B episodes of a maneuver, each body seeded ``seed + b``; the engine at the end."""
    engine = EpisodeBatch(_params(errors, noise_sd), batch)
    engine.reset(range(batch), [np.random.default_rng(seed + b) for b in range(batch)])
    for command in MANEUVERS[maneuver].command_per_interval(1.0):
        engine.step(np.full(batch, command))
    return engine


def test_all_off_draws_nothing_and_is_the_idealised_plant():
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    errors = draw_errors(ErrorSources(), rng, SaferModel().jets[0].direction[None])
    assert rng.bit_generator.state == state
    assert not ErrorSources().any
    np.testing.assert_array_equal(errors.gyro_matrix, np.eye(3))
    off = _fly(ErrorSources())
    assert off.errors == [None, None]
    recording = off.recording(0)
    np.testing.assert_array_equal(recording.true_moment_origin, recording.moment_origin)


def test_the_error_paths_add_nothing_when_the_errors_are_zero():
    """The kernel's error branches (true jet table, gyro matrix, torque) with the nominal
    jets, the identity and a zero torque give the idealised samples bit for bit."""
    off = _fly(ErrorSources(), noise_sd=0.1 * DEG)
    forced = EpisodeBatch(_params(ErrorSources(), noise_sd=0.1 * DEG), 2)
    forced.reset(range(2), [np.random.default_rng(3 + b) for b in range(2)])
    forced.consts = forced.consts._replace(jet_errors=True, gyro_axes=True, torque=True)
    table = forced.table
    forced.truth = forced.truth._replace(
        true_moment=np.broadcast_to(table.moment_origin, (2, *table.moment_origin.shape)).copy(),
        true_force=np.broadcast_to(table.force, (2, *table.force.shape)).copy(),
    )
    forced._bind()
    for command in MANEUVERS["triple"].command_per_interval(1.0):
        forced.step(np.full(2, command))
    np.testing.assert_array_equal(forced.recording(1).measured, off.recording(1).measured)
    np.testing.assert_array_equal(forced.theta_hat, off.theta_hat)


def test_a_gyro_bias_offsets_every_sample():
    off = _fly(ErrorSources())
    on = _fly(ErrorSources(gyro_bias=0.05 * DEG))
    for b in range(2):
        bias = on.errors[b].gyro_bias
        assert np.all(np.abs(bias) <= 0.05 * DEG) and np.all(bias != 0)
        shift = on.recording(b).measured - off.recording(b).measured
        np.testing.assert_allclose(shift, np.broadcast_to(bias, shift.shape), atol=1e-16)
    assert not np.allclose(on.errors[0].gyro_bias, on.errors[1].gyro_bias)


def test_a_scale_error_scales_and_a_misalignment_turns_the_sensed_rates():
    off = _fly(ErrorSources())
    on = _fly(ErrorSources(gyro_scale_error=0.01, gyro_misalignment=0.5 * DEG))
    for b in range(2):
        g = on.errors[b].gyro_matrix
        norms = np.linalg.norm(g, axis=1)
        assert np.all(np.abs(norms - 1) <= 0.01) and np.any(np.abs(norms - 1) > 1e-4)
        tilt = np.arccos(np.clip(np.diag(g) / norms, -1, 1))
        assert np.all(tilt <= 0.5 * DEG + 1e-12) and np.all(tilt > 0)
        expected = off.recording(b).measured @ g.T  # noise-free: the samples are the rates
        np.testing.assert_allclose(on.recording(b).measured, expected, rtol=0, atol=1e-15)


def test_quantization_rounds_to_whole_counts():
    q = 0.025 * DEG
    off = _fly(ErrorSources(), noise_sd=0.1 * DEG)
    on = _fly(ErrorSources(gyro_quantization=q), noise_sd=0.1 * DEG)
    measured = on.recording(0).measured
    counts = measured / q
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.max(np.abs(measured - off.recording(0).measured)) <= q / 2 + 1e-15
    np.testing.assert_array_equal(quantize(off.recording(0).measured, q), measured)


def test_jet_errors_change_the_force_and_moment_but_not_what_the_estimator_is_told():
    sources = ErrorSources(thrust_error=0.05, jet_misalignment=1.0 * DEG)
    off, on = _fly(ErrorSources()), _fly(sources)
    model = SaferModel()
    directions = np.array([jet.direction for jet in model.jets])
    positions = np.array([jet.position for jet in model.jets])
    errors = on.errors[0]
    assert np.all(np.abs(errors.thrust_factor - 1) <= 0.05)
    angle = np.arccos(np.clip(np.sum(errors.direction * directions, axis=1), -1, 1))
    assert np.all(angle <= 1.0 * DEG + 1e-12) and np.all(angle > 0)
    recording, nominal = on.recording(0), off.recording(0)
    # what the estimator is given: the nominal commands, exactly
    np.testing.assert_array_equal(recording.moment_origin, nominal.moment_origin)
    # what the plant got: every jet's r x (thrust factor * F) on its true direction
    forces = errors.direction * (model.thrust * errors.thrust_factor)[:, None]
    roll = list(model.jets_of("+roll"))
    k = 10  # inside the roll firing
    np.testing.assert_allclose(recording.true_force[k], forces[roll].sum(axis=0), atol=1e-14)
    np.testing.assert_allclose(
        recording.true_moment_origin[k],
        np.cross(positions[roll], forces[roll]).sum(axis=0),
        atol=1e-14,
    )
    assert np.max(np.abs(recording.measured - nominal.measured)) > 1e-4


def test_the_erring_plant_agrees_with_an_independent_integrator():
    """Euler's equations with the recorded true jet moments plus the drawn torque,
    integrated by scipy's DOP853, give the gyro's rates (noise-free, gyro matrix undone)."""
    sources = ErrorSources(
        thrust_error=0.05, jet_misalignment=1.0 * DEG, gyro_scale_error=0.01,
        gyro_misalignment=0.5 * DEG, aero_torque=7e-4, gravity_gradient_torque=7.6e-5,
    )  # fmt: skip
    engine = EpisodeBatch(_params(sources, n_substeps=4), 1)
    engine.reset([0], [np.random.default_rng(8)])
    for command in MANEUVERS["triple"].command_per_interval(1.0):
        engine.step(np.array([command]))
    recording = engine.recording(0)
    inertia, com, torque = recording.inertia, recording.com, recording.errors.torque
    assert np.linalg.norm(torque) > 1e-4
    dt = recording.dt
    moment_cm = recording.true_moment_origin - np.cross(com, recording.true_force) + torque
    inverse = np.linalg.inv(inertia)

    def rates(t, w):
        k = min(int(t / dt + 1e-9), moment_cm.shape[0] - 1)
        return inverse @ (moment_cm[k] - np.cross(w, inertia @ w))

    w = np.zeros(3)
    true = [w]
    for k in range(moment_cm.shape[0]):
        w = solve_ivp(rates, (k * dt, (k + 1) * dt), w, method="DOP853", rtol=1e-12, atol=1e-14).y[
            :, -1
        ]
        true.append(w)
    sensed = np.linalg.solve(recording.errors.gyro_matrix, recording.measured.T).T
    np.testing.assert_allclose(sensed, np.array(true), rtol=0, atol=1e-9)


def test_a_disturbance_torque_has_its_magnitude_and_spins_a_coasting_body_up():
    sources = ErrorSources(aero_torque=7e-4)
    engine = EpisodeBatch(_params(sources), 1)
    engine.reset([0], [np.random.default_rng(1)])
    engine.step(np.array([0]))  # coast for a second
    torque = engine.errors[0].torque
    assert np.linalg.norm(torque) == pytest.approx(7e-4, rel=1e-12)
    # from rest, w(t) = I^-1 tau t to first order: the gyroscopic term w x I w adds
    # |I| |w|^2 / |tau| ~ 1e-4 relative after 1 s
    expected = np.linalg.solve(engine.inertia[0], torque) * 1.0
    np.testing.assert_allclose(engine.w_true[0], expected, rtol=1e-4)


def test_same_seed_same_errors_other_seed_other_errors():
    sources = ErrorSources(thrust_error=0.05, gyro_bias=0.05 * DEG, solar_torque=5e-6)
    a, b = _fly(sources, seed=5), _fly(sources, seed=5)
    np.testing.assert_array_equal(a.recording(0).measured, b.recording(0).measured)
    np.testing.assert_array_equal(a.errors[0].thrust_factor, b.errors[0].thrust_factor)
    c = _fly(sources, seed=6)
    assert not np.array_equal(a.errors[0].thrust_factor, c.errors[0].thrust_factor)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("thrust_error", -0.1, "non-negative"),
        ("thrust_error", 1.0, "fraction below 1"),
        ("gyro_scale_error", 1.5, "fraction below 1"),
        ("jet_misalignment", 2.0, "at most pi/2"),
        ("gyro_misalignment", 1.6, "at most pi/2"),
        ("gyro_bias", -1e-3, "non-negative"),
        ("aero_torque", float("nan"), "non-negative finite"),
    ],
)
def test_bad_error_sources_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=rf"{field}=.*{message}"):
        ErrorSources(**{field: value})
