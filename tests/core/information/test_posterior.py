"""The posterior (Van Trees) bounds under priors on the calibration."""

import numpy as np
import pytest

from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import cramer_rao
from massprops_env.core.information.posterior import posterior
from massprops_env.core.physics.maneuvers import Maneuver
from massprops_env.core.physics.simulate import simulate_maneuver
from massprops_env.core.world.calibration import Priors
from tests.core.information.fixtures import (
    MODEL,
    NOISE_SD,
    PRIORS,
    calibrated_data,
    calibrated_theta,
    central_difference_jacobian,
)


def _reference_posterior(model, data, theta, priors):
    """posterior_I, _shape, _R, _Iinv_m computed independently: F from central differences
    of the simulator, J_B = F + P inverted by numpy, the Jacobian rule with central
    differences of the commands' accelerations."""
    from massprops_env.core.physics.params import theta_to_inertia
    from massprops_env.core.world.calibration import jet_forcing

    jacobian = central_difference_jacobian(model, data, theta)
    sd = model.prior_sd(priors)
    free = np.ones(model.n_params, dtype=bool)
    if model.jet_names:
        free[model.index("jets")] = np.repeat(data.jets.fired[0], 3)
    precision = np.where(np.isfinite(sd), 1.0 / sd**2, 0.0)
    j_b = jacobian.T @ jacobian / data.noise_sd**2 + np.diag(precision)
    cov = np.zeros((model.n_params, model.n_params))
    cov[np.ix_(free, free)] = np.linalg.inv(j_b[np.ix_(free, free)])
    t = theta[0]
    inertia_figure = 100 * np.sqrt(np.trace(cov[:6, :6])) / np.linalg.norm(t[:6])
    trace = t[:3].sum()
    g_s = (np.eye(6) - np.outer(t[:6] / trace, [1, 1, 1, 0, 0, 0])) / trace
    shape = 100 * np.sqrt(np.trace(g_s @ cov[:6, :6] @ g_s.T)) / np.linalg.norm(t[:6] / trace)
    com = 100 * np.sqrt(np.trace(cov[6:9, 6:9])) / np.linalg.norm(t[6:9])

    def accelerations(p):
        centre = p[6:9] if model.estimate_com else data.com[0]
        forcing = jet_forcing(data.jets.geometry, centre)
        jets = p[model.index("jets")].reshape(-1, 3)
        moments = np.einsum("jkc,jk->jc", forcing, np.column_stack([1 + jets[:, 0], jets[:, 1:]]))
        used = np.unique(data.jets.labels[0][data.jets.labels[0] >= 0])
        group = data.jets.group_jets[0, used].astype(float) @ moments
        return np.linalg.solve(theta_to_inertia(p[:6]), group.T).T.ravel()

    a0 = accelerations(t)
    steps = np.maximum(1e-6 * np.abs(t), 1e-9)
    rows = np.column_stack(
        [
            (accelerations(t + e * h) - accelerations(t - e * h)) / (2 * h)
            for e, h in zip(np.eye(t.size), steps, strict=True)
        ]
    )
    accel = 100 * np.sqrt(np.trace(rows @ cov @ rows.T) / np.sum(a0**2))
    return inertia_figure, shape, com, accel


@pytest.mark.parametrize(("case", "estimate_com"), [("triple", False), ("thrusting", True)])
def test_posterior_bounds_are_those_of_central_difference_information(case, estimate_com):
    """The posterior bounds of a noise-free maneuver (flight priors, calibration errors of the
    priors' size) against J_B from central differences, inverted and propagated
    independently. J^T J agrees to about 1e-6; the bounds to 1e-4, the near-null directions
    the priors resolve (the common thrust scale with the inertia's) amplifying the
    differences' truncation error."""
    data = calibrated_data(case)
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names, estimate_com=estimate_com)
    theta = calibrated_theta(model, data)
    got = posterior(model, data, theta, PRIORS)
    expected = _reference_posterior(model, data, theta, PRIORS)
    assert got.posterior_I[0] == pytest.approx(expected[0], rel=1e-4)
    assert got.posterior_shape[0] == pytest.approx(expected[1], rel=1e-4)
    assert got.posterior_Iinv_m[0] == pytest.approx(expected[3], rel=1e-4)
    if estimate_com:
        assert got.posterior_R[0] == pytest.approx(expected[2], rel=1e-4)
    else:
        assert got.posterior_R is None
    assert not got.singular[0] and got.rank[0] == got.free[0].sum()
    # Its SDs are the bound's parts.
    norm = np.linalg.norm(theta[0, :6])
    assert 100 * np.linalg.norm(got.sd[0, :6]) / norm == pytest.approx(got.posterior_I[0])


NOTE_FIGURES = {  # the flight-world note's table (an independent script), percent
    "flight": (1.26, 0.142),
    "gyro_perfect": (1.18, 0.028),
    "jets_perfect": (0.38, 0.074),
}


@pytest.mark.parametrize("case", sorted(NOTE_FIGURES))
def test_posterior_bounds_of_the_triple_spin_up_are_the_notes_figures(case):
    """Triple spin-up on the nominal plant, flight priors, with the gyro matrix known (gyro
    perfect) or the jets known (jets perfect). The note gives 2-3 digits; the project's
    figures agree within 3 % (the gyro-perfect shape bound is 0.0275 %, 2 % under the note's
    0.028)."""
    import dataclasses

    priors = {
        "flight": PRIORS,
        "gyro_perfect": dataclasses.replace(PRIORS, gyro_scale_error=0.0, gyro_misalignment=0.0),
        "jets_perfect": dataclasses.replace(PRIORS, thrust_error=0.0, jet_misalignment=0.0),
    }[case]
    data = calibrated_data("triple")
    model = OutputErrorModel.calibrated(priors, data.jets.jet_names)
    theta = np.zeros((1, model.n_params))
    theta[0, :6] = MODEL.nominal.theta[:6]
    got = posterior(model, data, theta, priors)
    inertia_figure, shape = NOTE_FIGURES[case]
    assert got.posterior_I[0] == pytest.approx(inertia_figure, rel=0.03)
    assert got.posterior_shape[0] == pytest.approx(shape, rel=0.03)
    # Far above the clean bound (0.0238 %): the calibration, not the noise, limits eps(I).
    assert got.posterior_I[0] > 10 * cramer_rao(OutputErrorModel(), data, theta[:, :6]).crlb_I[0]


def test_without_priors_on_anything_the_posterior_bound_is_the_cramer_rao_bound():
    data = calibrated_data("thrusting")
    model = OutputErrorModel.calibrated(Priors(), data.jets.jet_names, estimate_com=True)
    assert model.n_params == 9
    theta = MODEL.nominal.theta[None]
    got = posterior(model, data, theta, Priors())
    crlb = cramer_rao(model, data, theta)
    assert got.posterior_I[0] == pytest.approx(crlb.crlb_I[0], rel=1e-10)
    assert got.posterior_R[0] == pytest.approx(crlb.crlb_R[0], rel=1e-10)


def test_a_coast_has_a_singular_posterior_reported_as_rank_and_infinity():
    record = simulate_maneuver(Maneuver("coast", (), 5.0), MODEL.nominal, model=MODEL)
    data = GyroData.from_record(record, NOISE_SD, model=MODEL)
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names)
    theta = np.zeros((1, model.n_params))
    theta[0, :6] = MODEL.nominal.theta[:6]
    got = posterior(model, data, theta, PRIORS)
    assert got.singular[0] and got.rank[0] < got.free[0].sum()
    for figure in (got.posterior_I, got.posterior_shape, got.posterior_Iinv_m):
        assert np.isinf(figure[0])
    assert not np.any(np.isnan(got.sd))
