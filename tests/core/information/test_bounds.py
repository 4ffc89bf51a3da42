"""Fisher information and Cramér–Rao bounds of the gyro data."""

import numpy as np
import pytest

from massprops_env.core.information.bounds import (
    GyroData,
    OutputErrorModel,
    cramer_rao,
    information,
    posterior,
    predict,
)
from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.physics.simulate import simulate_maneuver

MODEL = SaferModel()
NOISE_SD = MODEL.gyro.noise_sd


def _data(name: str, maneuver=None) -> GyroData:
    record = simulate_maneuver(maneuver or MANEUVERS[name], MODEL.nominal, model=MODEL)
    return GyroData.from_record(record, NOISE_SD)


def _truth(model: OutputErrorModel, data: GyroData) -> np.ndarray:
    return np.tile(MODEL.nominal.theta[: model.n_params], (data.batch, 1))


@pytest.mark.parametrize(("name", "estimate_com"), [("triple", False), ("thrusting", True)])
def test_information_is_j_transpose_j_of_central_differences(name, estimate_com):
    """J^T J from the sensitivities against J from central differences (1e-4 relative
    steps) of the model's predicted gyro samples."""
    model = OutputErrorModel(estimate_com=estimate_com)
    data = _data(name)
    theta = _truth(model, data)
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
        predict(model, data, _truth(model, data)), record.true_rates, atol=1e-15
    )


def test_bounds_of_the_papers_maneuvers_are_the_reference_figures():
    """The information-limit note's figures (an independent script): triple spin-up 0.0238 %,
    thrusting 0.0526 % / 0.0662 %, RMS relative bounds on the nominal plant."""
    triple = cramer_rao(
        OutputErrorModel(), _data("triple"), _truth(OutputErrorModel(), _data("triple"))
    )
    assert triple.crlb_I[0] == pytest.approx(0.0238, rel=0.01) and triple.crlb_R is None
    full = OutputErrorModel(estimate_com=True)
    thrusting = cramer_rao(full, _data("thrusting"), _truth(full, _data("thrusting")))
    assert thrusting.crlb_I[0] == pytest.approx(0.0526, rel=0.01)
    assert thrusting.crlb_R[0] == pytest.approx(0.0662, rel=0.01)
    assert thrusting.rank[0] == 9 and not thrusting.singular[0]
    # The SDs are the bound's parts: sqrt(sum of inertia variances) / |I| = crlb_I.
    sd = thrusting.sd[0]
    norm = np.linalg.norm(MODEL.nominal.theta[:6])
    assert 100 * np.linalg.norm(sd[:6]) / norm == pytest.approx(thrusting.crlb_I[0], rel=1e-9)


def test_the_bound_scales_with_the_noise():
    model, data = OutputErrorModel(), _data("triple")
    truth = _truth(model, data)
    noisier = GyroData(
        data.measured, data.moment_origin, data.force, data.com, data.dt, 2 * NOISE_SD
    )
    assert cramer_rao(model, noisier, truth).crlb_I[0] == pytest.approx(
        2 * cramer_rao(model, data, truth).crlb_I[0], rel=1e-12
    )


def test_no_excitation_is_singular_with_an_infinite_bound_never_nan():
    model = OutputErrorModel()
    data = _data("coast", Maneuver("coast", (), 10.0))
    bounds_ = cramer_rao(model, data, _truth(model, data))
    assert bounds_.singular[0] and bounds_.rank[0] == 0
    assert np.isinf(bounds_.crlb_I[0]) and np.all(np.isinf(bounds_.sd[0]))


def test_torque_free_coast_cannot_tell_the_inertia_scale():
    """Coast-only data with unknown initial rates: I and c I move alike (rank 5 + 3 initial
    rates); knowing one entry (I23, the paper's case 3) fixes the scale."""
    data = _data("single")
    coast_start = round(MANEUVERS["single"].coast_windows()[0] / data.dt)
    free_scale = OutputErrorModel(estimate_initial_rate=True, first_sample=coast_start)
    theta = np.concatenate([MODEL.nominal.theta[:6], data.measured[0, coast_start]])[None]
    # The initial rates of the truth: the noise-free data at the coast's start.
    result = cramer_rao(free_scale, data, theta)
    assert result.singular[0] and result.rank[0] == 8
    known = OutputErrorModel(estimate_initial_rate=True, first_sample=coast_start, known=("I23",))
    result = cramer_rao(known, data, theta)
    assert not result.singular[0] and np.isfinite(result.crlb_I[0])


def test_model_layout_and_bad_input():
    model = OutputErrorModel(
        estimate_com=True,
        estimate_torque=True,
        estimate_initial_rate=True,
        estimate_bias=True,
        known=("I23",),
    )
    assert model.n_params == 18 and model.n_dynamic == 15 and len(model.free) == 17
    assert model.names[model.index("bias")][0] == "b_x"
    with pytest.raises(ValueError, match="known parameter 'Rx'"):
        OutputErrorModel(known=("Rx",))
    with pytest.raises(ValueError, match="the model has no torque"):
        OutputErrorModel().index("torque")
    data = _data("triple")
    with pytest.raises(ValueError, match="moment_origin must have shape"):
        GyroData(data.measured, data.moment_origin[:, :-1], data.force, data.com, data.dt, 0.0)
    with pytest.raises(ValueError, match="measured contains NaN"):
        GyroData(data.measured * np.nan, data.moment_origin, data.force, data.com, data.dt, 0.0)
    short = GyroData(
        data.measured[:, :2], data.moment_origin[:, :1], data.force[:, :1], data.com, data.dt, 0.0
    )
    with pytest.raises(ValueError, match="6 rates\\) cannot determine 9 parameters"):
        information(OutputErrorModel(estimate_com=True), short, np.zeros((1, 9)))
    with pytest.raises(ValueError, match="theta must have shape"):
        information(OutputErrorModel(), data, np.zeros((1, 9)))
    with pytest.raises(ValueError, match="no jet force acts in them"):  # couples only
        information(OutputErrorModel(estimate_com=True), data, np.zeros((1, 9)))


def test_the_information_of_a_model_without_calibration_is_what_it_was_bit_for_bit():
    """The c.m., torque and bias model on flight-world thrusting data: J^T J and the bounds
    to the last bit as version 0.1 gave them, before the calibration parameters and the
    kernels' named state existed (tests/data/estimators_v0_1.json, computed by that code)."""
    import json
    from pathlib import Path

    from massprops_env.core.engine.episodes import stack_recordings
    from tests.core.flight_data import FLIGHT, fly_with_errors

    path = Path(__file__).resolve().parents[2] / "data" / "estimators_v0_1.json"
    reference = json.loads(path.read_text())["core_information_thrusting_full_bias_torque"]
    recording = fly_with_errors(MANEUVERS["thrusting"], 3, FLIGHT, estimate_com=True)
    data = stack_recordings([recording])
    model = OutputErrorModel(estimate_com=True, estimate_torque=True, estimate_bias=True)
    theta = np.array([[float.fromhex(x) for x in reference["theta"]]])
    info = information(model, data, theta)[0]
    assert [float(x).hex() for x in info.ravel()] == reference["info"]
    bounds = cramer_rao(model, data, theta)
    assert float(bounds.crlb_I[0]).hex() == reference["crlb_I"]
    assert float(bounds.crlb_R[0]).hex() == reference["crlb_R"]


# ------------------------------------------------- calibration parameters
from massprops_env.core.world.calibration import JetFiring, Priors  # noqa: E402
from tests.core.flight_data import FLIGHT  # noqa: E402

PRIORS = Priors.from_sources(FLIGHT)


def _calibrated_data(name: str) -> GyroData:
    record = simulate_maneuver(MANEUVERS[name], MODEL.nominal, model=MODEL)
    return GyroData.from_record(record, NOISE_SD, model=MODEL)


def _many_groups_data() -> GyroData:
    """A sequence of 7 distinct jet sets made of 4 jets (the +roll couple, +x, +y): more
    groups than fired jets, so the jets themselves are the response units."""
    roll, x, y = MODEL.jets_of("+roll"), MODEL.jets_of("+x"), MODEL.jets_of("+y")
    sets = [roll, x, y, roll + x, roll + y, x + y, roll + x + y]
    per_interval = []
    for jets in sets:
        per_interval += [jets] * 60 + [()] * 40
    moment, force, _ = MODEL.jet_set_vectors(per_interval)
    k = len(per_interval)
    return GyroData(
        np.zeros((1, k + 1, 3)),
        moment[None],
        force[None],
        MODEL.nominal.com[None],
        MODEL.gyro.dt,
        NOISE_SD,
        jets=JetFiring.from_jet_sets(MODEL, [per_interval]),
    )


def _calibrated_theta(model: OutputErrorModel, data: GyroData, seed: int = 1) -> np.ndarray:
    """The nominal plant with calibration errors of the priors' size (random, fixed seed)."""
    theta = np.zeros((1, model.n_params))
    theta[0, : 9 if model.estimate_com else 6] = MODEL.nominal.theta[
        : 9 if model.estimate_com else 6
    ]
    sd = model.prior_sd(PRIORS)
    calibrated = np.isfinite(sd)
    theta[0, calibrated] = sd[calibrated] * np.random.default_rng(seed).normal(
        size=calibrated.sum()
    )
    return theta


def _central_difference_jacobian(model, data, theta) -> np.ndarray:
    """dy/dtheta by central differences of `predict` (K+1 x 3, n_params), relative steps
    1e-6 of the inertia's norm and the c.m.'s (the thrusting maneuver's rates are so
    nonlinear in the inertia that 1e-5 leaves truncation errors of 1e-6 in J^T J), 1e-4 of
    each prior SD."""
    sd = model.prior_sd(PRIORS)
    steps = np.where(np.isfinite(sd), 1e-4 * sd, 0.0)
    steps[:6] = 1e-6 * np.linalg.norm(theta[0, :6])
    if model.estimate_com:
        steps[6:9] = 1e-6 * np.linalg.norm(theta[0, 6:9])
    jacobian = np.empty((data.n_samples * 3, model.n_params))
    for j in range(model.n_params):
        up, down = theta.copy(), theta.copy()
        up[0, j] += steps[j]
        down[0, j] -= steps[j]
        jacobian[:, j] = (
            (predict(model, data, up) - predict(model, data, down)) / (2 * steps[j])
        ).ravel()
    return jacobian


@pytest.mark.parametrize(
    ("case", "estimate_com"), [("triple", False), ("thrusting", True), ("many_groups", False)]
)
def test_calibrated_information_is_j_transpose_j_of_central_differences(case, estimate_com):
    """Every calibration parameter's sensitivity (jets by their units' responses, the gyro
    matrix and bias analytic, the torque by its forcing) against central differences of the
    simulator, at calibration errors of the priors' size: the triple spin-up (command groups
    as units), the thrusting maneuver with the c.m. (the calibrated force drives its columns)
    and a sequence with more groups than jets (the jets as units)."""
    data = _many_groups_data() if case == "many_groups" else _calibrated_data(case)
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names, estimate_com=estimate_com)
    theta = _calibrated_theta(model, data)
    jacobian = _central_difference_jacobian(model, data, theta)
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
    from massprops_env.core.engine.episodes import stack_recordings
    from massprops_env.core.world.calibration import calibration_values
    from massprops_env.core.world.errors import draw_errors
    from tests.core.flight_data import fly_with_errors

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


# ------------------------------------------------- posterior bounds
def _reference_posterior(model, data, theta, priors):
    """posterior_I, _shape, _R, _Iinv_m computed independently: F from central differences
    of the simulator, J_B = F + P inverted by numpy, the Jacobian rule with central
    differences of the commands' accelerations."""
    from massprops_env.core.physics.params import theta_to_inertia
    from massprops_env.core.world.calibration import jet_forcing

    jacobian = _central_difference_jacobian(model, data, theta)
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
    data = _calibrated_data(case)
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names, estimate_com=estimate_com)
    theta = _calibrated_theta(model, data)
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
        "gyro_perfect": dataclasses.replace(PRIORS, gyro_scale=0.0, gyro_misalignment=0.0),
        "jets_perfect": dataclasses.replace(PRIORS, thrust_scale=0.0, jet_misalignment=0.0),
    }[case]
    data = _calibrated_data("triple")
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
    data = _calibrated_data("thrusting")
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


def test_the_envs_interval_sums_give_the_same_posterior_bounds():
    """What the env accumulates per decision interval (`posterior_interval`, 1 s of samples
    under one command, from the true plant's moment) and `posterior_from_sums` give the
    bounds `posterior` computes from the whole record. To 1e-6: the env's inverse inertia
    (numpy's) differs from the pass's in the last bits, J^T J then by 4e-14, and J_B's
    conditioning (1e10 after scaling: a single jet's force along its lever arm has no moment,
    only its prior, while its parameters each carry much information) amplifies that."""
    from massprops_env.core.information.bounds import (
        BoundTargets,
        batch_data,
        new_posterior_state,
        posterior_from_sums,
        posterior_interval,
        prior_precision,
    )
    from massprops_env.core.world.calibration import jet_forcing

    data = _calibrated_data("thrusting")
    model = OutputErrorModel.calibrated(PRIORS, data.jets.jet_names, estimate_com=True)
    theta = _calibrated_theta(model, data)
    expected = posterior(model, data, theta, PRIORS)
    batch, geometry = batch_data(model, data)
    group_units, unit_jets = batch.group_units[0], batch.unit_jets[0]
    layout = model.layout(data.dt, data.n_substeps)
    state = new_posterior_state(layout, unit_jets.shape[0])
    com = theta[0, 6:9]
    forcing = jet_forcing(geometry, com)
    from massprops_env.core.information.bounds import group_commands

    n_groups = data.jets.group_jets.shape[1]
    moments, forces = np.zeros((n_groups, 3)), np.zeros((n_groups, 3))
    group_commands(
        theta[0],
        model.index("jets").start,
        geometry,
        batch.group_jets[0],
        forcing,
        moments,
        forces,
    )
    torque = theta[0, model.index("torque")]
    inertia = np.array(MODEL.nominal.inertia)
    gyro = np.eye(3) + theta[0, model.index("gyro_matrix")].reshape(3, 3)
    w = np.zeros(3)
    labels = data.jets.labels[0]
    for start in range(0, labels.size, 50):
        label = labels[start]
        assert np.all(labels[start : start + 50] == label)  # one command per second
        moment = torque + (moments[label] if label >= 0 else 0.0)
        force = forces[label] if label >= 0 else np.zeros(3)
        active = group_units[label] if label >= 0 else np.zeros(unit_jets.shape[0])
        posterior_interval(
            w,
            inertia,
            np.linalg.inv(inertia),
            moment,
            force,
            active,
            layout,
            gyro,
            state,
            np.empty((50, 3)),
        )
    free = expected.free[0]
    targets = BoundTargets(np.ones(n_groups), batch.group_jets[0], moments, forces, forcing)
    out = np.empty(4)
    rank = posterior_from_sums(
        state.sums,
        theta[0],
        layout,
        unit_jets,
        targets,
        NOISE_SD**2,
        prior_precision(model, PRIORS),
        free,
        out,
    )
    assert rank == free.sum()
    np.testing.assert_allclose(
        out,
        [expected.posterior_I[0], expected.posterior_shape[0], expected.posterior_R[0],
         expected.posterior_Iinv_m[0]],
        rtol=1e-6,
    )  # fmt: skip
