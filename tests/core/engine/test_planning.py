"""The planner's twins of the running posterior: on the nominal plant they carry the env's own
bound, a weighted sample counts as that many, and a sparsely sampled coast predicts the dense
one."""

import dataclasses

import numpy as np
import pytest

from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.planning import (
    advance_twins,
    make_twins,
    repeat_twins,
    twin_figures,
)
from massprops_env.core.world.calibration import Priors
from massprops_env.core.world.errors import ErrorSources
from tests.core.information.fixtures import ENGINE_MODEL as MODEL
from tests.core.information.fixtures import PRIORS
from tests.core.information.fixtures import engine_params as _flight_params


def _params(estimate_com=False):
    """The nominal plant in the clean world, the flight priors, propellant to spare."""
    return _flight_params(
        estimate_com,
        errors=ErrorSources(),
        plant="nominal",
        jet_budget=1000.0,
        record_episode=False,
    )


@pytest.mark.parametrize("estimate_com", [False, True], ids=["inertia", "full"])
def test_twins_carry_the_envs_running_posterior_on_the_nominal_plant(estimate_com):
    """Flown under the env's commands, a twin's bounds are the env's for the nominal plant in
    the clean world (a negligible mass-property prior: relative SD 1e6), once the data
    determine the inertia."""
    params = _params(estimate_com)
    engine = EpisodeBatch(params, 2)
    engine.reset([0, 1], [np.random.default_rng(1), np.random.default_rng(2)])
    model, twins = make_twins(params, engine.table, PRIORS, 1e6, 2)
    rng = np.random.default_rng(4)
    compared = 0
    for _ in range(24):
        actions = rng.integers(0, engine.table.n_actions, size=2)
        sets = model.slot_set[engine.table.flat_index(actions), engine.jets_allowed()]
        engine.step(actions)
        advance_twins(
            twins,
            model,
            sets,
            np.full(2, engine.samples_per_step),
            MODEL.gyro.dt,
            params.n_substeps,
        )
        figures = twin_figures(twins, model)
        for b in range(2):
            info = engine.info(b)
            if not info["posterior_I"] < 100.0:  # singular, or nearly: round-off's figures
                continue
            compared += 1
            keys = ("posterior_I", "posterior_shape", "posterior_R", "posterior_Iinv_m")
            for column, key in enumerate(keys):
                if key in info:
                    assert figures[b, column] == pytest.approx(info[key], rel=1e-7), key
    assert compared > 20


def test_a_weighted_sample_counts_as_that_many_in_the_sums():
    """Weight w adds w times the weight-1 increments to every sum, and moves the rates and
    the slots' responses alike."""
    params = _params()
    engine = EpisodeBatch(params, 1)
    model, twins = make_twins(params, engine.table, PRIORS, 1.0, 1)
    advance_twins(twins, model, np.array([3]), np.array([50]), MODEL.gyro.dt, 1)
    before = repeat_twins(twins, 2)
    after = repeat_twins(twins, 2)
    advance_twins(after, model, np.array([-1, -1]), np.array([10, 10]), 0.1, 2)
    weighted = repeat_twins(before, 1)
    advance_twins(weighted, model, np.array([-1, -1]), np.array([10, 10]), 0.1, 2, weight=3.0)
    np.testing.assert_array_equal(weighted.w, after.w)
    np.testing.assert_array_equal(weighted.information.slot_state, after.information.slot_state)
    for name in (
        "posterior_gram",
        "posterior_rate_cross",
        "posterior_sens_sum",
        "posterior_rate_gram",
        "posterior_rate_sum",
        "posterior_count",
    ):
        start = getattr(before.information, name)
        np.testing.assert_allclose(
            getattr(weighted.information, name) - start,
            3.0 * (getattr(after.information, name) - start),
            rtol=1e-12, atol=1e-12 * np.abs(start).max(), err_msg=name,
        )  # fmt: skip


def test_a_sparse_coast_predicts_the_dense_coasts_bound():
    """30 s of coast after spin-ups, sampled every 0.5 s with each sample counted 25 times,
    gives the bound of every gyro sample within 1 %."""
    params = _params()
    engine = EpisodeBatch(params, 1)
    model, twins = make_twins(params, engine.table, PRIORS, 1.0, 1)
    for row in (1, 3, 5):  # a spin-up about each axis, one second each
        jet_set = model.slot_set[row, 4]
        advance_twins(twins, model, np.array([jet_set]), np.array([50]), MODEL.gyro.dt, 1)
    dense, sparse = repeat_twins(twins, 1), repeat_twins(twins, 1)
    advance_twins(dense, model, np.array([-1]), np.array([1500]), MODEL.gyro.dt, 1)
    advance_twins(sparse, model, np.array([-1]), np.array([60]), 0.5, 25, weight=25.0)
    np.testing.assert_allclose(sparse.w, dense.w, rtol=1e-6)
    expected = twin_figures(dense, model)[0, :2]
    assert twin_figures(sparse, model)[0, :2] == pytest.approx(expected, rel=0.01)
    assert np.all(expected < twin_figures(twins, model)[0, :2])  # the coast informs


def test_the_planner_needs_some_prior_and_a_positive_prior_sd():
    params = _params()
    table = EpisodeBatch(params, 1).table
    with pytest.raises(ValueError, match="needs priors"):
        make_twins(dataclasses.replace(params, priors=None), table, Priors(), 1.0, 1)
    with pytest.raises(ValueError, match="prior_sd"):
        make_twins(params, table, PRIORS, 0.0, 1)
