"""The output-error maximum-likelihood estimator."""

import numpy as np
import pytest

from massprops_env.core.estimation.metrics import relative_error
from massprops_env.core.estimation.ml import MLSettings, estimate, fit, least_squares_start
from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import cramer_rao
from massprops_env.core.physics.dynamics import propagate
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.safer import SaferModel, moment_about_com
from massprops_env.core.physics.simulate import simulate_maneuver

MODEL = SaferModel()
NOISE_SD = MODEL.gyro.noise_sd
TRUTH = MODEL.nominal.theta


def _data(name: str, seeds=None) -> GyroData:
    """Noise-free data (noise_sd 0) without seeds, else one noisy record per seed."""
    rngs = None if seeds is None else [np.random.default_rng(s) for s in seeds]
    plants = MODEL.nominal if seeds is None else [MODEL.nominal] * len(seeds)
    record = simulate_maneuver(MANEUVERS[name], plants, rngs, model=MODEL)
    return GyroData.from_record(record, 0.0 if seeds is None else NOISE_SD)


@pytest.mark.parametrize(
    ("name", "estimate_com"), [("single", False), ("triple", False), ("thrusting", True)]
)
def test_recovers_the_plant_exactly_from_noise_free_data_of_every_paper_maneuver(
    name, estimate_com
):
    model = OutputErrorModel(estimate_com=estimate_com)
    result = estimate(model, _data(name))
    assert result.converged[0]
    truth = TRUTH[: model.n_params]
    assert relative_error(result.theta[0, :6], truth[:6]) < 1e-8 * 100  # percent
    if estimate_com:
        assert relative_error(result.theta[0, 6:], truth[6:]) < 1e-8 * 100
    assert result.cost[0] < 1e-12  # residuals below 1e-8 rad/s (the noise SD is 1.7e-3)


def test_recovers_an_injected_gyro_bias_and_disturbance_torque():
    """Noise-free triple spin-up of a body with a 0.05 deg/s gyro bias and a 7e-4 N m
    disturbance torque (Table 6's size), fitted with the nominal jets: both recovered."""
    bias = np.deg2rad([0.05, -0.03, 0.04])
    torque = np.array([7e-4, -4e-4, 5e-4])
    clean = simulate_maneuver(MANEUVERS["triple"], MODEL.nominal, model=MODEL)
    moment = clean.moment_cm + torque
    rates = np.zeros_like(clean.true_rates)
    rates[:, 1:] = propagate(np.zeros((1, 3)), MODEL.nominal.inertia[None], moment, clean.dt)
    data = GyroData(
        rates + bias, clean.moment_origin, clean.force, MODEL.nominal.com[None], clean.dt, 0.0
    )
    model = OutputErrorModel(estimate_torque=True, estimate_bias=True)
    result = estimate(model, data)
    assert result.converged[0]
    np.testing.assert_allclose(result.theta[0, :6], TRUTH[:6], rtol=1e-8)
    np.testing.assert_allclose(result.theta[0, model.index("torque")], torque, rtol=1e-6)
    np.testing.assert_allclose(result.theta[0, model.index("bias")], bias, rtol=1e-6)
    # Without the extra parameters the same data bias the estimate.
    plain = estimate(OutputErrorModel(), data)
    assert relative_error(plain.theta[0], TRUTH[:6]) > 0.05


def test_error_covariance_is_consistent_with_the_bound():
    """Monte Carlo (test-sized): 40 noise seeds of the triple spin-up; an efficient estimator's
    RMS relative error equals the Cramér–Rao bound (sampling spread about 10 %)."""
    data = _data("triple", seeds=range(40))
    model = OutputErrorModel()
    result = estimate(model, data)
    assert result.converged.all()
    rms = np.sqrt(np.mean(relative_error(result.theta, TRUTH[:6]) ** 2))
    one = GyroData(
        data.measured[:1], data.moment_origin[:1], data.force[:1], data.com[:1], data.dt, NOISE_SD
    )
    bound = cramer_rao(model, one, TRUTH[None, :6]).crlb_I[0]
    assert 0.8 < rms / bound < 1.25
    # The fit explains the data down to the noise, and its SDs are the bound's.
    assert np.all(np.abs(result.normalized_cost - 1) < 0.05)
    assert np.median(
        100 * np.linalg.norm(result.sd[:, :6], axis=1) / np.linalg.norm(TRUTH[:6])
    ) == (pytest.approx(bound, rel=0.02))


def test_the_single_spin_up_converges_from_its_35_percent_lse():
    data = _data("single", seeds=range(8))
    model = OutputErrorModel()
    start = least_squares_start(model, data)
    assert np.median(relative_error(start, TRUTH[:6])) > 30
    result = estimate(model, data)
    assert result.converged.all() and np.max(relative_error(result.theta, TRUTH[:6])) < 0.1


def test_a_fit_that_does_not_converge_says_so_and_keeps_its_start():
    data = _data("triple", seeds=[0])
    model = OutputErrorModel()
    start = least_squares_start(model, data)
    result = fit(model, data, start, MLSettings(windows=(1.0,), max_iterations=1))
    assert not result.converged[0]
    np.testing.assert_array_equal(result.theta, start)
    assert np.all(np.isinf(result.sd)) and not np.isnan(result.theta).any()
    not_physical = start.copy()
    not_physical[0, 2] = -5.0  # I33 < 0
    result = fit(model, data, not_physical)
    assert not result.converged[0] and np.isinf(result.cost[0])
    np.testing.assert_array_equal(result.theta, not_physical)


def test_known_elements_and_a_coast_window():
    """The paper's case 3: coast only, I23 known, the coast's initial rates estimated."""
    data = _data("single", seeds=range(4))
    coast = round(MANEUVERS["single"].coast_windows()[0] / data.dt)
    model = OutputErrorModel(known=("I23",), estimate_initial_rate=True, first_sample=coast)
    window = np.zeros((data.batch, data.n_samples - 1), dtype=bool)
    window[:, coast - 1 :] = True
    known = np.full((data.batch, 1), TRUTH[5])
    result = estimate(model, data, known_values=known, in_window=window)
    assert result.converged.all()
    assert np.all(result.theta[:, 5] == TRUTH[5])
    assert np.max(relative_error(result.theta[:, :6], TRUTH[:6])) < 1.0


def test_settings_are_validated():
    with pytest.raises(ValueError, match="ending in 1"):
        MLSettings(windows=(0.5,))
    with pytest.raises(ValueError, match="ascending"):
        MLSettings(windows=(0.5, 0.25, 1.0))
    with pytest.raises(ValueError, match="max_iterations"):
        MLSettings(max_iterations=0)
    data = _data("triple")
    with pytest.raises(ValueError, match="start must have shape"):
        fit(OutputErrorModel(), data, np.zeros((1, 9)))


def test_least_squares_start_uses_the_papers_estimator():
    data = _data("triple", seeds=[3])
    model = OutputErrorModel()
    start = least_squares_start(model, data)
    from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch

    moment = moment_about_com(data.moment_origin, data.force, data.com[:, None, :])
    lse = estimate_batch(EstimatorSpec(), data.dt, data.measured, moment)
    np.testing.assert_array_equal(start, lse.theta)
