"""The running posterior bound of the episode engine: its response units and factors, and its
bounds step by step against the batch computation (`information.posterior.posterior`) of the
data so far."""

import dataclasses

import numpy as np
import pytest

from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.recording import stack_recordings
from massprops_env.core.engine.reward import RewardParams
from massprops_env.core.information.data import OutputErrorModel
from massprops_env.core.information.posterior import posterior
from massprops_env.core.information.running_posterior import (
    response_units,
    unit_factors,
    unit_ranks,
)
from massprops_env.core.physics.jet_select import build_action_table
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.world.calibration import (
    JetFiring,
    Priors,
    calibration_values,
    jet_forcing,
    jet_geometry,
)
from massprops_env.core.world.errors import ErrorSources
from tests.core.flight_data import FLIGHT
from tests.core.information.fixtures import ENGINE_MODEL, PRIORS, engine_params

FIGURES = ("posterior_I", "posterior_shape", "posterior_Iinv_m")


def test_response_units_are_the_disjoint_jet_sets_else_the_jets():
    """The discrete table's commands fire disjoint jet sets (each a unit); the multidiscrete
    table's overlap, so its units are the jets."""
    discrete = response_units(build_action_table("discrete", ENGINE_MODEL).jet_mask)
    assert discrete.kind == "jet sets"
    assert np.all(discrete.set_jets.sum(axis=0) <= 1)
    np.testing.assert_array_equal(discrete.set_units, np.eye(discrete.n_sets))
    multi = response_units(build_action_table("multidiscrete", ENGINE_MODEL).jet_mask)
    assert multi.kind == "jets"
    assert multi.unit_jets.sum(axis=1).max() == 1  # one jet a unit
    np.testing.assert_array_equal(multi.set_units @ multi.unit_jets, multi.set_jets)


def test_unit_factors_carry_the_prior_covariance_of_each_units_moment_error():
    """W_u W_u^T = sum over u's jets of s_s^2 g_s g_s^T + s_a^2 (g_a1 g_a1^T + g_a2 g_a2^T),
    the moment error's covariance about the c.m. from `calibration.jet_forcing`."""
    units = response_units(build_action_table("discrete", ENGINE_MODEL).jet_mask)
    com = np.array([0.01, -0.02, 0.015])
    geometry = jet_geometry(ENGINE_MODEL)
    factors = unit_factors(PRIORS, geometry, com, units.unit_jets)
    forcing = jet_forcing(geometry, com)  # (n_jets, 3 parameters, 3 moment)
    sd = np.array([PRIORS.thrust_error, PRIORS.jet_misalignment, PRIORS.jet_misalignment])
    for u, jets in enumerate(units.unit_jets):
        g = forcing[jets > 0.5] * sd[None, :, None]
        expected = np.einsum("jpm,jpn->mn", g, g)
        np.testing.assert_allclose(factors[u] @ factors[u].T, expected, rtol=1e-10, atol=1e-14)
    # A single jet's moment error has no part along its lever arm: rank 2, one zero column.
    ranks = unit_ranks(PRIORS, units.unit_jets)
    assert set(ranks.tolist()) <= {2, 3}


def _batch_figures(recording, priors):
    data = stack_recordings([recording])
    jets = JetFiring.from_commands(ENGINE_MODEL, data.moment_origin, data.force)
    data = dataclasses.replace(data, jets=jets)
    model = OutputErrorModel.calibrated(priors, jets.jet_names, estimate_com=recording.estimate_com)
    k = 9 if recording.estimate_com else 6
    truth = model.theta_of(
        recording.true_theta[:k], calibration_values(recording.errors, ENGINE_MODEL)
    )
    return posterior(model, data, truth[None], priors)


@pytest.mark.parametrize(
    ("estimate_com", "action_mode", "known"),
    [
        (False, "discrete", {}),
        (True, "multidiscrete", {}),
        (
            False,
            "discrete",
            {"thrust_error": "thrust_error", "jet_misalignment": "jet_misalignment"},
        ),
        (
            False,
            "multidiscrete",
            {
                "gyro_scale_error": "gyro_scale_error",
                "aero_torque": "torque",
                "gravity_gradient_torque": "torque",
                "solar_torque": "torque",
            },
        ),
    ],
    ids=["inertia-discrete", "full-multidiscrete", "jets-known", "gyro-scale-and-torque-known"],
)
def test_the_bounds_follow_the_batch_posterior_of_the_data_so_far(estimate_com, action_mode, known):
    """Every few decision intervals of random firings, two bodies at once: the engine's
    running bounds and rank are the batch computation's on the episode so far. With some
    calibration ``known`` (its errors absent from the world, its priors zero), the model
    leaves it out."""
    world = dataclasses.replace(FLIGHT, **{error: 0.0 for error in known})
    priors = dataclasses.replace(PRIORS, **{prior: 0.0 for prior in known.values()})
    engine = EpisodeBatch(engine_params(estimate_com, action_mode, priors, errors=world), 2)
    engine.reset([0, 1], [np.random.default_rng(11), np.random.default_rng(12)])
    rng = np.random.default_rng(5)
    shape = (2,) if action_mode == "discrete" else (2, 6)
    high = engine.table.n_actions if action_mode == "discrete" else 3
    figures = FIGURES + (("posterior_R",) if estimate_com else ())
    for step in range(1, 31):
        engine.step(rng.integers(0, high, size=shape))
        if step % 6:
            continue
        for b in range(2):
            info = engine.info(b)
            reference = _batch_figures(engine.recording(b), priors)
            assert info["posterior_rank"] == reference.rank[0]
            for key in figures:
                expected = getattr(reference, key)[0]
                if np.isinf(expected):
                    assert np.isinf(info[key]), (step, b, key)
                else:
                    assert info[key] == pytest.approx(expected, rel=1e-8), (step, b, key)


def test_the_triple_spin_up_through_the_engine_gives_the_flight_worlds_figures():
    """The nominal plant at its nominal calibration, the `flight` bounds as priors: bound_I
    1.26 % and bound_shape 0.142 % within 15 %; the gyro's calibration sets the shape
    (0.028 % with it known), the jets' the inertia (0.38 % with them known)."""
    out = {}
    for label, priors in {
        "flight": PRIORS,
        "gyro perfect": dataclasses.replace(PRIORS, gyro_scale_error=0.0, gyro_misalignment=0.0),
        "jets perfect": dataclasses.replace(PRIORS, thrust_error=0.0, jet_misalignment=0.0),
    }.items():
        params = dataclasses.replace(
            engine_params(priors=priors),
            errors=ErrorSources(),
            plant="nominal",
            reward=RewardParams(),
        )
        engine = EpisodeBatch(params, 1)
        engine.reset([0], [np.random.default_rng(0)])
        for command in MANEUVERS["triple"].command_per_interval(params.decision_interval):
            engine.step(np.array([command]))
        out[label] = engine.info(0)
    assert out["flight"]["posterior_I"] == pytest.approx(1.26, rel=0.15)
    assert out["flight"]["posterior_shape"] == pytest.approx(0.142, rel=0.15)
    assert out["gyro perfect"]["posterior_shape"] == pytest.approx(0.028, rel=0.15)
    assert out["gyro perfect"]["posterior_I"] == pytest.approx(1.18, rel=0.15)
    assert out["jets perfect"]["posterior_I"] == pytest.approx(0.38, rel=0.15)
    assert out["jets perfect"]["posterior_shape"] == pytest.approx(0.074, rel=0.15)


def test_the_posterior_needs_priors_and_the_information():
    with pytest.raises(ValueError, match="priors"):
        engine_params(priors=None, reward=RewardParams(mode="posterior"))
    with pytest.raises(ValueError, match="priors"):
        engine_params(priors="flight")
    with pytest.raises(ValueError, match="information"):
        dataclasses.replace(
            engine_params(), track_information=False, reward=RewardParams(mode="posterior")
        )
    assert not engine_params(priors=Priors()).posterior  # every SD zero: nothing to follow
