"""The compiled passes: the sensitivities of the nominal and the calibrated models against
central differences of the simulator, and their predicted gyro samples."""

import numpy as np
import pytest

from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import information, predict
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.simulate import simulate_maneuver
from massprops_env.core.world.calibration import JetFiring
from tests.core.information.fixtures import (
    MODEL,
    NOISE_SD,
    PRIORS,
    calibrated_data,
    calibrated_theta,
    central_difference_jacobian,
    maneuver_data,
    many_groups_data,
    true_theta,
)


@pytest.mark.parametrize(("name", "estimate_com"), [("triple", False), ("thrusting", True)])
def test_information_is_j_transpose_j_of_central_differences(name, estimate_com):
    """J^T J from the sensitivities against J from central differences (1e-4 relative
    steps) of the model's predicted gyro samples."""
    model = OutputErrorModel(estimate_com=estimate_com)
    data = maneuver_data(name)
    theta = true_theta(model, data)
    jacobian = np.empty((data.n_samples * 3, model.n_params))
    for j in range(model.n_params):
        step = 1e-4 * abs(theta[0, j])
        up, down = theta.copy(), theta.copy()
        up[0, j] += step
        down[0, j] -= step
        jacobian[:, j] = (
            (predict(model, data, up) - predict(model, data, down)) / (2 * step)
        ).ravel()
    expected = jacobian.T @ jacobian
    got = information(model, data, theta)[0]
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-9 * np.abs(expected).max())


def test_predictions_of_the_truth_are_the_simulated_rates():
    model = OutputErrorModel()
    record = simulate_maneuver(MANEUVERS["triple"], MODEL.nominal, model=MODEL)
    data = GyroData.from_record(record, NOISE_SD)
    np.testing.assert_allclose(
        predict(model, data, true_theta(model, data)), record.true_rates, atol=1e-15
    )


@pytest.mark.parametrize(
    ("case", "estimate_com"), [("triple", False), ("thrusting", True), ("many_groups", False)]
)
def test_calibrated_information_is_j_transpose_j_of_central_differences(case, estimate_com):
    """Every calibration parameter's sensitivity (jets by their units' responses, the gyro
    matrix and bias analytic, the torque by its forcing) against central differences of the
    simulator, at calibration errors of the priors' size: the triple spin-up (command groups
    as units), the thrusting maneuver with the c.m. (the calibrated force drives its columns)
    and a sequence with more groups than jets (the jets as units)."""
    data = many_groups_data() if case == "many_groups" else calibrated_data(case)
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names, estimate_com=estimate_com)
    theta = calibrated_theta(model, data)
    jacobian = central_difference_jacobian(model, data, theta)
    expected = jacobian.T @ jacobian
    got = information(model, data, theta)[0]
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
    # The jets that never fired have no information; the thrust scale of those that did has.
    fired = data.jets.fired[0]
    jet_info = np.diag(got)[model.index("jets")].reshape(-1, 3)
    assert np.all(jet_info[~fired] == 0.0)
    assert np.all(jet_info[fired, 0] > 0.0)


def test_calibrated_predictions_are_the_true_plants_gyro_samples():
    """The calibration parameters parametrize each jet's force vector exactly: at a drawn
    episode's true values (`calibration_values`: s_j = f_j t_j.d_j - 1, a_jk = f_j t_j.u_jk
    for thrust factor f_j and true direction t_j; D = G - I; b; d) the model predicts the
    flight world's gyro samples to within half a quantization count (the noise is off); the
    nominal calibration misses them by far more."""
    from massprops_env.core.engine.recording import stack_recordings
    from massprops_env.core.world.calibration import calibration_values
    from massprops_env.core.world.errors import draw_errors
    from tests.core.flight_data import FLIGHT, fly_with_errors

    directions = np.array([jet.direction for jet in MODEL.jets])
    errors = draw_errors(FLIGHT, np.random.default_rng(5), directions)
    recording = fly_with_errors(MANEUVERS["triple"], 0, errors=errors, noise_sd=0.0)
    data = stack_recordings([recording])
    data = GyroData(
        data.measured,
        data.moment_origin,
        data.force,
        data.com,
        data.dt,
        NOISE_SD,
        jets=JetFiring.from_commands(MODEL, data.moment_origin, data.force),
    )
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names)
    theta = model.theta_of(MODEL.nominal.theta[:6], calibration_values(errors, MODEL))[None]
    half_count = 0.5 * errors.quantization
    assert np.abs(predict(model, data, theta)[0] - recording.measured).max() < half_count * 1.001
    nominal = np.where(np.arange(model.n_params) < 6, theta, 0.0)
    assert np.abs(predict(model, data, nominal)[0] - recording.measured).max() > 10 * half_count
