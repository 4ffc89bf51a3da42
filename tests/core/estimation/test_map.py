"""The MAP estimator of the flight world: what it recovers from noise-free data, that its
errors are as large as the posterior bound says, the whiteness test, bad input."""

from functools import cache

import numpy as np
import pytest

from massprops_env.core.engine.recording import stack_recordings
from massprops_env.core.estimation import map as map_estimator
from massprops_env.core.estimation.metrics import relative_error, shape_error
from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.posterior import posterior
from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.calibration import JetFiring, Priors
from tests.core.flight_data import FLIGHT, errors_from_parameters, fly_with_errors

MODEL = SaferModel()
PRIORS = Priors.from_sources(FLIGHT)
NOISE_SD = MODEL.gyro.noise_sd


def _data(recordings, noise_sd=NOISE_SD, jets=True) -> GyroData:
    """GyroData of recordings with the jets recovered from their nominal commands; the noise
    SD the estimator assumes is ``noise_sd`` (the gyro's, also for noise-free data: it weighs
    the priors)."""
    d = stack_recordings(recordings)
    firing = JetFiring.from_commands(MODEL, d.moment_origin, d.force) if jets else None
    return GyroData(d.measured, d.moment_origin, d.force, d.com, d.dt, noise_sd, 1, firing)


@cache
def _layout(name: str) -> OutputErrorModel:
    recording = fly_with_errors(MANEUVERS[name], 0, noise_sd=0.0)
    return OutputErrorModel.calibrated(PRIORS, _data([recording]).jets.jet_names)


def _draw_truth(model: OutputErrorModel, rng: np.random.Generator, scale: float = 1.0):
    """The nominal plant with calibration errors drawn from the Gaussian priors (x scale)."""
    theta = np.zeros(model.n_params)
    theta[:6] = MODEL.nominal.theta[:6]
    sd = model.prior_sd(PRIORS)
    calibrated = np.isfinite(sd)
    theta[calibrated] = scale * sd[calibrated] * rng.standard_normal(calibrated.sum())
    return theta


def _fly(model, name: str, theta, seed: int, noise_sd: float):
    return fly_with_errors(
        MANEUVERS[name], seed, errors=errors_from_parameters(model, theta), noise_sd=noise_sd
    )


def test_noise_free_map_recovers_the_observable_calibration_and_lands_where_the_prior_says():
    """Noise-free thrusting maneuver of a plant with calibration errors of half the priors'
    SDs (every one observable or not: 45 jet, gyro, bias and torque parameters).

    Which combinations the data determine: the calibration's information beyond the
    inertia's (the Schur complement F~ of the inertia block) against the prior's precision
    P, F~ v = lambda P v. The noise-free MAP estimate of a linear model has, along each
    v_i (P-normalized coordinates z = V^T P c), z_hat = lambda / (1 + lambda) z_true: the
    test takes the directions with lambda > 100 as observable (recovered within 5 % of the
    typical component) and those with lambda < 0.01 as not (the common thrust scale with
    the inertia, each jet's force along its lever arm, ...: left at the prior's mean, zero,
    within the same 5 %), and checks the whole estimate against the truth moved by the
    prior's pull -J_B^-1 P theta (2 % of that pull). The inertia's error is that pull's, a
    scale of the inertia: not recovered, as no estimator could."""
    from scipy.linalg import eigh

    from massprops_env.core.information.fisher import full_information

    model = _layout("thrusting")
    truth = _draw_truth(model, np.random.default_rng(3), scale=0.5)
    data = _data([_fly(model, "thrusting", truth, 0, noise_sd=0.0)])
    result = map_estimator.estimate(data, PRIORS)
    assert result.converged[0]
    assert result.model.names == model.names
    bound = posterior(model, data, truth[None], PRIORS)
    free = bound.free[0]
    sd = model.prior_sd(PRIORS)
    has_prior = np.isfinite(sd) & (sd > 0)
    precision = np.where(has_prior, 1.0 / np.where(has_prior, sd, 1.0) ** 2, 0.0)
    # The whole estimate: the truth plus the prior's pull.
    pull = -bound.covariance[0] @ (precision * truth)
    error = result.theta[0] - truth
    scale = np.where(has_prior, sd, np.linalg.norm(truth[:6]) * 0.01)  # 1 % of |I| for I
    assert np.linalg.norm(((error - pull) / scale)[free]) < 0.02 * np.linalg.norm(
        (pull / scale)[free]
    )
    # Observable and unobservable directions of the calibration.
    fisher = full_information(model, data, truth[None])[0] / NOISE_SD**2
    c, i = np.flatnonzero(free & has_prior), np.arange(6)
    schur = fisher[np.ix_(c, c)] - fisher[np.ix_(c, i)] @ np.linalg.solve(
        fisher[np.ix_(i, i)], fisher[np.ix_(i, c)]
    )
    lam, v = eigh(schur, np.diag(precision[c]))
    z_true = v.T @ (precision[c] * truth[c])
    z_hat = v.T @ (precision[c] * result.theta[0, c])
    typical = np.sqrt(np.mean(z_true**2))
    observable, hidden = lam > 100, lam < 0.01
    assert observable.sum() >= 10 and hidden.sum() >= 10
    assert np.abs(z_hat - z_true)[observable].max() < 0.05 * typical
    assert np.abs(z_hat)[hidden].max() < 0.05 * typical
    assert np.abs(z_true)[hidden].max() > 0.5 * typical  # there was something to miss
    # The inertia's error is the pull's, and it is mostly along the inertia itself.
    eps_i = relative_error(result.theta[0, :6], truth[:6])
    expected = 100 * np.linalg.norm(pull[:6]) / np.linalg.norm(truth[:6])
    assert eps_i == pytest.approx(expected, rel=0.02)
    cosine = np.dot(pull[:6], truth[:6]) / (np.linalg.norm(pull[:6]) * np.linalg.norm(truth[:6]))
    assert abs(cosine) > 0.9
    assert eps_i > 0.1  # far from what noise-free data leave of an observable quantity


def test_the_map_errors_are_as_large_as_the_posterior_bound_says():
    """Monte Carlo (test-sized): 40 triple spin-ups of plants whose calibration errors are
    drawn from the Gaussian priors, with the gyro's noise; the error covariance against
    J_B^-1 at the estimate.

    - the inertia block's normalized estimation error squared e^T C_II^-1 e is chi-square
      with 6 degrees of freedom: its mean over 40 episodes has SD sqrt(12 / 40) = 0.55, the
      band is 4 SDs;
    - every free parameter's error over its posterior SD has a mean square of 1 (1560
      values, correlated within an episode: the band 0.85-1.15 is about 3 SDs);
    - eps(I) / posterior_I and eps(shape) / posterior_shape have RMS near 1 (their squares are
      about chi-square with 1-3 degrees of freedom, the common scale dominating eps(I):
      0.7-1.3 is about 3 SDs).
    The whole vector's NEES is not asserted (`map.nees`: the valleys' curvature)."""
    model = _layout("triple")
    rng = np.random.default_rng(11)
    truths = np.array([_draw_truth(model, rng) for _ in range(40)])
    data = _data([_fly(model, "triple", t, 1000 + i, NOISE_SD) for i, t in enumerate(truths)])
    result = map_estimator.estimate(data, PRIORS)
    assert result.converged.all()
    inertia_nees = map_estimator.nees(result, truths, model.index("inertia"))
    assert abs(np.mean(inertia_nees) - 6) < 4 * np.sqrt(12 / inertia_nees.size)
    free = result.posterior.free[0]
    assert free.sum() == 39 and np.all(result.posterior.free == free)
    normalized = ((result.theta - truths) / np.where(result.sd > 0, result.sd, 1.0))[:, free]
    assert 0.85 < np.mean(normalized**2) < 1.15
    eps_i = relative_error(result.theta[:, :6], truths[:, :6])
    assert 0.7 < np.sqrt(np.mean((eps_i / result.posterior.posterior_I) ** 2)) < 1.3
    eps_shape = shape_error(result.theta, truths)
    assert 0.7 < np.sqrt(np.mean((eps_shape / result.posterior.posterior_shape) ** 2)) < 1.3
    # The residuals of a model that is right are white, mostly (1 % false alarms).
    assert np.mean(result.white) >= 0.9
    assert np.all(np.abs(result.normalized_cost - 1.0) < 0.05)


def test_whiteness_passes_white_noise_and_fails_a_coloured_residual():
    rng = np.random.default_rng(0)
    white = rng.standard_normal((200, 3001, 3))
    test = map_estimator.whiteness(white, lags=20, level=0.01)
    assert 0.97 < np.mean(test.white) <= 1.0  # 1 % false alarms, 200 draws
    coloured = white.copy()
    for k in range(1, coloured.shape[1]):  # AR(1) with coefficient 0.2
        coloured[:, k] += 0.2 * coloured[:, k - 1]
    assert not map_estimator.whiteness(coloured).white.any()


def test_a_coast_fails_cleanly_never_nan():
    recording = fly_with_errors(Maneuver("coast", (), 10.0), 0, FLIGHT)
    result = map_estimator.estimate(_data([recording]), PRIORS)
    assert not result.converged[0]
    for value in (result.theta, result.cost, result.posterior.posterior_I, result.sd):
        assert not np.any(np.isnan(value))
    assert np.isinf(result.posterior.posterior_I[0])


def test_bad_input_is_named():
    recording = fly_with_errors(MANEUVERS["triple"], 0, FLIGHT)
    with pytest.raises(ValueError, match="needs the jets fired over every interval"):
        map_estimator.estimate(_data([recording], jets=False), PRIORS)
    with pytest.raises(ValueError, match="map needs the gyro noise SD"):
        map_estimator.estimate(_data([recording], noise_sd=0.0), PRIORS)
    with pytest.raises(ValueError, match=r"priors must be a calibration\.Priors"):
        map_estimator.estimate(_data([recording]), "flight")
    with pytest.raises(ValueError, match="schedule: unknown start 'ml'"):
        map_estimator.MAPSettings(schedule=(("ml", (1.0,)),))
    with pytest.raises(ValueError, match="lags must be an integer"):
        map_estimator.whiteness(np.zeros((1, 10, 3)), lags=20)
