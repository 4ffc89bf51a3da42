"""LSE variants with a gyro bias or per-command moments estimated jointly: exact recovery
from noise-free data where the paper's LSE is biased, the observability claims, bad input."""

from functools import cache

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from massprops_env.core.estimation.augmented import (
    command_groups,
    estimate_command_moments,
    estimate_with_bias,
)
from massprops_env.core.estimation.lse import EstimatorSpec, build_rows, estimate_batch
from massprops_env.core.estimation.metrics import acceleration_error, relative_error, shape_error
from massprops_env.core.information.data import GyroData
from massprops_env.core.physics.dynamics import propagate
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.params import inertia_to_theta, theta_to_inertia
from massprops_env.core.physics.safer import SaferModel

MODEL = SaferModel()
NOMINAL = MODEL.nominal
SD = MODEL.gyro.noise_sd
BIAS = np.deg2rad([0.05, 0.05, 0.05])  # rad/s


@cache
def _record(name):
    from massprops_env.core.physics.simulate import simulate_maneuver

    return simulate_maneuver(MANEUVERS[name], NOMINAL, model=MODEL)


def _data(rates, record, noise_sd=0.0) -> GyroData:
    """GyroData of ``rates`` (B, K+1, 3) under the record's nominal commands."""
    batch = rates.shape[0]
    return GyroData(
        rates,
        np.repeat(record.moment_origin, batch, 0),
        np.repeat(record.force, batch, 0),
        np.repeat(NOMINAL.com[None], batch, 0),
        record.dt,
        noise_sd,
    )


def _plain(data, estimate_com):
    spec = EstimatorSpec(estimate_com=estimate_com)
    moment = data.estimator_moment(estimate_com)
    return estimate_batch(spec, data.dt, data.measured, moment, data.force)


@cache
def _true_commands(name):
    """Every command group's true moment about the c.m. (C, 3): its nominal one scaled by
    1.05 or 0.96 in turn and rotated by 1 deg about an axis of its own."""
    record = _record(name)
    groups = command_groups(_data(record.true_rates, record))
    nominal = groups.moment_cm(NOMINAL.com[None])[0]
    axes = np.random.default_rng(0).normal(size=nominal.shape)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    scale = np.where(np.arange(len(nominal)) % 2 == 0, 1.05, 0.96)[:, None]
    return scale * Rotation.from_rotvec(np.deg2rad(1.0) * axes).apply(nominal), groups.labels[0]


def _misfired(name, bias=None, seeds=()):
    """Data of the maneuver flown with the true commands, given the nominal ones, plus a gyro
    ``bias`` (rad/s): noise-free, or one noisy record per seed."""
    record = _record(name)
    true, labels = _true_commands(name)
    held = np.where((labels >= 0)[:, None], true[np.maximum(labels, 0)], 0.0)
    rates = np.zeros((1, labels.size + 1, 3))
    rates[:, 1:] = propagate(np.zeros((1, 3)), NOMINAL.inertia[None], held[None], record.dt)
    if bias is not None:
        rates = rates + bias
    if not seeds:
        return _data(rates, record), true
    noise = np.stack([np.random.default_rng(s).normal(size=rates.shape[1:]) * SD for s in seeds])
    return _data(rates + noise, record, SD), true


def _scores(theta, moments, true, valid):
    batch = theta.shape[0]
    acceleration = acceleration_error(
        theta_to_inertia(theta),
        moments,
        np.repeat(NOMINAL.inertia[None], batch, 0),
        np.repeat(true[None], batch, 0),
        valid,
    )
    return shape_error(theta, NOMINAL.theta), acceleration


# ----------------------------------------------------------------------------------------------
# Gyro bias (momentum equation, then the paper's LSE)
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "estimate_com", "theta_tol", "bias_tol"),
    [("triple", False, 1e-4, 2e-3), ("thrusting", True, 5e-3, 3e-3)],
)
def test_an_injected_gyro_bias_is_recovered_where_the_plain_lse_is_biased(
    name, estimate_com, theta_tol, bias_tol
):
    record = _record(name)
    data = _data(record.true_rates + BIAS, record)
    truth = NOMINAL.theta[: 9 if estimate_com else 6]
    result = estimate_with_bias(data, estimate_com)
    assert result.ok[0]
    error = relative_error(result.theta[0], truth)  # percent
    assert error < theta_tol
    assert np.linalg.norm(result.bias[0] - BIAS) / np.linalg.norm(BIAS) < bias_tol
    plain = relative_error(_plain(data, estimate_com).theta[0], truth)
    assert plain > 10 * error and plain > 0.1


@pytest.mark.parametrize(("name", "estimate_com"), [("triple", False), ("thrusting", True)])
def test_without_bias_the_augmented_estimate_is_the_plain_lse(name, estimate_com):
    record = _record(name)
    data = _data(record.true_rates, record)
    result = estimate_with_bias(data, estimate_com, iterations=3)
    plain = _plain(data, estimate_com)
    assert result.ok[0]
    # What is left is the trapezoid's error, well below the 0.05 deg/s of the other tests.
    assert np.linalg.norm(result.bias[0]) < 3e-3 * np.linalg.norm(BIAS)
    assert relative_error(result.theta[0], plain.theta[0]) < 1e-3  # percent


def test_compensation_is_passed_to_the_final_estimate():
    record = _record("triple")
    data = _data(record.true_rates + BIAS, record)  # noise_sd 0: nothing to compensate
    compensated = estimate_with_bias(data, False, compensate=True)
    plain = estimate_with_bias(data, False)
    assert compensated.estimate.compensated[0] and not plain.estimate.compensated[0]
    assert compensated.ok[0]
    np.testing.assert_allclose(compensated.theta, plain.theta, rtol=1e-9)


# ----------------------------------------------------------------------------------------------
# Per-command moments (momentum equation)
# ----------------------------------------------------------------------------------------------


def test_command_groups_of_the_triple_spin_up():
    record = _record("triple")
    groups = command_groups(_data(record.true_rates, record))
    moment, force, _ = MODEL.command_vectors(("+roll", "+pitch", "+yaw"))
    np.testing.assert_array_equal(groups.moment_origin[0], moment)
    np.testing.assert_array_equal(groups.force[0], force)
    assert groups.valid.all()
    labels = groups.labels[0]
    expected = np.full(labels.size, -1)
    for c, (start, stop) in enumerate(((0, 5), (15, 20), (30, 35))):
        expected[round(start / record.dt) : round(stop / record.dt)] = c
    np.testing.assert_array_equal(labels, expected)


def test_command_groups_pad_bodies_with_fewer_commands():
    triple, single = _record("triple"), _record("single")
    data = GyroData(
        np.concatenate([triple.true_rates, single.true_rates]),
        np.concatenate([triple.moment_origin, single.moment_origin]),
        np.concatenate([triple.force, single.force]),
        np.repeat(NOMINAL.com[None], 2, 0),
        triple.dt,
        0.0,
    )
    groups = command_groups(data)
    np.testing.assert_array_equal(groups.valid, [[True, True, True], [True, False, False]])
    assert np.all(groups.moment_origin[1, 1:] == 0) and groups.labels[1].max() == 0


@pytest.mark.parametrize("name", ["single", "triple", "thrusting"])
def test_per_command_moments_recover_shape_and_accelerations_from_misfired_commands(name):
    data, true = _misfired(name)
    result = estimate_command_moments(data)
    assert result.ok[0]
    shape, acceleration = _scores(result.theta, result.moments, true, result.groups.valid)
    assert shape[0] < 1e-3 and acceleration[0] < 5e-3  # percent
    # Each moment is the true one at the estimate's scale (theta's to the truth's).
    scale = result.theta[0, :3].sum() / NOMINAL.theta[:3].sum()
    np.testing.assert_allclose(result.moments[0], scale * true, rtol=0, atol=1e-4)
    accelerations = np.linalg.solve(NOMINAL.inertia, true.T).T  # rad/s^2
    np.testing.assert_allclose(
        result.angular_acceleration[0], accelerations, atol=1e-4 * np.abs(accelerations).max()
    )
    # The paper's LSE with the nominal commands is off by percent in both.
    plain = _plain(data, False).theta
    plain_shape, plain_acceleration = _scores(plain, result.nominal, true, result.groups.valid)
    assert plain_shape[0] > 1.0 and plain_acceleration[0] > 3.0


def test_per_command_moments_with_a_gyro_bias():
    data, true = _misfired("triple", bias=BIAS)
    result = estimate_command_moments(data, estimate_bias=True)
    assert result.ok[0]
    assert np.linalg.norm(result.bias[0] - BIAS) / np.linalg.norm(BIAS) < 3e-3
    shape, acceleration = _scores(result.theta, result.moments, true, result.groups.valid)
    assert shape[0] < 1e-3 and acceleration[0] < 5e-3
    ignored = estimate_command_moments(data)  # the bias left in is visible
    _, ignored_acceleration = _scores(ignored.theta, ignored.moments, true, ignored.groups.valid)
    assert ignored_acceleration[0] > 10 * acceleration[0]


def test_per_command_moments_under_the_papers_gyro_noise():
    data, true = _misfired("triple", seeds=range(4))
    result = estimate_command_moments(data)
    assert result.ok.all()
    shape, acceleration = _scores(result.theta, result.moments, true, result.groups.valid)
    _, plain = _scores(_plain(data, False).theta, result.nominal, true, result.groups.valid)
    assert np.median(acceleration) < 1.0 and np.median(shape) < 0.5  # percent
    assert np.median(plain) > 5 * np.median(acceleration)


def test_the_energy_equation_cannot_tell_inertia_from_its_square():
    """Why the per-command estimator does not use the energy rows: (I^2, I m_c) satisfies
    them as exactly as (I, m_c), so with free moments the shape is unobservable there."""
    record = _record("triple")
    inertia = NOMINAL.inertia
    spec = EstimatorSpec()
    for theta, moment in (
        (inertia_to_theta(inertia), record.moment_cm),
        (inertia_to_theta(inertia @ inertia), record.moment_cm @ inertia),
    ):
        rows, _, _ = build_rows(spec, record.dt, record.true_rates, moment)
        residual = rows[0, :, :6] @ theta - rows[0, :, 6]
        assert np.abs(residual).max() < 1e-5 * np.abs(rows[0, :, 6]).max()
    # The momentum equation does tell them apart: I^2 does not fit with any moments.
    data = _data(record.true_rates, record)
    result = estimate_command_moments(data)
    assert shape_error(result.theta, NOMINAL.theta)[0] < 1e-3
    assert shape_error(inertia_to_theta(inertia @ inertia), NOMINAL.theta[:6]) > 10


# ----------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------


def test_bad_input_is_refused_with_the_argument_named():
    record = _record("triple")
    data = _data(record.true_rates, record)
    with pytest.raises(ValueError, match="iterations must be a positive integer"):
        estimate_with_bias(data, False, iterations=0)
    with pytest.raises(ValueError, match="iterations must be a positive integer"):
        estimate_command_moments(data, estimate_bias=True, iterations=1.5)
    with pytest.raises(ValueError, match="data must be a GyroData"):
        estimate_with_bias(record, False)
    with pytest.raises(ValueError, match="data must be a GyroData"):
        command_groups(record.measured)
    coast = GyroData(
        record.true_rates,
        np.zeros_like(record.moment_origin),
        np.zeros_like(record.force),
        NOMINAL.com[None],
        record.dt,
        0.0,
    )
    with pytest.raises(ValueError, match=r"data: bodies \[0\] fire no command"):
        estimate_command_moments(coast)
