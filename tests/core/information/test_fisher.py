"""Fisher information and Cramér–Rao bounds of the gyro data."""

import numpy as np
import pytest

from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import cramer_rao, information
from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver
from tests.core.information.fixtures import MODEL, NOISE_SD, maneuver_data, true_theta


def test_bounds_of_the_papers_maneuvers_are_the_reference_figures():
    """The information-limit note's figures (an independent script): triple spin-up 0.0238 %,
    thrusting 0.0526 % / 0.0662 %, RMS relative bounds on the nominal plant."""
    triple = cramer_rao(
        OutputErrorModel(),
        maneuver_data("triple"),
        true_theta(OutputErrorModel(), maneuver_data("triple")),
    )
    assert triple.crlb_I[0] == pytest.approx(0.0238, rel=0.01) and triple.crlb_R is None
    full = OutputErrorModel(estimate_com=True)
    thrusting = cramer_rao(
        full, maneuver_data("thrusting"), true_theta(full, maneuver_data("thrusting"))
    )
    assert thrusting.crlb_I[0] == pytest.approx(0.0526, rel=0.01)
    assert thrusting.crlb_R[0] == pytest.approx(0.0662, rel=0.01)
    assert thrusting.rank[0] == 9 and not thrusting.singular[0]
    # The SDs are the bound's parts: sqrt(sum of inertia variances) / |I| = crlb_I.
    sd = thrusting.sd[0]
    norm = np.linalg.norm(MODEL.nominal.theta[:6])
    assert 100 * np.linalg.norm(sd[:6]) / norm == pytest.approx(thrusting.crlb_I[0], rel=1e-9)


def test_the_bound_scales_with_the_noise():
    model, data = OutputErrorModel(), maneuver_data("triple")
    truth = true_theta(model, data)
    noisier = GyroData(
        data.measured, data.moment_origin, data.force, data.com, data.dt, 2 * NOISE_SD
    )
    assert cramer_rao(model, noisier, truth).crlb_I[0] == pytest.approx(
        2 * cramer_rao(model, data, truth).crlb_I[0], rel=1e-12
    )


def test_no_excitation_is_singular_with_an_infinite_bound_never_nan():
    model = OutputErrorModel()
    data = maneuver_data("coast", Maneuver("coast", (), 10.0))
    bounds_ = cramer_rao(model, data, true_theta(model, data))
    assert bounds_.singular[0] and bounds_.rank[0] == 0
    assert np.isinf(bounds_.crlb_I[0]) and np.all(np.isinf(bounds_.sd[0]))


def test_torque_free_coast_cannot_tell_the_inertia_scale():
    """Coast-only data with unknown initial rates: I and c I move alike (rank 5 + 3 initial
    rates); knowing one entry (I23, the paper's case 3) fixes the scale."""
    data = maneuver_data("single")
    coast_start = round(MANEUVERS["single"].coast_windows()[0] / data.dt)
    free_scale = OutputErrorModel(estimate_initial_rate=True, first_sample=coast_start)
    theta = np.concatenate([MODEL.nominal.theta[:6], data.measured[0, coast_start]])[None]
    # The initial rates of the truth: the noise-free data at the coast's start.
    result = cramer_rao(free_scale, data, theta)
    assert result.singular[0] and result.rank[0] == 8
    known = OutputErrorModel(estimate_initial_rate=True, first_sample=coast_start, known=("I23",))
    result = cramer_rao(known, data, theta)
    assert not result.singular[0] and np.isfinite(result.crlb_I[0])


def test_the_information_of_a_model_without_calibration_is_what_it_was_bit_for_bit():
    """The c.m., torque and bias model on flight-world thrusting data: J^T J and the bounds
    to the last bit as version 0.1 gave them, before the calibration parameters and the
    kernels' named state existed (tests/data/estimators_v0_1.json, computed by that code)."""
    import json
    from pathlib import Path

    from massprops_env.core.engine.recording import stack_recordings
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
